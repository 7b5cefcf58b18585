"""The compiled simulation step: the loop of :mod:`ccmpc.sim.loop` with the
plants, sensors, filters, trackers, covariance cubics and encounter records of
all bodies batched into arrays and advanced by numba kernels, one call per phase.

It applies when every component is of a kind with a compiled form
(:func:`fast_path_refusal` says why not otherwise, and the loop then calls the
components one by one):

* plants: :class:`~ccmpc.plants.ModelPlant` of one model integrating its own
  compiled dynamics (no wind, no perturbed model, not RotorPy), one process-noise
  stream for all;
* sensors: :class:`~ccmpc.sensors.StateSensor` (no latency, no dropouts) sharing
  one stream, the obstacles' :class:`~ccmpc.sensors.PositionSensor` sharing another;
* estimators: :class:`~ccmpc.estimation.VehicleFilter` (not the raw readings) and
  the constant-velocity :class:`~ccmpc.estimation.ObstacleFilter`.

The controllers still run one by one in Python, timed as in the slow path.

Same numbers, bit for bit: every kernel repeats its Python original's
operations in the same order (:mod:`ccmpc.estimation.compiled`,
:mod:`ccmpc.sim.compiled_records`, :func:`ccmpc.vehicles.compiled.compiled_batch`),
and the random numbers are drawn by NumPy from the same streams: a component
draws a fixed-size sample per use from a stream of its own kind, so drawing
``block`` steps of all components of a kind in one call gives the same numbers
in the same order. The controllers receive fresh copies of the estimates and
predictions, as in the slow path.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numba import njit

from ccmpc.estimation import ObstacleFilter, VehicleFilter, _lapack
from ccmpc.estimation.compiled import (
    cv_poly,
    horizon_poly,
    input_predict,
    joseph_update,
    linear_predict,
    nonzero_columns,
)
from ccmpc.estimation.predictor import Estimate, StackedPredictions
from ccmpc.plants import ModelPlant
from ccmpc.sensors import PositionSensor, StateSensor
from ccmpc.sim.communication import InstantNetwork
from ccmpc.sim.compiled_records import RecordArrays, truth_step
from ccmpc.sim.components import RunStatus, timed_command
from ccmpc.sim.log import RunLog
from ccmpc.sim.records import EncounterRecorder
from ccmpc.vehicles.compiled import compiled_batch

__all__ = ["fast_path_refusal", "run_fast_loop"]

#: steps of random numbers drawn per call to a stream
_BLOCK = 512


def fast_path_refusal(loop, log: RunLog) -> str | None:
    """None when the compiled step can run ``loop``, else why not (one sentence)."""
    if not isinstance(loop.network, InstantNetwork):
        return "shared plans, message delay or loss ([communication]) run in the Python loop"
    if not _lapack.AVAILABLE:
        return "NumPy is not linked against its bundled OpenBLAS"
    vehicles, obstacles = loop.vehicles, loop.obstacles
    if not vehicles:
        return "no vehicles"
    for v in vehicles:
        if type(v.plant) is not ModelPlant or not v.plant.compiled or v.plant.wind is not None:
            return f"plant {type(v.plant).__name__} has no compiled form"
        if type(v.sensor) is not StateSensor:
            return f"sensor {type(v.sensor).__name__} has no compiled form"
        if type(v.estimator) is not VehicleFilter:
            return f"estimator {type(v.estimator).__name__} has no compiled form"
    for o in obstacles:
        if type(o.tracker) is not ObstacleFilter or type(o.sensor) is not PositionSensor:
            return "obstacle tracker or sensor without a compiled form"
    first = vehicles[0]
    plants = [v.plant for v in vehicles]
    if any(p.model != first.plant.model or p.substeps != first.plant.substeps for p in plants):
        return "plants of different models or substeps"
    if len({p.process_std is None for p in plants}) > 1:
        return "some plants without process noise"
    if any(not np.array_equal(v.sensor.indices, first.sensor.indices) for v in vehicles):
        return "sensors measuring different entries"
    if any(not np.array_equal(v.estimator.H, first.estimator.H) for v in vehicles):
        return "filters of different measurement models"
    streams = [
        {id(p.rng) for p in plants if p.process_std is not None},
        {id(v.sensor.rng) for v in vehicles},
        {id(o.sensor.rng) for o in obstacles},
    ]
    if any(len(s) > 1 for s in streams):
        return "components of one kind drawing from different streams"
    ids = [i for s in streams for i in s]
    if len(ids) != len(set(ids)):
        return "components of different kinds sharing a random stream"
    if log.records is not None and type(log.records) is not EncounterRecorder:
        return "records of an unknown kind"
    return None


class _Draws:
    """Standard normal draws of ``shape`` per step from one stream, ``_BLOCK`` steps
    per call (the same numbers, in the same order, as one call per step and body)."""

    def __init__(self, rng: np.random.Generator | None, shape: tuple[int, ...], steps: int):
        self.rng, self.shape, self.steps = rng, shape, steps
        self.start, self.block = 0, np.empty((0, *shape))

    def at(self, k: int) -> np.ndarray:
        if k >= self.start + self.block.shape[0]:
            self.start = k
            count = min(_BLOCK, self.steps - k)
            self.block = self.rng.normal(size=(count, *self.shape))
        return self.block[k - self.start]


@dataclass
class _State:
    """The batched components (n vehicles, n_o obstacles; n_x states, m readings)."""

    X_true: np.ndarray  # (n, n_x) true states
    X: np.ndarray  # (n, n_x) filter means
    P: np.ndarray  # (n, n_x, n_x) filter covariances
    XO: np.ndarray  # (n_o, 6) obstacle tracker means
    PO: np.ndarray  # (n_o, 6, 6)


@njit(cache=True, error_model="numpy")
def _observe(
    k,
    X_true,
    indices,
    draws,
    sensor_std,
    Y,
    obstacle_truth,
    obstacle_draws,
    obstacle_std,
    X,
    P,
    H,
    R,
    YO,
    XO,
    PO,
    FO,
    QO,
    HO,
    RO,
    M,
    S,
    pinv,
    cols,
    count,
    pv,
    q_own,
    q_obstacle,
    own_polys,
    body_pos,
    body_vel,
    body_polys,
):
    """One step's readings (the truth plus the standard normal draws times the
    sensors' std, into Y and YO), corrections, obstacle predictions, own cubics and
    body predictions (obstacles first, then the vehicles) of all bodies, in place."""
    n, n_o = X.shape[0], XO.shape[0]
    for i in range(n):
        for j in range(indices.size):
            Y[i, j] = X_true[i, indices[j]] + draws[i, j] * sensor_std[i, j]
    for o in range(n_o):
        for j in range(3):
            YO[o, j] = obstacle_truth[o, j] + obstacle_draws[o, j] * obstacle_std[o]
    for i in range(n):
        X[i], P[i] = joseph_update(X[i], P[i], Y[i], H, R[i])
    obstacle_pv = np.arange(6)
    for o in range(n_o):
        if k > 0:
            XO[o], PO[o] = linear_predict(XO[o], PO[o], FO[o], QO[o])
        XO[o], PO[o] = joseph_update(XO[o], PO[o], YO[o], HO[o], RO[o])
        body_pos[o] = XO[o, :3]
        body_vel[o] = XO[o, 3:]
        cv_poly(PO[o], obstacle_pv[:3], obstacle_pv[3:], q_obstacle[o], body_polys[o])
    for i in range(n):
        own_polys[i] = horizon_poly(P[i], M[i], S[i], pinv[i], cols[i], count[i])
        body_pos[n_o + i] = X[i, pv[i, :3]]
        body_vel[n_o + i] = X[i, pv[i, 3:]]
        cv_poly(P[i], pv[i, :3], pv[i, 3:], q_own[i], body_polys[n_o + i])


@njit(cache=True, error_model="numpy")
def _all_finite(a):
    """np.all(np.isfinite(a)) for a 2-D array, without the temporary."""
    for i in range(a.shape[0]):
        for j in range(a.shape[1]):
            if not math.isfinite(a[i, j]):
                return False
    return True


@njit(cache=True, error_model="numpy")
def _predict_all(X, P, Ad, Bint, forcing, Q):
    for i in range(X.shape[0]):
        X[i], P[i] = input_predict(X[i], P[i], Ad[i], Bint[i], forcing[i], Q[i])


def run_fast_loop(loop, log: RunLog, progress: Callable[[float], None] | None = None) -> RunStatus:
    """:func:`ccmpc.sim.loop.run_loop` through the compiled step (the loop must pass
    :func:`fast_path_refusal`); the components hold the final state afterwards."""
    vehicles, obstacles = loop.vehicles, loop.obstacles
    ts, K, last = loop.sampling_time, log.t.size, log.t.size - 1
    n, n_o = len(vehicles), len(obstacles)
    plants = [v.plant for v in vehicles]
    filters = [v.estimator for v in vehicles]
    trackers = [o.tracker for o in obstacles]
    model = plants[0].model
    batch = compiled_batch(model)
    n_x = model.n_x
    s = _State(
        np.array([p.state for p in plants], dtype=float),
        np.array([f.x for f in filters], dtype=float),
        np.array([f.P for f in filters], dtype=float),
        np.array([t.x for t in trackers], dtype=float).reshape(n_o, 6),
        np.array([t.P for t in trackers], dtype=float).reshape(n_o, 6, 6),
    )
    # constant operators, stacked per body
    sensor = vehicles[0].sensor
    indices = sensor.indices
    sensor_std = np.array([np.broadcast_to(v.sensor.std, indices.shape) for v in vehicles])
    H = filters[0].H
    R = np.array([f.R for f in filters])
    Ad = np.array([f.Ad for f in filters])
    Bint = np.array([f.Bint for f in filters])
    Q = np.array([f.Q for f in filters])
    ops = [f._horizon_operators(*f.horizon) for f in filters]
    M = np.array([o[0] for o in ops])
    S = np.array([o[1] for o in ops])
    pinv = np.array([o[2] for o in ops])
    nz = [nonzero_columns(o[0]) for o in ops]
    cols = np.array([c for c, _ in nz])
    count = np.array([c for _, c in nz])
    pv = np.array([f.pv_indices for f in filters], dtype=np.int64)
    q_own = np.array([f.prediction_std**2 / 3.0 for f in filters])
    transitions = [t.transition(ts) for t in trackers]
    measurements = [t.measurement_model() for t in trackers]
    FO = np.array([f for f, _ in transitions]).reshape(n_o, 6, 6)
    QO = np.array([q for _, q in transitions]).reshape(n_o, 6, 6)
    HO = np.array([h for h, _ in measurements]).reshape(n_o, 3, 6)
    RO = np.array([r for _, r in measurements]).reshape(n_o, 3, 3)
    q_obstacle = np.array([t.accel_std**2 / 3.0 for t in trackers])
    obstacle_std = np.array([o.sensor.std for o in obstacles])
    body_sizes = np.array([float(o.size) for o in obstacles] + [float(v.size) for v in vehicles])
    # per UAV, the rows of the bodies it sees: the obstacles, then the other UAVs
    others_of = [
        np.array([*range(n_o), *(n_o + j for j in range(n) if j != i)], dtype=np.intp)
        for i in range(n)
    ]
    positions = np.array([o.positions for o in obstacles]).reshape(n_o, K, 3)
    position = vehicles[0].position
    # the random streams (one per kind of component)
    with_noise = plants[0].process_std is not None
    process_std = np.array([p.process_std if with_noise else np.zeros(n_x) for p in plants])
    process = _Draws(plants[0].rng if with_noise else None, (n, n_x), last)
    readings = _Draws(sensor.rng, (n, indices.size), K)
    obstacle_draws = _Draws(obstacles[0].sensor.rng if n_o else None, (n_o, 3), K)
    # per-step outputs
    Y = np.empty((n, indices.size))
    YO = np.empty((n_o, 3))
    no_obstacle_draws = np.empty((0, 3))
    own_polys = np.empty((n, 4, 6))
    body_pos = np.empty((n_o + n, 3))
    body_vel = np.empty((n_o + n, 3))
    body_polys = np.empty((n_o + n, 4, 6))
    recorder = log.records
    rec = RecordArrays(recorder, n, n_o, K) if recorder is not None else None
    status = RunStatus.COMPLETED
    try:
        for k, t in enumerate(log.t):
            _observe(
                k,
                s.X_true,
                indices,
                readings.at(k),
                sensor_std,
                Y,
                positions[:, k],
                obstacle_draws.at(k) if n_o else no_obstacle_draws,
                obstacle_std,
                s.X,
                s.P,
                H,
                R,
                YO,
                s.XO,
                s.PO,
                FO,
                QO,
                HO,
                RO,
                M,
                S,
                pinv,
                cols,
                count,
                pv,
                q_own,
                q_obstacle,
                own_polys,
                body_pos,
                body_vel,
                body_polys,
            )
            X_now, own_now = s.X.copy(), own_polys.copy()
            estimates = [Estimate(X_now[i], own_now[i]) for i in range(n)]
            infos = []
            for i, v in enumerate(vehicles):
                reference = v.reference(t)
                # the bodies UAV i sees, stacked: copies of this step's rows (the next
                # step overwrites the work arrays, never these)
                rows = others_of[i]
                others = StackedPredictions(
                    body_pos[rows], body_vel[rows], body_polys[rows], body_sizes[rows]
                )
                u, info, *seconds = timed_command(v.controller, t, estimates[i], reference, others)
                log.command(k, i, u, info, *seconds, reference.position)
                infos.append(info)
            if rec is not None:  # after the commands: they see copies, not these arrays
                rec.record_team(k, own_now, X_now[:, position], infos, body_pos, body_vel,
                                body_polys)  # fmt: skip
            log.p[k] = s.X_true[:, position]
            log.p_hat[k] = s.X[:, position]
            log.obstacle_p[k] = positions[:, k]
            if rec is not None:
                truth_step(k, log.p[k], log.obstacle_p[k], rec.halfspaces, rec.inside)
            if k == last:
                break
            if not _all_finite(log.u[k]):
                status = RunStatus.NUMERICAL_FAILURE
                break
            U = np.ascontiguousarray(log.u[k])
            noise = process.at(k) * process_std if with_noise else process_std
            s.X_true = batch.plant_steps(s.X_true, U, ts, plants[0].substeps, noise, with_noise)
            _predict_all(s.X, s.P, Ad, Bint, batch.forcings(U, n_x), Q)
            if not _all_finite(s.X_true):
                status = RunStatus.NUMERICAL_FAILURE
                break
            if progress is not None:
                progress((k + 1) / last)
    finally:
        _write_back(s, plants, filters, trackers)
    if rec is not None:
        rec.finish(k + 1)
    if status is RunStatus.NUMERICAL_FAILURE:
        log.truncate(k + 1)
    return status


def _write_back(s: _State, plants, filters, trackers) -> None:
    """Leave the components in the state the Python loop would have left them."""
    for i, p in enumerate(plants):
        p.state = s.X_true[i].copy()
    for i, f in enumerate(filters):
        f.x, f.P = s.X[i].copy(), s.P[i].copy()
    for o, t in enumerate(trackers):
        t.x, t.P = s.XO[o].copy(), s.PO[o].copy()
