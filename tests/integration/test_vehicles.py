"""A second vehicle model through the whole loop: double integrators in formation
past moving obstacles (the architecture's proof that a model is one file)."""

from __future__ import annotations

import numpy as np
import pytest

from ccmpc.scenarios import parse_scenario, resolve_scenario
from ccmpc.sim.simulate import RunStatus, simulate
from ccmpc.vehicles import DoubleIntegrator

pytestmark = pytest.mark.integration


def test_a_scenario_file_selects_the_model_and_its_settings():
    scenario = parse_scenario(
        {
            "name": "di-test",
            "duration": 30.0,
            "formation": {"start": [3.0, 0.0, 0.0], "goal": [-3.0, 0.0, 0.0], "speed": 0.6},
            "uav": [{"offset": [0.0, 0.0, 0.0]}],
            "vehicle": {"model": "double-integrator", "max_acceleration": 2.0},
        }
    )
    assert scenario.vehicle == DoubleIntegrator(max_acceleration=2.0)


def test_double_integrators_fly_their_references_past_moving_obstacles():
    # the built-in (3 UAVs, 2 moving obstacles, 30 s): the formation OCP the compiled-step
    # tests compile for this model anyway
    scenario = resolve_scenario("double-integrator-dynamic-obstacles")
    limit = scenario.vehicle.max_acceleration
    assert isinstance(scenario.vehicle, DoubleIntegrator)
    result = simulate(scenario, record_timing=False)
    assert result.status is RunStatus.COMPLETED  # no contact, nothing non-finite
    assert result.u.shape == (3001, 3, 3)  # the model's own input width
    assert np.all(np.abs(result.u) <= limit + 1e-12)  # the model's bounds, clipped
    final = np.linalg.norm(result.p[-1] - result.target[-1], axis=1)
    assert np.all(final < 0.2), final  # the UAVs follow the formation to its goal
    assert result.fallbacks == 0
