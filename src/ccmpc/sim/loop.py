"""The closed loop: one pass per control period over the components, nothing else.

Per period Ts (docs/explanation/architecture.md): every vehicle's sensor measures its
plant and its estimator corrects; every obstacle's tracker predicts and, when the
obstacle is detected, corrects with a noisy position; the predictions of all bodies
are formed once (the other UAVs' as the communication settings deliver them,
:mod:`ccmpc.sim.communication`); each vehicle's controller commands from its
estimate, its reference and the predictions of the other bodies; the log records;
each plant moves over Ts with its command held and each estimator predicts with it.
The run stops early, with :attr:`RunStatus.NUMERICAL_FAILURE`, when a true state or
a command is not finite.
"""

from __future__ import annotations

import gc
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ccmpc.components import Controller, Estimator, Plant, Reference, Sensor
from ccmpc.sim.communication import InstantNetwork, NeighbourNetwork
from ccmpc.sim.components import RunStatus, timed_command
from ccmpc.sim.log import RunLog

__all__ = ["ClosedLoop", "TrackedObstacle", "Vehicle", "run_loop"]


@dataclass
class Vehicle:
    """One UAV's components; ``size``: its radius (m)."""

    plant: Plant
    sensor: Sensor
    estimator: Estimator
    controller: Controller
    reference: Callable[[float], Reference]
    size: float
    position: slice  # of the state vector


@dataclass
class TrackedObstacle:
    """One obstacle: its true centre at each step (K, 3), sensor, tracker, size (m),
    and whether it is detected at each step ((K,) booleans; None: at every step)."""

    positions: np.ndarray
    sensor: Sensor
    tracker: Estimator
    size: float
    detected: np.ndarray | None = None


@dataclass
class ClosedLoop:
    vehicles: list[Vehicle]
    obstacles: list[TrackedObstacle]
    sampling_time: float  # s
    #: how the UAVs learn about each other (:mod:`ccmpc.sim.communication`)
    network: InstantNetwork | NeighbourNetwork = field(default_factory=InstantNetwork)


def run_loop(
    loop: ClosedLoop,
    log: RunLog,
    progress: Callable[[float], None] | None = None,
    *,
    compiled: bool = True,
    threads: int = 1,
) -> RunStatus:
    """Run the loop over the log's time steps; returns how it ended.

    With ``compiled`` (the default) and components that all have a compiled form,
    the compiled step (:mod:`ccmpc.sim.fast_loop`) runs the same loop with the same
    results bit for bit, the commands of each step on up to ``threads`` threads
    (:mod:`ccmpc.sim.command_pool`, the same results again); otherwise the
    components are called one by one here, on one thread.

    While it runs, every object that existed before it (the OCPs' SymPy trees and
    caches: some 10^5 objects) is frozen out of the garbage collector's scans
    (:func:`gc.freeze`), so that a full collection in the middle of a control
    step walks only what the loop itself allocated.
    """
    gc.freeze()
    try:
        return _run_loop(loop, log, progress, compiled, threads)
    finally:
        gc.unfreeze()


def _run_loop(loop, log, progress, compiled, threads) -> RunStatus:
    if compiled:
        from ccmpc.sim.fast_loop import fast_path_refusal, run_fast_loop

        if fast_path_refusal(loop, log) is None:
            return run_fast_loop(loop, log, progress, threads)
    ts, last = loop.sampling_time, log.t.size - 1
    vehicles, obstacles = loop.vehicles, loop.obstacles
    for k, t in enumerate(log.t):
        for v in vehicles:
            v.estimator.correct(v.sensor.measure(v.plant.state))
        for o in obstacles:
            if k > 0:
                o.tracker.predict(ts)
            reading = o.sensor.measure(o.positions[k])
            if o.detected is None or o.detected[k]:
                o.tracker.correct(reading)
        bodies = [o.tracker.prediction(o.size) for o in obstacles]
        loop.network.deliver(k, t, [v.estimator.prediction(v.size) for v in vehicles])
        estimates = [v.estimator.estimate() for v in vehicles]
        for i, v in enumerate(vehicles):
            reference = v.reference(t)
            others = bodies + loop.network.view(i)
            u, info, *seconds = timed_command(v.controller, t, estimates[i], reference, others)
            loop.network.share_plan(i, v.controller)
            log.command(k, i, u, info, *seconds, reference.position)
            log.encounters(k, i, estimates[i], estimates[i].x[v.position], others, info)
        log.state(
            k,
            np.array([v.plant.state[v.position] for v in vehicles]),
            np.array([e.x[v.position] for e, v in zip(estimates, vehicles, strict=True)]),
            np.array([o.positions[k] for o in obstacles]).reshape(len(obstacles), 3),
        )
        if k == last:
            break
        if not np.all(np.isfinite(log.u[k])):
            log.truncate(k + 1)
            return RunStatus.NUMERICAL_FAILURE
        for i, v in enumerate(vehicles):
            v.plant.step(log.u[k, i], ts)
        for i, v in enumerate(vehicles):
            v.estimator.predict(log.u[k, i])
        if not all(np.all(np.isfinite(v.plant.state)) for v in vehicles):
            log.truncate(k + 1)
            return RunStatus.NUMERICAL_FAILURE
        if progress is not None:
            progress((k + 1) / last)
    return RunStatus.COMPLETED
