"""Closed-loop simulation of a C/GMRES controller on a plant (RK4, input held).

A small harness for the generic solver (examples, tests, benchmarks): at every
sampling instant the solver is updated with the true state, its input is held
constant for one sampling period, and the plant is integrated by classical
Runge-Kutta (RK4) with ``substeps`` steps per period. The multi-UAV simulation
with noise and estimators lives in :mod:`ccmpc.sim`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ccmpc.errors import InvalidArgumentError
from ccmpc.ocp.cgmres import CGMRES

__all__ = ["ClosedLoopResult", "rk4_step", "simulate"]

Plant = Callable[[float, np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class ClosedLoopResult:
    """Time histories of one closed-loop run.

    Attributes:
        t: (K+1,) sampling instants (s).
        x: (K+1, n_x) true states at those instants.
        u: (K, n_u) inputs applied on [t_k, t_k+1).
        residual: (K,) ||F|| reported by each update.
        update_time: (K,) wall-clock seconds per :meth:`CGMRES.update`.
        status: (K,) :class:`~ccmpc.ocp.status.SolverStatus` code of each update.
        min_dummy: (K,) smallest dummy input after each update (inf without bounds).
        min_multiplier: (K,) smallest bound multiplier after each update.
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    residual: np.ndarray
    update_time: np.ndarray
    status: np.ndarray
    min_dummy: np.ndarray
    min_multiplier: np.ndarray


def rk4_step(f: Plant, t: float, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
    """One classical Runge-Kutta step of dx/dt = f(t, x, u) with u held (dt in s)."""
    k1 = f(t, x, u)
    k2 = f(t + 0.5 * dt, x + 0.5 * dt * k1, u)
    k3 = f(t + 0.5 * dt, x + 0.5 * dt * k2, u)
    k4 = f(t + dt, x + dt * k3, u)
    return x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def simulate(
    solver: CGMRES,
    x0: object,
    duration: float,
    *,
    params: object = (),
    t0: float = 0.0,
    u_guess: object | None = None,
    plant: Plant | None = None,
    substeps: int = 1,
) -> ClosedLoopResult:
    """Run the controller in closed loop for ``duration`` seconds.

    Args:
        solver: a configured :class:`CGMRES`; it is (re-)initialised at t0.
        x0: initial true state.
        duration: simulated time (s), > 0.
        params: the OCP's parameter vector, constant over the run.
        t0: initial time (s).
        u_guess: initial input guess for the zero-horizon initialisation.
        plant: f(t, x, u) of the true system; default the OCP's own dynamics.
        substeps: RK4 steps per sampling period.
    """
    # about 60 lines: one loop with its logs; a split would pass the logs around
    if not duration > 0:
        raise InvalidArgumentError(f"duration must be positive, got {duration}")
    if substeps < 1:
        raise InvalidArgumentError(f"substeps must be >= 1, got {substeps}")
    comp = solver.compiled
    p = np.ascontiguousarray(params, dtype=np.float64).reshape(-1)
    if plant is None:

        def plant(t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
            return comp.dynamics(t, x, u, p)

    ts = solver.sampling_time
    steps = round(duration / ts)
    x = np.array(x0, dtype=np.float64).reshape(-1)
    solver.initialize(t0, x, p, u_guess=u_guess)
    t_hist = t0 + ts * np.arange(steps + 1)
    x_hist = np.empty((steps + 1, x.size))
    u_hist = np.empty((steps, comp.n_u))
    res = np.empty(steps)
    cpu = np.empty(steps)
    status = np.empty(steps, dtype=np.int8)
    min_v = np.empty(steps)
    min_mu = np.empty(steps)
    x_hist[0] = x
    h = ts / substeps
    for k in range(steps):
        t = t_hist[k]
        start = time.perf_counter()
        u = solver.update(t, x, p)
        cpu[k] = time.perf_counter() - start
        info = solver.last_step
        res[k] = info.residual
        status[k] = int(info.status)
        min_v[k] = info.min_dummy
        min_mu[k] = info.min_multiplier
        u_hist[k] = u
        for s in range(substeps):
            x = rk4_step(plant, t + s * h, x, u, h)
        x_hist[k + 1] = x
    return ClosedLoopResult(t_hist, x_hist, u_hist, res, cpu, status, min_v, min_mu)
