"""Closed-loop runs with shared plans, delay and loss (docs/explanation/communication.md)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ccmpc.scenarios import resolve_scenario
from ccmpc.scenarios.sections import CommunicationConfig
from ccmpc.sim.assembly import assemble
from ccmpc.sim.communication import NeighbourNetwork
from ccmpc.sim.fast_loop import fast_path_refusal
from ccmpc.sim.log import RunLog
from ccmpc.sim.simulate import simulate

pytestmark = pytest.mark.integration


def _paper(**communication):
    sc = resolve_scenario("paper-dynamic-obstacles")
    return sc.replace(communication=CommunicationConfig(**communication))


def test_shared_plans_shrink_the_far_stage_margins_between_uavs():
    """A neighbour that shares its plan is not predicted with the open-loop growth
    of a constant-velocity model: CCMPC's last-stage margins to the other UAVs fall."""
    runs = {
        mode: simulate(_paper(neighbours=mode), method="ccmpc", duration=0.5, record_timing=False)
        for mode in ("estimate", "plan")
    }
    for result in runs.values():
        assert result.fallbacks == 0 and np.all(np.isfinite(result.p))
    # mean over steps, UAVs and bodies; the obstacles' margins are the same in both
    first = {m: r.chance_margin_first for m, r in runs.items()}
    last = {m: r.chance_margin_last for m, r in runs.items()}
    assert last["plan"] < 0.8 * last["estimate"]
    # at stage 0 both see the same estimate covariance (plus the plan's small misfit)
    assert first["plan"] == pytest.approx(first["estimate"], rel=0.05)


def test_delay_and_loss_run_in_the_python_loop_and_repeat_bit_for_bit():
    sc = _paper(delay=0.05, loss=0.3)
    t = 0.01 * np.arange(11)
    loop = assemble(sc, sc.controller, 1, t)
    assert isinstance(loop.network, NeighbourNetwork)
    log = RunLog(t, 3, sc.vehicle.n_u, 2, False, None)
    assert "communication" in fast_path_refusal(loop, log)
    a = simulate(sc, method="deterministic", duration=0.5, record_timing=False)
    b = simulate(sc, method="deterministic", duration=0.5, record_timing=False)
    np.testing.assert_array_equal(a.p, b.p)
    lossless = simulate(
        dataclasses.replace(sc, communication=CommunicationConfig(delay=0.05)),
        method="deterministic",
        duration=0.5,
        record_timing=False,
    )
    assert not np.array_equal(a.u, lossless.u)  # the losses do reach the controllers
