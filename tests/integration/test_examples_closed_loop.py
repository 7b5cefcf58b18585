"""Closed-loop behaviour of the standard examples (plant: RK4 at the sampling time,
input held)."""

from __future__ import annotations

import numpy as np
import pytest

from ccmpc.examples import cartpole, hexacopter, solver_for, uav_tracking
from ccmpc.ocp.closed_loop import simulate
from ccmpc.vehicles import AttitudeMultirotor

pytestmark = pytest.mark.integration


def test_cartpole_swings_up_and_holds(cartpole_compiled):
    s = cartpole.SETTINGS
    result = simulate(
        solver_for(cartpole_compiled, s), np.zeros(4), s.duration, u_guess=[s.u_guess]
    )
    late = result.t >= 5.0
    assert np.abs(result.x[late, 1] - np.pi).max() < 0.05
    # The bound is an equality constraint of the continuation, met up to ||F||:
    # measured max |u| = 15.007 N. Allow 0.1 % over the 15 N bound.
    assert np.abs(result.u).max() <= 15.0 * 1.001
    assert np.all(np.isfinite(result.residual))
    # the dummy input and its multiplier stay on the interior branch at every step
    assert result.min_dummy.min() > 0.0 and result.min_multiplier.min() > 0.0


def test_hexacopter_tracks_its_reference(hexacopter_compiled):
    s = hexacopter.SETTINGS
    hover = hexacopter.HexacopterParameters().hover_thrust
    result = simulate(
        solver_for(hexacopter_compiled, s), np.zeros(12), s.duration, u_guess=[hover] * 6
    )
    errors = np.array(
        [
            np.linalg.norm(x[:3] - hexacopter.position_reference(t)[0])
            for t, x in zip(result.t, result.x, strict=True)
        ]
    )
    assert errors[result.t >= 5.0].max() < 0.3
    assert result.u.min() >= hexacopter.U_MIN * 0.999
    assert result.u.max() <= hexacopter.U_MAX * 1.001


def test_uav_model_reaches_its_target(uav_compiled):
    s = uav_tracking.SETTINGS
    target = np.array([1.0, -1.0, 0.5])
    result = simulate(solver_for(uav_compiled, s, alpha=1.0), np.zeros(11), 8.0, params=target)
    assert np.linalg.norm(result.x[-1, 6:9] - target) < 0.05
    bounds = np.array([b[1] for b in AttitudeMultirotor().input_bounds()])
    assert np.all(np.abs(result.u) <= bounds * 1.001)
