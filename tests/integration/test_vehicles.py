"""A second vehicle model through the whole loop: double integrators in formation
past an obstacle (the architecture's proof that a model is one file)."""

from __future__ import annotations

import numpy as np
import pytest

from ccmpc.scenarios import parse_scenario
from ccmpc.sim.simulate import RunStatus, simulate
from ccmpc.vehicles import DoubleIntegrator

pytestmark = pytest.mark.integration

SCENARIO = {
    "name": "di-test",
    "duration": 30.0,
    "formation": {"start": [3.0, 0.0, 0.0], "goal": [-3.0, 0.0, 0.0], "speed": 0.6},
    "uav": [{"offset": [0.0, 0.0, 0.0]}],
    # crosses the path of UAV 1 (it starts 3 m away: far enough for the tracker to
    # learn its velocity before it matters)
    "obstacle": [{"center": [0.0, -3.0, 0.0], "velocity": [0.0, 0.3, 0.0], "axes": [0.3] * 3}],
    "controller": {"steps": 20},
    "vehicle": {"model": "double-integrator", "max_acceleration": 2.0},
}


def test_a_double_integrator_flies_its_reference_past_an_obstacle():
    scenario = parse_scenario(SCENARIO)
    assert scenario.vehicle == DoubleIntegrator(max_acceleration=2.0)
    result = simulate(scenario, record_timing=False)
    assert result.status is RunStatus.COMPLETED  # no contact, nothing non-finite
    assert result.u.shape == (3001, 1, 3)  # the model's own input width
    assert np.all(np.abs(result.u) <= 2.0 + 1e-12)  # the model's bounds, clipped
    final = np.linalg.norm(result.p[-1] - result.target[-1], axis=1)
    assert np.all(final < 0.2), final  # the UAVs follow the formation to its goal
    assert result.fallbacks == 0
