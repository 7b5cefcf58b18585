"""A vehicle model itself as the true plant, integrated by RK4 with the input held.

The plant compiles the model's dynamics on its own
(:func:`ccmpc.vehicles.compiled.compiled_dynamics`), so that it never depends on
how a controller states its OCP, and steps through the batched RK4 kernel of
:func:`ccmpc.vehicles.compiled.compiled_batch` (as one vehicle of a batch: the
compiled simulation step advances all plants through the same kernel). After
each control period it adds process noise to the model's ``process_noise_block``
(for the paper's multirotor the acceleration states), drawn from its own random
stream. With ``wind`` set (an
air velocity, m/s) the derivative gains :func:`ccmpc.plants.wind.wind_forcing`
over the period; ``derivative`` replaces the compiled dynamics (a perturbed
model, :mod:`ccmpc.plants.perturbation`). Either integrates in Python, with
:func:`rk4_step`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ccmpc.ocp.closed_loop import rk4_step as closed_loop_rk4
from ccmpc.ocp.eager import compile_calls
from ccmpc.plants.wind import wind_forcing
from ccmpc.vehicles import AttitudeMultirotor, VehicleModel
from ccmpc.vehicles.compiled import compiled_batch, compiled_dynamics

__all__ = ["ModelPlant", "rk4_step"]


def rk4_step(
    f: Callable[[np.ndarray, np.ndarray], np.ndarray], x: np.ndarray, u: np.ndarray, h: float
) -> np.ndarray:
    """One classical Runge-Kutta step of length h (s) of the time-invariant
    dx/dt = f(x, u), u held (:func:`ccmpc.ocp.closed_loop.rk4_step`, the one RK4)."""
    return closed_loop_rk4(lambda _t, xx, uu: f(xx, uu), 0.0, x, u, h)


class ModelPlant:
    """RK4 integration of a vehicle model (states and inputs as in the model).

    Args:
        model: the vehicle model (default: the paper's multirotor).
        x0: initial true state (default zeros).
        substeps: RK4 steps per :meth:`step`.
        process_std: (n_x,) standard deviation of the process noise added per
            step (default none).
        rng: the random stream of the process noise (needed with process_std).
        derivative: x, u -> dx/dt to integrate instead of the model's compiled
            dynamics (the true plant of a perturbed model).

    Attributes:
        wind: air velocity (m/s, 3, world frame) held over the next :meth:`step`,
            or None (no wind term at all).
    """

    def __init__(
        self,
        model: VehicleModel = AttitudeMultirotor(),  # noqa: B008 - frozen, immutable
        x0: np.ndarray | None = None,
        substeps: int = 1,
        process_std: np.ndarray | None = None,
        rng: np.random.Generator | None = None,
        derivative: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
    ) -> None:
        self.model = model
        self.params = model
        self.derivative = compiled_dynamics(model) if derivative is None else derivative
        #: True when the plant integrates the model's own compiled dynamics (the
        #: compiled simulation step can then batch it, :mod:`ccmpc.sim.fast_loop`)
        self.compiled = derivative is None
        self.wind: np.ndarray | None = None
        self.state = np.zeros(model.n_x) if x0 is None else np.array(x0, dtype=float)
        self.substeps = int(substeps)
        self.process_std = process_std
        self.rng = rng
        self._zero_state = np.zeros(model.n_x)
        self._batch = compiled_batch(model) if self.compiled else None
        if self._batch is not None:
            one = np.zeros((1, model.n_x))
            args = (one, np.zeros((1, model.n_u)), 0.0, self.substeps, one, False)
            compile_calls([(self._batch.plant_steps, args)])

    def forcing(self, u: np.ndarray) -> np.ndarray:
        """f(0, u): the input's contribution to dx/dt of a model linear in x."""
        return self.derivative(self._zero_state, u)

    def step(self, u: np.ndarray, duration: float) -> None:
        """Advance the true state over ``duration`` (s) in ``substeps`` RK4 steps with
        u held, then add one draw of process noise."""
        noise = None
        if self.process_std is not None:
            noise = self.rng.normal(size=self.model.n_x) * self.process_std
        if self._batch is not None and self.wind is None:
            self.state = self._compiled_step(u, duration, noise)
            return
        h = duration / self.substeps
        x = self.state
        f = self.derivative
        if self.wind is not None:
            extra = wind_forcing(self.model, self.wind)

            def f(x, u, _base=self.derivative, _extra=extra):
                return _base(x, u) + _extra

        for _ in range(self.substeps):
            x = rk4_step(f, x, u, h)
        self.state = x if noise is None else x + noise

    def _compiled_step(self, u: np.ndarray, duration: float, noise: np.ndarray | None):
        """The state after :meth:`step` through the batched kernel (a batch of one)."""
        n_x = self.model.n_x
        X = np.ascontiguousarray(self.state, dtype=float).reshape(1, n_x)
        U = np.ascontiguousarray(u, dtype=float).reshape(1, -1)
        with_noise = noise is not None
        N = noise.reshape(1, n_x) if with_noise else self._zero_state.reshape(1, n_x)
        return self._batch.plant_steps(X, U, float(duration), self.substeps, N, with_noise)[0]
