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

The controllers still run one by one in Python, timed as in the slow path. When
every controller has a neighbourhood (slotted OCPs), one k-d tree query per step
over the UAVs' estimated positions finds each UAV's candidates for its UAV slots
(:func:`nearby_uavs`, at the neighbourhoods' ``candidate_radius``): the slots are
those of a ranking of every UAV, at a cost that does not grow with n^2.

Same numbers, bit for bit: the components' own kernels do the arithmetic in
both loops (the filters' :mod:`ccmpc.estimation.kalman`,
:mod:`ccmpc.estimation.horizon_covariance` and
:func:`ccmpc.estimation.covariance.cv_poly`, the records'
:mod:`ccmpc.sim.encounter_kernels`, the plants'
:func:`ccmpc.vehicles.compiled.compiled_batch`); here they run for all bodies from
one kernel per phase. The random numbers are drawn by NumPy from the same streams: a component
draws a fixed-size sample per use from a stream of its own kind, so drawing
``block`` steps of all components of a kind in one call gives the same numbers
in the same order. The controllers receive fresh copies of the estimates and
predictions, as in the slow path.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from types import ModuleType
from typing import NamedTuple

import numpy as np
from numba import njit
from scipy.spatial import cKDTree

from ccmpc.estimation import ObstacleFilter, VehicleFilter
from ccmpc.estimation.covariance import cv_poly
from ccmpc.estimation.horizon_covariance import horizon_poly
from ccmpc.estimation.kalman import input_predict, joseph_update, linear_predict
from ccmpc.estimation.predictor import Estimate, StackedPredictions
from ccmpc.plants import ModelPlant
from ccmpc.sensors import PositionSensor, StateSensor
from ccmpc.sim.command_pool import CommandPool
from ccmpc.sim.communication import InstantNetwork
from ccmpc.sim.components import RunStatus, timed_command
from ccmpc.sim.log import RunLog
from ccmpc.sim.records import EncounterRecorder
from ccmpc.vehicles.compiled import compiled_batch

__all__ = ["fast_path_refusal", "nearby_uavs", "run_fast_loop"]

#: steps of random numbers drawn per call to a stream
_BLOCK = 512


def fast_path_refusal(loop, log: RunLog) -> str | None:
    """None when the compiled step can run ``loop``, else why not (one sentence)."""
    if not isinstance(loop.network, InstantNetwork):
        return "shared plans, message delay or loss ([communication]) run in the Python loop"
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
    return _batch_refusal(loop, log)


def _batch_refusal(loop, log: RunLog) -> str | None:
    """Why components of compiled kinds cannot share one batch (None if they can)."""
    vehicles, obstacles = loop.vehicles, loop.obstacles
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


class VehicleArrays(NamedTuple):
    """The vehicles' plants, sensors and filters stacked (n vehicles, n_x states,
    m readings, K horizon stages)."""

    X_true: np.ndarray  # (n, n_x) true states
    indices: np.ndarray  # (m,) state entries the sensors measure
    sensor_std: np.ndarray  # (n, m) their standard deviations
    Y: np.ndarray  # (n, m) this step's readings
    X: np.ndarray  # (n, n_x) filter means
    P: np.ndarray  # (n, n_x, n_x) filter covariances
    H: np.ndarray  # (m, n_x) measurement matrix (one for all)
    R: np.ndarray  # (n, m, m) measurement noise
    Ad: np.ndarray  # (n, n_x, n_x) the filters' time update
    Bint: np.ndarray  # (n, n_x, n_x)
    Q: np.ndarray  # (n, n_x, n_x) process noise per period
    M: np.ndarray  # (n, K, 3, n_x) the horizon operators (HorizonOperators)
    S: np.ndarray  # (n, K, 3, 3)
    pinv: np.ndarray  # (n, 4, K)
    cols: np.ndarray  # (n, K, 3, n_x)
    count: np.ndarray  # (n, K, 3)
    pv: np.ndarray  # (n, 6) state indices of the position, then the velocity
    q_own: np.ndarray  # (n,) prediction_std^2 / 3 (m^2/s^3)
    own_polys: np.ndarray  # (n, 4, 6) this step's own covariance cubics


class ObstacleArrays(NamedTuple):
    """The obstacles' sensors and trackers stacked (n_o obstacles)."""

    X: np.ndarray  # (n_o, 6) tracker means [p, v]
    P: np.ndarray  # (n_o, 6, 6)
    F: np.ndarray  # (n_o, 6, 6) time update over one period
    Q: np.ndarray  # (n_o, 6, 6)
    H: np.ndarray  # (n_o, 3, 6) position measurement
    R: np.ndarray  # (n_o, 3, 3)
    q: np.ndarray  # (n_o,) accel_std^2 / 3 (m^2/s^3)
    sensor_std: np.ndarray  # (n_o,) position sensor std (m)
    Y: np.ndarray  # (n_o, 3) this step's readings


class BodyArrays(NamedTuple):
    """Every body's prediction this step (the obstacles, then the vehicles)."""

    positions: np.ndarray  # (n_o + n, 3) m
    velocities: np.ndarray  # (n_o + n, 3) m/s
    polys: np.ndarray  # (n_o + n, 4, 6) position covariance cubics


@njit(cache=True, error_model="numpy")
def _observe(k, v, o, bodies, draws, obstacle_truth, obstacle_draws, detected):
    """One step's readings (the truth plus the standard normal draws times the
    sensors' std), corrections (of the obstacles ``detected``, (n_o,) booleans),
    obstacle predictions, own cubics and body predictions of vehicles v and
    obstacles o, in place."""
    n, n_o = v.X.shape[0], o.X.shape[0]
    for i in range(n):
        for j in range(v.indices.size):
            v.Y[i, j] = v.X_true[i, v.indices[j]] + draws[i, j] * v.sensor_std[i, j]
    for b in range(n_o):
        for j in range(3):
            o.Y[b, j] = obstacle_truth[b, j] + obstacle_draws[b, j] * o.sensor_std[b]
    for i in range(n):
        v.X[i], v.P[i] = joseph_update(v.X[i], v.P[i], v.Y[i], v.H, v.R[i])
    obstacle_pv = np.arange(6)
    for b in range(n_o):
        if k > 0:
            o.X[b], o.P[b] = linear_predict(o.X[b], o.P[b], o.F[b], o.Q[b])
        if detected[b]:
            o.X[b], o.P[b] = joseph_update(o.X[b], o.P[b], o.Y[b], o.H[b], o.R[b])
        bodies.positions[b] = o.X[b, :3]
        bodies.velocities[b] = o.X[b, 3:]
        cv_poly(o.P[b], obstacle_pv[:3], obstacle_pv[3:], o.q[b], bodies.polys[b])
    for i in range(n):
        v.own_polys[i] = horizon_poly(v.P[i], v.M[i], v.S[i], v.pinv[i], v.cols[i], v.count[i])
        bodies.positions[n_o + i] = v.X[i, v.pv[i, :3]]
        bodies.velocities[n_o + i] = v.X[i, v.pv[i, 3:]]
        cv_poly(v.P[i], v.pv[i, :3], v.pv[i, 3:], v.q_own[i], bodies.polys[n_o + i])


@njit(cache=True, error_model="numpy")
def _all_finite(a):
    """np.all(np.isfinite(a)) for a 2-D array, without the temporary."""
    for i in range(a.shape[0]):
        for j in range(a.shape[1]):
            if not math.isfinite(a[i, j]):
                return False
    return True


@njit(cache=True, error_model="numpy")
def _predict_all(v, forcing):
    """Every vehicle filter's time update with its input's forcing term (n, n_x)."""
    for i in range(v.X.shape[0]):
        v.X[i], v.P[i] = input_predict(v.X[i], v.P[i], v.Ad[i], v.Bint[i], forcing[i], v.Q[i])


def _vehicle_arrays(vehicles) -> VehicleArrays:
    """The vehicles' components as stacked arrays (copies: the components are not
    touched until :func:`_write_back`)."""
    filters = [v.estimator for v in vehicles]
    indices = vehicles[0].sensor.indices
    ops = [f.horizon_operators() for f in filters]
    n, m = len(vehicles), indices.size
    return VehicleArrays(
        X_true=np.array([v.plant.state for v in vehicles], dtype=float),
        indices=indices,
        sensor_std=np.array([np.broadcast_to(v.sensor.std, indices.shape) for v in vehicles]),
        Y=np.empty((n, m)),
        X=np.array([f.x for f in filters], dtype=float),
        P=np.array([f.P for f in filters], dtype=float),
        H=filters[0].H,
        R=np.array([f.R for f in filters]),
        Ad=np.array([f.Ad for f in filters]),
        Bint=np.array([f.Bint for f in filters]),
        Q=np.array([f.Q for f in filters]),
        M=np.array([h.M for h in ops]),
        S=np.array([h.S for h in ops]),
        pinv=np.array([h.pinv for h in ops]),
        cols=np.array([h.cols for h in ops]),
        count=np.array([h.count for h in ops]),
        pv=np.array([f.pv_indices for f in filters], dtype=np.int64),
        q_own=np.array([f.prediction_std**2 / 3.0 for f in filters]),
        own_polys=np.empty((n, 4, 6)),
    )


def _obstacle_arrays(obstacles, sampling_time: float) -> ObstacleArrays:
    """The obstacles' trackers and sensors as stacked arrays (copies)."""
    trackers = [o.tracker for o in obstacles]
    n_o = len(trackers)
    transitions = [t.transition(sampling_time) for t in trackers]
    measurements = [t.measurement_model() for t in trackers]
    return ObstacleArrays(
        X=np.array([t.x for t in trackers], dtype=float).reshape(n_o, 6),
        P=np.array([t.P for t in trackers], dtype=float).reshape(n_o, 6, 6),
        F=np.array([f for f, _ in transitions]).reshape(n_o, 6, 6),
        Q=np.array([q for _, q in transitions]).reshape(n_o, 6, 6),
        H=np.array([h for h, _ in measurements]).reshape(n_o, 3, 6),
        R=np.array([r for _, r in measurements]).reshape(n_o, 3, 3),
        q=np.array([t.accel_std**2 / 3.0 for t in trackers], dtype=float),
        sensor_std=np.array([o.sensor.std for o in obstacles], dtype=float),
        Y=np.empty((n_o, 3)),
    )


@dataclass
class _Batch:
    """Everything the compiled step carries from one step to the next."""

    vehicles: VehicleArrays
    obstacles: ObstacleArrays
    bodies: BodyArrays
    sizes: np.ndarray  # (n_o + n,) body radii or largest semi-axes (m)
    others_of: list[np.ndarray]  # per UAV, the body rows it sees
    obstacle_truth: np.ndarray  # (n_o, K, 3) true obstacle centres (m)
    detected: np.ndarray  # (K, n_o) whether each obstacle is detected at each step
    readings: _Draws
    obstacle_draws: _Draws | None
    process: _Draws | None  # None without process noise
    process_std: np.ndarray  # (n, n_x)
    kernels: ModuleType  # the plants' batched RK4 (compiled_batch)
    substeps: int
    #: centre distance (m) of the UAVs' neighbour search (None: no search)
    search_radius: float | None


def _batch(loop, log: RunLog) -> _Batch:
    """The loop's components as one batch (the loop must pass fast_path_refusal)."""
    vehicles, obstacles = loop.vehicles, loop.obstacles
    K, n, n_o = log.t.size, len(vehicles), len(obstacles)
    plants = [v.plant for v in vehicles]
    v = _vehicle_arrays(vehicles)
    n_x = v.X.shape[1]
    with_noise = plants[0].process_std is not None
    sizes = [float(o.size) for o in obstacles] + [float(u.size) for u in vehicles]
    return _Batch(
        vehicles=v,
        obstacles=_obstacle_arrays(obstacles, loop.sampling_time),
        bodies=BodyArrays(
            np.empty((n_o + n, 3)), np.empty((n_o + n, 3)), np.empty((n_o + n, 4, 6))
        ),
        sizes=np.array(sizes),
        # per UAV, the rows of the bodies it sees: the obstacles, then the other UAVs
        others_of=[
            np.array([*range(n_o), *(n_o + j for j in range(n) if j != i)], dtype=np.intp)
            for i in range(n)
        ],
        obstacle_truth=np.array([o.positions for o in obstacles]).reshape(n_o, K, 3),
        detected=np.array(
            [np.ones(K, bool) if o.detected is None else o.detected for o in obstacles]
        )
        .reshape(n_o, K)
        .T.copy(),
        readings=_Draws(vehicles[0].sensor.rng, (n, v.indices.size), K),
        obstacle_draws=_Draws(obstacles[0].sensor.rng, (n_o, 3), K) if n_o else None,
        process=_Draws(plants[0].rng, (n, n_x), K - 1) if with_noise else None,
        process_std=np.array([p.process_std if with_noise else np.zeros(n_x) for p in plants]),
        kernels=compiled_batch(plants[0].model),
        substeps=plants[0].substeps,
        search_radius=_search_radius(vehicles),
    )


def _search_radius(vehicles) -> float | None:
    """The radius (m) of a neighbour search that finds every UAV that may fill a slot
    of any controller (their neighbourhoods' candidate radius, with a micrometre
    to spare for rounding), or None when some controller has no neighbourhood."""
    radii = [getattr(getattr(v.controller, "neighbourhood", None), "candidate_radius", None)
             for v in vehicles]  # fmt: skip
    found = [float(r) for r in radii if r is not None]
    if len(found) < len(radii):
        return None
    return max(found) + 1e-6


def nearby_uavs(positions: np.ndarray, radius: float) -> list[np.ndarray]:
    """Per UAV i, the other UAVs whose centre is within ``radius`` (m) of its own
    (``positions`` (n, 3) m), as ascending indices among the others (UAV j is index
    j before i, j - 1 after it): a k-d tree query, which grows with n log n and the
    neighbours found, not with n^2."""
    balls = cKDTree(positions).query_ball_point(positions, radius, return_sorted=True)
    nearby = []
    for i, ball in enumerate(balls):
        found = np.array(ball, dtype=np.intp)
        found = found[found != i]
        nearby.append(found - (found > i))
    return nearby


_NO_OBSTACLE_DRAWS = np.empty((0, 3))


def _observe_all(b: _Batch, k: int) -> None:
    """Step k's readings, corrections and predictions of every body, in place."""
    obstacle_draws = b.obstacle_draws.at(k) if b.obstacle_draws else _NO_OBSTACLE_DRAWS
    truth = b.obstacle_truth[:, k]
    _observe(k, b.vehicles, b.obstacles, b.bodies, b.readings.at(k), truth, obstacle_draws,
             b.detected[k])  # fmt: skip


def _command_all(b: _Batch, loop, log: RunLog, k: int, t: float, pool: CommandPool) -> None:
    """Every controller's command at step k (from fresh copies of the estimates and
    of the bodies it sees, on the pool's threads), logged with the records."""
    v, bodies = b.vehicles, b.bodies
    X_now, own_now = v.X.copy(), v.own_polys.copy()
    nearby = None
    if b.search_radius is not None:
        n_o = b.obstacles.X.shape[0]
        nearby = nearby_uavs(bodies.positions[n_o:], b.search_radius)

    def command(i: int):
        vehicle = loop.vehicles[i]
        reference = vehicle.reference(t)
        rows = b.others_of[i]  # copies of this step's rows: the next step overwrites
        others = StackedPredictions(  # take: the rows' copies at a third of indexing's cost
            bodies.positions.take(rows, axis=0), bodies.velocities.take(rows, axis=0),
            bodies.polys.take(rows, axis=0), b.sizes.take(rows),
            None if nearby is None else nearby[i],
        )  # fmt: skip
        estimate = Estimate(X_now[i], own_now[i])
        return reference, timed_command(vehicle.controller, t, estimate, reference, others)

    infos = []
    for i, (reference, (u, info, decided, whole)) in enumerate(pool.map(command)):
        log.command(k, i, u, info, decided, whole, reference.position)
        infos.append(info)
    # after the commands: they see copies, not these arrays
    position = loop.vehicles[0].position
    log.team_encounters(k, own_now, X_now[:, position], infos, *bodies)
    log.state(k, v.X_true[:, position], v.X[:, position], b.obstacle_truth[:, k])


def _advance(b: _Batch, log: RunLog, k: int, sampling_time: float) -> RunStatus | None:
    """Every plant and filter over one period with step k's commands; a status when
    the run must stop (a command or a true state not finite), else None."""
    if not _all_finite(log.u[k]):
        return RunStatus.NUMERICAL_FAILURE
    v = b.vehicles
    U = np.ascontiguousarray(log.u[k])
    with_noise = b.process is not None
    noise = b.process.at(k) * b.process_std if with_noise else b.process_std
    steps = b.kernels.plant_steps
    v.X_true[:] = steps(v.X_true, U, sampling_time, b.substeps, noise, with_noise)
    _predict_all(v, b.kernels.forcings(U, v.X.shape[1]))
    if not _all_finite(v.X_true):
        return RunStatus.NUMERICAL_FAILURE
    return None


def run_fast_loop(
    loop, log: RunLog, progress: Callable[[float], None] | None = None, threads: int = 1
) -> RunStatus:
    """:func:`ccmpc.sim.loop.run_loop` through the compiled step (the loop must pass
    :func:`fast_path_refusal`), the commands of each step on up to ``threads``
    threads (:class:`~ccmpc.sim.command_pool.CommandPool`: the same results); the
    components hold the final state afterwards."""
    b = _batch(loop, log)
    with CommandPool(threads, len(loop.vehicles)) as pool:
        status, k = _steps(b, loop, log, progress, pool)
    if status is RunStatus.NUMERICAL_FAILURE:
        log.truncate(k + 1)
    return status


def _steps(b: _Batch, loop, log: RunLog, progress, pool: CommandPool) -> tuple[RunStatus, int]:
    """The loop's steps: how it ended and the last step k."""
    last = log.t.size - 1
    status = RunStatus.COMPLETED
    try:
        for k, t in enumerate(log.t):
            _observe_all(b, k)
            _command_all(b, loop, log, k, t, pool)
            if k == last:
                break
            stop = _advance(b, log, k, loop.sampling_time)
            if stop is not None:
                status = stop
                break
            if progress is not None:
                progress((k + 1) / last)
    finally:
        _write_back(b, loop)
    return status, k


def _write_back(b: _Batch, loop) -> None:
    """Leave the components in the state the Python loop would have left them."""
    v, o = b.vehicles, b.obstacles
    for i, vehicle in enumerate(loop.vehicles):
        vehicle.plant.state = v.X_true[i].copy()
        vehicle.estimator.x, vehicle.estimator.P = v.X[i].copy(), v.P[i].copy()
    for j, obstacle in enumerate(loop.obstacles):
        obstacle.tracker.x, obstacle.tracker.P = o.X[j].copy(), o.P[j].copy()
