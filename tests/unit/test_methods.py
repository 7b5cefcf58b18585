"""The baselines of the method registry against independent references: the squared
deterministic form's zero set, the matched method's steady state (discrete Riccati
equation), the reactive rules and the velocity-tracking commands."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
import sympy as sp

from ccmpc.avoidance.config import ControllerConfig
from ccmpc.avoidance.methods.deterministic import SafetyDistance
from ccmpc.avoidance.methods.deterministic_squared import SquaredSafetyDistance
from ccmpc.avoidance.methods.orca import orca_velocity
from ccmpc.avoidance.methods.potential_field import repulsive_velocity
from ccmpc.avoidance.reactive import preferred_velocity
from ccmpc.components import Reference
from ccmpc.estimation import ObstacleFilter
from ccmpc.estimation.predictor import BodyPrediction
from ccmpc.estimation.steady_state import isotropic, steady_state
from ccmpc.vehicles import AttitudeMultirotor, DoubleIntegrator

pytestmark = pytest.mark.unit
SETTINGS = ControllerConfig().reactive


def test_squared_form_has_the_zero_set_of_the_distance_form():
    cfg = ControllerConfig().avoidance
    d = sp.Matrix(sp.symbols("dx dy dz"))
    R = sp.Matrix(np.eye(3))
    axes = np.array([0.4, 0.6, 0.3])
    plain, squared = SafetyDistance(), SquaredSafetyDistance()
    pairs = [
        (plain.neighbour(d, 0.2, None, 0, cfg), squared.neighbour(d, 0.2, None, 0, cfg)),
        (
            plain.obstacle(d, R, axes, 0.1, None, 0, cfg),
            squared.obstacle(d, R, axes, 0.1, None, 0, cfg),
        ),
    ]
    rng = np.random.default_rng(0)
    for g_dist, g_sq in pairs:
        f_dist, f_sq = sp.lambdify([d], g_dist), sp.lambdify([d], g_sq)
        for point in rng.normal(scale=0.6, size=(200, 3)):
            a, b = f_dist(point.reshape(3, 1)), f_sq(point.reshape(3, 1))
            assert np.sign(a) == np.sign(b)


def test_steady_state_of_the_tracker_solves_the_discrete_riccati_equation():
    dt, q, std = 0.01, 0.1, 0.09
    tracker = ObstacleFilter(np.zeros(6), np.eye(6), q, std)
    steady = steady_state(tracker, lambda f: (f.predict(dt), f.correct(f.x[:3])))
    F = np.eye(6)
    F[:3, 3:] = dt * np.eye(3)
    Q = np.zeros((6, 6))
    Q[:3, :3] = q**2 * dt**3 / 3 * np.eye(3)
    Q[:3, 3:] = Q[3:, :3] = q**2 * dt**2 / 2 * np.eye(3)
    Q[3:, 3:] = q**2 * dt * np.eye(3)
    H = np.hstack([np.eye(3), np.zeros((3, 3))])
    R = std**2 * np.eye(3)
    prior = scipy.linalg.solve_discrete_are(F.T, H.T, Q, R)  # a-priori steady state
    posterior = prior - prior @ H.T @ np.linalg.solve(H @ prior @ H.T + R, H @ prior)
    assert np.allclose(steady.P, posterior, rtol=1e-6, atol=1e-12)
    assert np.array_equal(tracker.P, np.eye(6))  # the original is untouched


def test_isotropic_keeps_the_trace_and_drops_the_direction():
    cubic = np.arange(24.0).reshape(4, 6)
    iso = isotropic(cubic)
    assert np.allclose(iso[:, :3].sum(axis=1), cubic[:, :3].sum(axis=1))
    assert np.all(iso[:, 3:] == 0) and np.all(iso[:, 0] == iso[:, 1])


def _body(position, velocity=(0.0, 0.0, 0.0), size=0.3):
    return BodyPrediction(
        np.array(position, float), np.array(velocity, float), np.zeros((4, 6)), size
    )


def test_preferred_velocity_is_capped():
    ref = Reference(np.array([10.0, 0.0, 0.0]), np.zeros(3))
    v = preferred_velocity(np.zeros(3), ref, SETTINGS)
    assert np.allclose(v, [SETTINGS.reactive_max_speed, 0, 0])


def test_potential_field_pushes_away_only_when_near():
    v_pref = np.array([0.5, 0.0, 0.0])
    far = repulsive_velocity(np.zeros(3), np.zeros(3), v_pref, [_body([5.0, 0, 0])], 0.1, SETTINGS)
    assert np.array_equal(far, v_pref)
    near = repulsive_velocity(
        np.zeros(3), np.zeros(3), v_pref, [_body([0.0, 0.8, 0])], 0.1, SETTINGS
    )
    assert near[1] < 0 and np.linalg.norm(near) <= SETTINGS.reactive_max_speed + 1e-12


def test_orca_keeps_two_head_on_uavs_apart():
    pytest.importorskip("rvo23d")
    p = [np.array([-2.0, 0.01, 0.0]), np.array([2.0, -0.01, 0.0])]
    v = [np.zeros(3), np.zeros(3)]
    goals = [np.array([2.0, 0.0, 0.0]), np.array([-2.0, 0.0, 0.0])]
    dt, closest = 0.05, np.inf
    for _ in range(200):
        new = []
        for i in (0, 1):
            ref = Reference(goals[i], np.zeros(3))
            other = _body(p[1 - i], v[1 - i], 0.1)
            v_pref = preferred_velocity(p[i], ref, SETTINGS)
            new.append(orca_velocity(p[i], v[i], v_pref, [other], 0.1, SETTINGS))
        v = new
        p = [p[i] + dt * v[i] for i in (0, 1)]
        closest = min(closest, float(np.linalg.norm(p[0] - p[1])))
    assert closest > 0.2  # the radii: no contact
    assert all(np.linalg.norm(p[i] - goals[i]) < 0.1 for i in (0, 1))  # both arrive


def test_orca_flies_the_preferred_velocity_when_nothing_is_near():
    pytest.importorskip("rvo23d")
    v_pref = np.array([0.3, -0.2, 0.1])
    v = orca_velocity(np.zeros(3), np.zeros(3), v_pref, [_body([20.0, 0, 0])], 0.1, SETTINGS)
    assert np.allclose(v, v_pref, atol=1e-6)


def test_track_velocity_accelerates_towards_the_command():
    m = AttitudeMultirotor()
    u = m.track_velocity(np.zeros(3), np.array([0.5, -0.5, 0.3]), 2.0)
    # pitch forward for +x, roll for -y (a_y = -g tan(phi)), climb rate for v_z = k_w w
    assert u[1] > 0 and u[0] > 0 and u[2] == 0.0
    assert u[3] == pytest.approx(0.3 / m.vertical_gain)
    di = DoubleIntegrator(max_acceleration=1.0)
    assert np.allclose(
        di.track_velocity(np.zeros(3), np.array([0.2, -2.0, 0.0]), 2.0), [0.4, -1.0, 0]
    )
