"""The baselines through the whole loop: the reactive methods on the paper's
encounter, and deterministic-matched's fixed isotropic margins."""

from __future__ import annotations

import numpy as np
import pytest

from ccmpc.avoidance.config import ControllerConfig
from ccmpc.scenarios import resolve_scenario
from ccmpc.sim.assembly import assemble
from ccmpc.sim.simulate import RunStatus, simulate

pytestmark = pytest.mark.integration


@pytest.mark.parametrize("method", ["orca", "potential-field"])
def test_reactive_methods_fly_the_paper_encounter(method):
    if method == "orca":
        pytest.importorskip("rvo23d")
    scenario = resolve_scenario("paper-dynamic-obstacles")
    result = simulate(scenario, method=method, duration=12.0, record_timing=False)
    assert result.status is RunStatus.COMPLETED  # no contact
    lo, hi = np.array(scenario.vehicle.input_bounds()).T
    assert np.all(result.u >= lo) and np.all(result.u <= hi)
    assert result.chance_margin_first == 0.0 and result.fallbacks == 0
    # they follow the moving formation (the reference moves 0.65 m/s)
    assert np.median(np.linalg.norm(result.p - result.target, axis=2)) < 0.5


def test_matched_method_gets_fixed_isotropic_steady_state_covariances():
    scenario = resolve_scenario("paper-dynamic-obstacles")
    config = ControllerConfig(method="deterministic-matched", steps=20)
    loop = assemble(scenario, config, 1, 0.01 * np.arange(3))
    for v in loop.vehicles:
        own, bodies = v.controller.fixed_covariances
        assert len(bodies) == 4  # 2 obstacles + 2 other UAVs
        for cubic in [own, *bodies]:
            assert np.all(cubic[:, 3:] == 0) and np.all(cubic[:, 0] == cubic[:, 2])
            assert cubic[0, 0] > 0  # a positive variance now
    # the live ccmpc loop packs the estimate's covariances instead
    live = assemble(scenario, ControllerConfig(steps=20), 1, 0.01 * np.arange(3))
    assert all(v.controller.fixed_covariances is None for v in live.vehicles)
