"""Formation reference (C1, no velocity steps) and the Kalman filters (lagged sensor
velocity, the size of the covariance)."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from ccmpc.estimation import (
    ObstacleFilter,
    VehicleFilter,
    cv_position_covariance_poly,
    poly_covariance,
)
from ccmpc.estimation.kalman import joseph_update
from ccmpc.vehicles import AttitudeMultirotor, DoubleIntegrator
from ccmpc.world.formation import FormationPath, UAVTarget, target

pytestmark = pytest.mark.unit


@pytest.mark.parametrize("endless", [False, True])
def test_formation_path_is_c1_and_velocity_is_its_derivative(endless):
    path = FormationPath((3, 3, 0), (-3, -3, 0), 0.65, 2.0, endless)
    ts = np.linspace(0, 25, 25001)
    pos = np.array([path.frame(t)[0] for t in ts])
    vel = np.array([path.frame(t)[1] for t in ts])
    fd = np.gradient(pos, ts, axis=0)
    assert np.abs(fd[1:-1] - vel[1:-1]).max() < 1e-3
    assert np.abs(np.diff(vel, axis=0)).max() < 1e-3  # no velocity step anywhere
    assert np.linalg.norm(vel[0]) == 0.0
    if not endless:
        assert np.allclose(pos[-1], [-3, -3, 0]) and np.linalg.norm(vel[-1]) == 0.0
        assert path.duration() == pytest.approx(8.485281374 / 0.65 + 2.0, rel=1e-6)


def test_offset_change_is_smooth():
    tg = UAVTarget((0, -1, 0), (0, 1, 0), change_start=1.0, change_duration=4.0)
    path = FormationPath((0, 0, 0), (1, 0, 0), 0.3, 2.0, True)
    ts = np.linspace(0, 8, 8001)
    vel = np.array([target(path, tg, t)[1] for t in ts])
    pos = np.array([target(path, tg, t)[0] for t in ts])
    assert np.abs(np.diff(vel, axis=0)).max() < 2e-3
    assert np.allclose(pos[0, 1], -1.0) and np.allclose(pos[-1, 1], 1.0)


def uav_filter(params=None, q=0.01, std=0.09):
    params = AttitudeMultirotor() if params is None else params
    x = sp.symbols("x0:11")
    u = sp.symbols("u0:4")
    f = params.dynamics(x, u)
    A = np.array(f.jacobian(x).tolist(), dtype=float)
    forcing_fun = sp.lambdify([u], list(f.subs({s: 0 for s in x})), "numpy")
    Q = np.diag([q**2] * 3 + [1e-10] * 8)
    P0 = np.diag([1e-4] * 6 + [std**2] * 3 + [1e-4] * 2)
    return (
        VehicleFilter(
            A,
            lambda uu: np.array(forcing_fun(uu), dtype=float),
            0.01,
            Q,
            params.measurement_indices(),
            std,
            np.zeros(11),
            P0,
        ),
        f,
        x,
        u,
    )


def test_measurement_model_reads_the_lagged_sensor_velocity():
    filt, *_ = uav_filter()
    assert AttitudeMultirotor().measurement_indices() == [6, 7, 8, 9, 10, 5]
    H = filt.H
    assert H[3, 9] == 1.0 and H[4, 10] == 1.0 and H[3, 3] == 0.0  # s_x, not v_x
    assert H[5, 5] == 1.0  # vertical velocity is measured directly


def test_filter_tracks_an_accelerating_uav_and_its_covariance_is_small():
    filt, f, xs, us = uav_filter()
    fun = sp.lambdify([xs, us], list(f), "numpy")
    rng = np.random.default_rng(0)
    x = np.zeros(11)
    errs_v, errs_p = [], []
    for k in range(3000):
        u = np.array([0.0, 0.1 * np.sin(0.5 * k * 0.01), 0.0, 0.0])
        y = np.array([x[6], x[7], x[8], x[9], x[10], x[5]]) + rng.normal(size=6) * 0.09
        filt.correct(y)
        if k > 500:
            errs_v.append(filt.x[3] - x[3])
            errs_p.append(filt.x[6] - x[6])
        for _ in range(10):  # plant: fine Euler steps of the same model
            x = x + 0.001 * np.array(fun(x, u), dtype=float)
        filt.predict(u)
    # the estimate's error is unbiased and far below the 0.09 measurement noise
    assert abs(np.mean(errs_v)) < 0.01 and np.std(errs_p) < 0.03
    # the filter's own steady position std is about 0.01 m, not 0.09
    assert 0.003 < np.sqrt(filt.P[6, 6]) < 0.03


def test_horizon_covariance_cubic_fits_the_exact_propagation():
    filt, *_ = uav_filter()
    exact = filt.horizon_covariance(1.0, 100)
    coeffs = filt.horizon_covariance_poly(1.0, 100)
    taus = np.linspace(0, 1.0, 101)
    fit = np.array([poly_covariance(coeffs, t) for t in taus])
    assert np.abs(fit - exact).max() <= 0.02 * np.abs(exact).max()
    assert np.all(np.diff(exact[:, 0, 0]) >= -1e-15)  # grows over the horizon


def test_cv_covariance_polynomial_is_exact_for_the_obstacle_filter():
    P = np.diag([0.01, 0.02, 0.03, 0.1, 0.2, 0.3])
    P[0, 3] = P[3, 0] = 0.005
    filt = ObstacleFilter(np.zeros(6), P.copy(), accel_std=0.3, measurement_std=0.09)
    coeffs = cv_position_covariance_poly(P, 0.3)
    # propagate the filter in many small steps (white acceleration) and compare
    steps, T = 1000, 1.0
    for _ in range(steps):
        filt.predict(T / steps)
    assert np.allclose(poly_covariance(coeffs, T), filt.P[:3, :3], rtol=1e-6, atol=1e-9)


def test_model_state_matrix_matches_the_symbolic_jacobian():
    for model in (AttitudeMultirotor(), DoubleIntegrator()):
        x = sp.symbols(f"x0:{model.n_x}")
        u = sp.symbols(f"u0:{model.n_u}")
        J = np.array(model.dynamics(x, u).jacobian(x).tolist(), dtype=float)
        assert np.array_equal(model.state_matrix(), J)


def test_joseph_update_equals_the_textbook_update_and_stays_symmetric():
    rng = np.random.default_rng(3)
    A = rng.normal(size=(5, 5))
    P = A @ A.T + np.eye(5)
    H = rng.normal(size=(2, 5))
    R = np.diag([0.3, 0.5])
    x = rng.normal(size=5)
    y = rng.normal(size=2)
    xn, Pn = joseph_update(x, P, y, H, R)
    K = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)  # the optimal gain, textbook form
    assert np.allclose(xn, x + K @ (y - H @ x))
    assert np.allclose(Pn, (np.eye(5) - K @ H) @ P)
    assert np.allclose(Pn, Pn.T, atol=1e-14) and np.all(np.linalg.eigvalsh(Pn) > 0)
