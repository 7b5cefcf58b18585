"""The components' numba kernels (the filters, the records, the plants' RK4) against
NumPy written out here, on random inputs: the same bits (``np.array_equal``), not
merely close. The Python loop and the compiled step both run these kernels."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.special import erfc

from ccmpc.estimation import ObstacleFilter, VehicleFilter
from ccmpc.estimation._lapack import AVAILABLE, solve
from ccmpc.estimation.covariance import cv_position_covariance_poly
from ccmpc.estimation.predictor import BodyPrediction, Estimate, StackedPredictions
from ccmpc.ocp.closed_loop import rk4_step
from ccmpc.plants import ModelPlant
from ccmpc.sim.fast_loop import _Draws
from ccmpc.sim.records import EncounterRecorder
from ccmpc.vehicles import AttitudeMultirotor, DoubleIntegrator
from ccmpc.vehicles.compiled import compiled_batch, compiled_dynamics
from ccmpc.world.obstacles import Ellipsoid

pytestmark = [
    pytest.mark.unit,
    pytest.mark.skipif(not AVAILABLE, reason="NumPy without its bundled OpenBLAS"),
]

MODEL = AttitudeMultirotor()
SYM = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))


def _spd(rng, n):
    A = rng.normal(size=(n, n))
    return A @ A.T + 0.1 * np.eye(n)


def _filter(rng) -> VehicleFilter:
    n = MODEL.n_x
    return VehicleFilter.for_model(
        MODEL,
        0.01,
        np.diag(rng.uniform(1e-6, 1e-3, n)),
        np.full(6, 0.09),
        rng.normal(size=n),
        _spd(rng, n),
        (1.0, 100),
        0.3,
    )


# NumPy references: the formulas as NumPy evaluates them


def _np_joseph(x, P, y, H, R):
    innovation = y - H @ x
    S = H @ P @ H.T + R
    K = np.linalg.solve(S, H @ P).T
    I_KH = np.eye(P.shape[0]) - K @ H
    return x + K @ innovation, I_KH @ P @ I_KH.T + K @ R @ K.T


def _np_cv_poly(P, accel_std):
    def sym(m):
        return np.array([m[i, j] for i, j in SYM])

    Ppv = P[:3, 3:]
    q = accel_std**2 / 3.0 * np.eye(3)
    return np.array([sym(P[:3, :3]), sym(Ppv + Ppv.T), sym(P[3:, 3:]), sym(q)])


def _np_horizon_poly(ops, P):
    cov = np.einsum("kij,jl,kml->kim", ops.M, P, ops.M) + ops.S
    return ops.pinv @ np.stack([cov[:, i, j] for i, j in SYM], axis=1)


def test_solve_is_numpys():
    rng = np.random.default_rng(0)
    for _ in range(200):
        A, B = rng.normal(size=(6, 6)), rng.normal(size=(6, 11))
        assert np.array_equal(solve(A, B), np.linalg.solve(A, B))


def test_vehicle_filter_is_numpys_kalman_filter():
    rng = np.random.default_rng(1)
    for _ in range(50):
        f = _filter(rng)
        y = rng.normal(size=6)
        x, P = _np_joseph(f.x, f.P, y, f.H, f.R)
        f.correct(y)
        assert np.array_equal(x, f.x) and np.array_equal(P, f.P)
        u = rng.normal(size=MODEL.n_u) * 0.2
        forcing = compiled_dynamics(MODEL)(np.zeros(MODEL.n_x), u)
        assert np.array_equal(compiled_batch(MODEL).forcings(u[None, :], MODEL.n_x)[0], forcing)
        x, P = f.Ad @ f.x + f.Bint @ forcing, f.Ad @ f.P @ f.Ad.T + f.Q
        f.predict(u)
        assert np.array_equal(x, f.x) and np.array_equal(P, f.P)
        # the own cubic over the horizon and the constant-velocity prediction
        ops = f.horizon_operators()
        assert np.array_equal(f.horizon_covariance_poly(*f.horizon), _np_horizon_poly(ops, f.P))
        pv = f.pv_indices
        expected = _np_cv_poly(f.P[np.ix_(pv, pv)], f.prediction_std)
        assert np.array_equal(f.prediction().covariance_poly, expected)


def test_obstacle_filter_is_numpys_kalman_filter():
    rng = np.random.default_rng(2)
    for _ in range(50):
        t = ObstacleFilter(rng.normal(size=6), _spd(rng, 6), 0.5, 0.09)
        F, Q = t.transition(0.01)
        x, P = F @ t.x, F @ t.P @ F.T + Q
        t.predict(0.01)
        assert np.array_equal(x, t.x) and np.array_equal(P, t.P)
        y = rng.normal(size=3)
        x, P = _np_joseph(t.x, t.P, y, *t.measurement_model())
        t.correct(y)
        assert np.array_equal(x, t.x) and np.array_equal(P, t.P)
        expected = _np_cv_poly(t.P, t.accel_std)
        assert np.array_equal(t.horizon_covariance_poly(), expected)
        assert np.array_equal(cv_position_covariance_poly(t.P, 0.2), _np_cv_poly(t.P, 0.2))


@pytest.mark.parametrize("model", [MODEL, DoubleIntegrator()], ids=lambda m: m.name)
def test_plants_step_as_numpys_rk4(model):
    rng = np.random.default_rng(3)
    batch = compiled_batch(model)
    f = compiled_dynamics(model)

    def numpy_rk4(x, u, substeps, h):
        for _ in range(substeps):
            x = rk4_step(lambda _t, xx, uu: f(xx, uu), 0.0, x, u, h)
        return x

    for substeps in (1, 3):
        X = rng.normal(size=(3, model.n_x)) * 0.3
        U = rng.normal(size=(3, model.n_u)) * 0.2
        noise = rng.normal(size=(3, model.n_x)) * 1e-3
        out = batch.plant_steps(X, U, 0.01, substeps, noise, True)
        for i in range(3):
            expected = numpy_rk4(X[i], U[i], substeps, 0.01 / substeps)
            assert np.array_equal(out[i], expected + noise[i])
            plant = ModelPlant(model, X[i], substeps)
            plant.step(U[i], 0.01)
            assert np.array_equal(plant.state, expected)


def _np_halfspace(omega, relative, covariance, offset, kappa):
    """(g, probability, normal) of the half-space a^T Omega r <= offset, NumPy."""
    pt = omega @ relative
    norm = float(np.linalg.norm(pt))
    if norm == 0.0:
        return math.nan, math.nan, np.full(3, np.nan)
    a = pt / norm
    mean = norm - offset
    std = math.sqrt(max(float(a @ omega @ covariance @ omega.T @ a), 0.0))
    g = mean - kappa * math.sqrt(2.0) * std
    if std == 0.0:
        return g, (0.0 if mean > 0 else 1.0), omega.T @ a
    return g, 0.5 * float(erfc(mean / (std * math.sqrt(2.0)))), omega.T @ a


def _np_poly_cov(c, tau):
    xx, yy, zz, xy, xz, yz = c[0] + tau * (c[1] + tau * (c[2] + tau * c[3]))
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def _np_records(obstacle, radii, kappa, T, own, lasts, pos, vel, polys, p_true):
    """chance_g, violation_probability, in_violating_halfspace of one step, NumPy."""
    n, n_o = len(radii), 1
    B = n_o + n - 1
    g, prob = np.full((n, B), np.nan), np.full((n, B, 2), np.nan)
    inside = np.zeros((n, B), dtype=bool)
    for i in range(n):
        rows = [0] + [n_o + j for j in range(n) if j != i]
        for b, r in enumerate(rows):
            omega = obstacle.transform(radii[i]) if b < n_o else np.eye(3)
            offset = 1.0 if b < n_o else radii[i] + radii[r - n_o]
            cov0 = _np_poly_cov(own[i], 0.0) + _np_poly_cov(polys[r], 0.0)
            g[i, b], prob[i, b, 0], normal = _np_halfspace(
                omega, pos[n_o + i] - pos[r], cov0, offset, kappa
            )
            covT = _np_poly_cov(own[i], T) + _np_poly_cov(polys[r], T)
            relT = lasts[i] - (pos[r] + vel[r] * T)
            prob[i, b, 1] = _np_halfspace(omega, relT, covT, offset, kappa)[1]
            truth = pos[0] if b < n_o else p_true[r - n_o]
            inside[i, b] = bool(normal @ (p_true[i] - truth) <= offset)
    return g, prob, inside


def test_records_are_numpys_per_uav_and_for_the_team():
    rng = np.random.default_rng(4)
    obstacle = Ellipsoid([0.0, 0.0, 0.0], [0.2, 0.0, 0.0], [0.3, 0.5, 0.4], [0.3, 0.1, 0.6])
    n, n_o, radii, kappa, T = 3, 1, [0.1, 0.15, 0.2], 2.3, 1.0
    per_uav = EncounterRecorder(1, n, [obstacle.transform], radii, kappa, T)
    team = EncounterRecorder(1, n, [obstacle.transform], radii, kappa, T)
    pos, vel = rng.normal(size=(n_o + n, 3)), rng.normal(size=(n_o + n, 3))
    pos[n_o + 1] = pos[n_o]  # two UAVs at one estimated position: NaN records
    polys = np.abs(rng.normal(size=(n_o + n, 4, 6))) * 1e-3
    p_true = pos[n_o:] + rng.normal(size=(n, 3)) * 0.05
    own = np.abs(rng.normal(size=(n, 4, 6))) * 1e-3
    lasts = pos[n_o:] + rng.normal(size=(n, 3))
    for i in range(n):
        rows = [0] + [n_o + j for j in range(n) if j != i]
        bodies = [BodyPrediction(pos[r], vel[r], polys[r]) for r in rows]
        per_uav.record(0, i, Estimate(np.zeros(11), own[i]), pos[n_o + i], bodies, lasts[i])
    per_uav.truth(0, p_true, pos[:n_o])
    team.record_team(0, own, pos[n_o:], list(lasts), pos, vel, polys)
    team.truth(0, p_true, pos[:n_o])
    expected = _np_records(obstacle, radii, kappa, T, own, lasts, pos, vel, polys, p_true)
    assert np.isnan(expected[0]).any()
    for rec in (per_uav, team):
        got = rec.dense()
        assert np.array_equal(got["chance_g"][0], expected[0], equal_nan=True)
        assert np.array_equal(got["violation_probability"][0], expected[1], equal_nan=True)
        assert np.array_equal(got["in_violating_halfspace"][0], expected[2])
    # stacked bodies record as the list of them
    stacked = EncounterRecorder(1, n, [obstacle.transform], radii, kappa, T)
    rows = np.array([0, 2, 3])
    bodies = StackedPredictions(pos[rows], vel[rows], polys[rows], np.zeros(3))
    stacked.record(0, 0, Estimate(np.zeros(11), own[0]), pos[n_o], bodies, lasts[0])
    assert np.array_equal(stacked.dense()["chance_g"][0, 0], expected[0][0], equal_nan=True)


def test_block_draws_are_the_per_step_draws():
    one, blocks = np.random.default_rng(5), np.random.default_rng(5)
    draws = _Draws(blocks, (3, 6), 1100)  # more steps than one block
    for k in range(1100):
        expected = np.array([one.normal(size=6) for _ in range(3)])
        assert np.array_equal(draws.at(k), expected)


def test_the_components_compile_their_kernels_when_built():
    """Nothing specialises after construction: the calls of a filter, a tracker, a
    plant and the records add no signature to their kernels."""
    from ccmpc.estimation import covariance as cov
    from ccmpc.estimation import horizon_covariance, kalman
    from ccmpc.sim import encounter_kernels

    rng = np.random.default_rng(6)
    f = _filter(rng)
    t = ObstacleFilter(rng.normal(size=6), _spd(rng, 6), 0.5, 0.09)
    plant = ModelPlant(MODEL, np.zeros(MODEL.n_x), 2, np.full(MODEL.n_x, 1e-3), rng)
    obstacle = Ellipsoid([0.0, 0.0, 0.0], [0.2, 0.0, 0.0], [0.3, 0.5, 0.4], [0.3, 0.1, 0.6])
    rec = EncounterRecorder(2, 2, [obstacle.transform], [0.1, 0.2], 2.3, 1.0)
    kernels = [
        kalman.joseph_update,
        kalman.input_predict,
        kalman.linear_predict,
        horizon_covariance.horizon_poly,
        cov.cv_poly,
        encounter_kernels.record_step,
        encounter_kernels.truth_step,
        compiled_batch(MODEL).plant_steps,
    ]
    before = [len(k.signatures) for k in kernels]
    assert all(before)
    f.correct(rng.normal(size=6))
    f.predict(np.zeros(MODEL.n_u))
    bodies = [t.prediction(0.5), f.prediction(0.1)]
    t.predict(0.01)
    t.correct(rng.normal(size=3))
    plant.step(np.zeros(MODEL.n_u), 0.01)
    estimate = f.estimate()
    rec.record(0, 0, estimate, estimate.x[6:9], bodies, np.zeros(3))
    rec.truth(0, np.zeros((2, 3)), np.ones((1, 3)))
    assert [len(k.signatures) for k in kernels] == before


def test_records_refuse_a_wrong_number_of_bodies():
    from ccmpc.errors import InvalidArgumentError

    rec = EncounterRecorder(1, 3, [], [0.1, 0.1, 0.1], 2.3, 1.0)
    body = BodyPrediction(np.zeros(3), np.zeros(3), np.zeros((4, 6)))
    with pytest.raises(InvalidArgumentError, match="records 2 bodies"):
        rec.record(0, 0, Estimate(np.zeros(11), np.zeros((4, 6))), np.ones(3), [body], np.ones(3))
