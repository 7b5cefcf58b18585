"""The risk relaxation in a run: where the chance margin is wider than the formation's
spacing it says so per command (delta_in_force) and per run (relaxed_steps), and a run
without it writes neither, its files as before."""

from __future__ import annotations

import numpy as np
import pytest

from ccmpc.scenarios import resolve_scenario
from ccmpc.sim.run import run_metrics
from ccmpc.sim.simulate import simulate
from ccmpc.sweep.grid import apply_params

pytestmark = pytest.mark.integration

TIGHT = {  # the claim grid's raw-reading cell at the tightest spacing
    "formation.offset_scale": 0.4,
    "noise.position_std": 0.2,
    "noise.velocity_std": 0.2,
    "sensing.estimate": "raw",
}


def test_a_tight_raw_cell_runs_relaxed_and_says_so():
    scenario = apply_params(resolve_scenario("paper-dynamic-obstacles"),
                            {**TIGHT, "controller.delta_ceiling": 0.25})  # fmt: skip
    run = simulate(scenario, seed=1, duration=0.3, record_timing=False)
    delta = run.arrays()["delta_in_force"]
    assert delta.shape == (run.t.size, 3)
    assert np.all((delta >= 0.003) & (delta <= 0.25))
    relaxed = int(np.count_nonzero(delta > 0.003))
    assert relaxed > 0  # 0.5 m apart with 0.2 m noise: eq. 9 at delta = 0.003 is out of reach
    assert run_metrics(run)["relaxed_steps"] == relaxed


def test_without_the_relaxation_neither_the_array_nor_the_key_is_written():
    scenario = apply_params(resolve_scenario("paper-dynamic-obstacles"), TIGHT)
    run = simulate(scenario, seed=1, duration=0.2, record_timing=False)
    assert "delta_in_force" not in run.arrays()
    assert "relaxed_steps" not in run_metrics(run)
