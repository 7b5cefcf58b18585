"""The compiled step's kernels against the Python components they replace, on
random inputs: the same bits (``np.array_equal``), not merely close."""

from __future__ import annotations

import numpy as np
import pytest

from ccmpc.estimation import ObstacleFilter, VehicleFilter
from ccmpc.estimation import compiled as ek
from ccmpc.estimation._lapack import AVAILABLE, solve
from ccmpc.estimation.covariance import cv_position_covariance_poly
from ccmpc.estimation.predictor import BodyPrediction, Estimate
from ccmpc.plants import ModelPlant
from ccmpc.sim.compiled_records import record_step, truth_step, violation_probabilities
from ccmpc.sim.fast_loop import _Draws
from ccmpc.sim.records import EncounterRecorder
from ccmpc.vehicles import AttitudeMultirotor
from ccmpc.vehicles.compiled import compiled_batch
from ccmpc.world.obstacles import Ellipsoid

pytestmark = [
    pytest.mark.unit,
    pytest.mark.skipif(not AVAILABLE, reason="NumPy without its bundled OpenBLAS"),
]

MODEL = AttitudeMultirotor()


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


def test_solve_is_numpys():
    rng = np.random.default_rng(0)
    for _ in range(200):
        A, B = rng.normal(size=(6, 6)), rng.normal(size=(6, 11))
        assert np.array_equal(solve(A, B), np.linalg.solve(A, B))


def test_joseph_update_and_predictions_match_the_filters():
    rng = np.random.default_rng(1)
    for _ in range(50):
        f = _filter(rng)
        y = rng.normal(size=6)
        x, P = ek.joseph_update(f.x, f.P, y, f.H, f.R)
        f.correct(y)
        assert np.array_equal(x, f.x) and np.array_equal(P, f.P)
        u = rng.normal(size=MODEL.n_u) * 0.2
        forcing = compiled_batch(MODEL).forcings(u[None, :], MODEL.n_x)[0]
        assert np.array_equal(forcing, f.forcing(u))
        x, P = ek.input_predict(
            f.x, f.P, np.ascontiguousarray(f.Ad), np.ascontiguousarray(f.Bint), forcing, f.Q
        )
        f.predict(u)
        assert np.array_equal(x, f.x) and np.array_equal(P, f.P)
        # the own cubic over the horizon and the constant-velocity prediction
        M, S, pinv = f._horizon_operators(*f.horizon)
        cols, count = ek.nonzero_columns(M)
        poly = ek.horizon_poly(f.P, M, S, np.ascontiguousarray(pinv), cols, count)
        assert np.array_equal(poly, f.horizon_covariance_poly(*f.horizon))
        out = np.empty((4, 6))
        pv = np.array(f.pv_indices)
        ek.cv_poly(f.P, pv[:3], pv[3:], f.prediction_std**2 / 3.0, out)
        assert np.array_equal(out, f.prediction().covariance_poly)


def test_obstacle_tracker_kernels_match():
    rng = np.random.default_rng(2)
    for _ in range(50):
        t = ObstacleFilter(rng.normal(size=6), _spd(rng, 6), 0.5, 0.09)
        F, Q = t.transition(0.01)
        x, P = ek.linear_predict(t.x, t.P, F, Q)
        t.predict(0.01)
        assert np.array_equal(x, t.x) and np.array_equal(P, t.P)
        y = rng.normal(size=3)
        x, P = ek.joseph_update(t.x, t.P, y, *t.measurement_model())
        t.correct(y)
        assert np.array_equal(x, t.x) and np.array_equal(P, t.P)
        out = np.empty((4, 6))
        ek.cv_poly(t.P, np.arange(3), np.arange(3, 6), t.accel_std**2 / 3.0, out)
        assert np.array_equal(out, cv_position_covariance_poly(t.P, t.accel_std))


def test_plant_steps_match_the_model_plant():
    rng = np.random.default_rng(3)
    batch = compiled_batch(MODEL)
    for substeps in (1, 3):
        X = rng.normal(size=(3, MODEL.n_x)) * 0.3
        U = rng.normal(size=(3, MODEL.n_u)) * 0.2
        noise = rng.normal(size=(3, MODEL.n_x)) * 1e-3
        out = batch.plant_steps(X, U, 0.01, substeps, noise, True)
        for i in range(3):
            plant = ModelPlant(MODEL, X[i], substeps)
            plant.step(U[i], 0.01)
            assert np.array_equal(out[i], plant.state + noise[i])


def test_record_and_truth_kernels_match_the_recorder():
    rng = np.random.default_rng(4)
    obstacle = Ellipsoid([0.0, 0.0, 0.0], [0.2, 0.0, 0.0], [0.3, 0.5, 0.4], [0.3, 0.1, 0.6])
    n, n_o, radii = 3, 1, [0.1, 0.15, 0.2]
    reference = EncounterRecorder(1, n, [obstacle.transform], radii, 2.3, 1.0)
    compiled = EncounterRecorder(1, n, [obstacle.transform], radii, 2.3, 1.0)
    stats = np.full((1, n, n_o + n - 1, 2, 2), np.nan)
    pos, vel = rng.normal(size=(n_o + n, 3)), rng.normal(size=(n_o + n, 3))
    polys = np.abs(rng.normal(size=(n_o + n, 4, 6))) * 1e-3
    p_true = pos[n_o:] + rng.normal(size=(n, 3)) * 0.05
    for i in range(n):
        own = np.abs(rng.normal(size=(4, 6))) * 1e-3
        last = pos[n_o + i] + rng.normal(size=3)
        rows = [0] + [n_o + j for j in range(n) if j != i]
        bodies = [BodyPrediction(pos[r], vel[r], polys[r]) for r in rows]
        reference.record(0, i, Estimate(np.zeros(11), own), pos[n_o + i], bodies, last)
        omegas = np.array([obstacle.transform(radii[i])] + [np.eye(3)] * (n - 1))
        offsets = np.array([1.0] + [radii[i] + radii[j] for j in range(n) if j != i])
        record_step(
            0,
            i,
            own,
            pos[n_o + i],
            last,
            pos,
            vel,
            polys,
            np.array(rows),
            omegas,
            offsets,
            2.3,
            1.0,
            compiled.chance_g,
            stats,
            compiled._halfspaces,
        )
    compiled.violation_probability[:] = violation_probabilities(stats)
    reference.truth(0, p_true, pos[:n_o])
    truth_step(0, p_true, pos[:n_o], compiled._halfspaces, compiled.in_violating_halfspace)
    for name, a in reference.arrays().items():
        assert np.array_equal(a, compiled.arrays()[name], equal_nan=True), name


def test_block_draws_are_the_per_step_draws():
    one, blocks = np.random.default_rng(5), np.random.default_rng(5)
    draws = _Draws(blocks, (3, 6), 1100)  # more steps than one block
    for k in range(1100):
        expected = np.array([one.normal(size=6) for _ in range(3)])
        assert np.array_equal(draws.at(k), expected)
