"""Exact discrete Kalman filter of a vehicle model linear in the state.

The paper's attitude-command model (and the double integrator) is linear in the
state, the inputs entering through a forcing term only, so the filter is an
exact linear Kalman filter: ``x+ = Ad x + Bint f(0, u)`` with
``Ad = expm(A Ts)`` and ``Bint = int_0^Ts expm(A s) ds`` (input held, as in the
plant). The measurement is the model's declared one (for the multirotor
``[p (3), s_x, s_y, v_z]``: position, the lagged horizontal sensor velocity and
the vertical velocity).

Over the horizon the own position covariance is predicted once per control
step, before the solve, and handed to the OCP as a cubic in tau: a
least-squares fit to the exact propagation ``Gamma+ = A Gamma A^T + Q``
(:meth:`VehicleFilter.horizon_covariance_poly`).

The arithmetic is that of the numba kernels in :mod:`ccmpc.estimation.kalman` and
:mod:`ccmpc.estimation.horizon_covariance`, which the compiled simulation step
calls for all vehicles at once; the filter compiles them when it is built.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from scipy.linalg import expm

from ccmpc.estimation.covariance import cv_poly
from ccmpc.estimation.horizon_covariance import (
    HorizonOperators,
    horizon_operators,
    horizon_poly,
)
from ccmpc.estimation.kalman import input_predict, joseph_update
from ccmpc.estimation.predictor import BodyPrediction, Estimate, constant_velocity_prediction
from ccmpc.ocp.eager import compile_calls
from ccmpc.vehicles.base import VehicleModel
from ccmpc.vehicles.compiled import compiled_dynamics

__all__ = ["VehicleFilter", "filter_covariances"]

#: initial-estimate variance of every state entry but the position (the UAVs start
#: at rest: acceleration and velocity are known to about 1 cm/s)
INITIAL_VARIANCE = 1e-4
#: process-noise variance per step of the states without modelled noise (keeps the
#: filter's covariance regular)
PROCESS_FLOOR = 1e-10


def filter_covariances(
    model: VehicleModel,
    sampling_time: float,
    position_std: float,
    process_acceleration_std: float,
) -> tuple[np.ndarray, np.ndarray]:
    """(P0, Q): the initial covariance and the process noise per control period of a
    vehicle filter, as the simulation sets them.

    Args:
        model: the vehicle model.
        sampling_time: control period Ts (s).
        position_std: initial position uncertainty per axis (m), the position
            sensor's standard deviation in the simulation.
        process_acceleration_std: process-noise standard deviation per control step
            on the acceleration states (m/s^2); for models without acceleration
            states, an acceleration of that std held over one step on the velocity.

    Every other state entry starts with variance 1e-4 (the vehicle is at rest) and
    gets a process-noise floor of 1e-10 per step, which keeps the covariance regular.
    """
    n_x = model.n_x
    P0_diag = np.full(n_x, INITIAL_VARIANCE)
    P0_diag[model.state.slice("position")] = position_std**2
    Q_diag = np.full(n_x, PROCESS_FLOOR)
    scale = 1.0 if model.process_noise_block == "acceleration" else sampling_time
    Q_diag[model.state.slice(model.process_noise_block)] = (process_acceleration_std * scale) ** 2
    return np.diag(P0_diag), np.diag(Q_diag)


class VehicleFilter:
    """Exact discrete Kalman filter of a linear-in-state model.

    Args:
        A: (n, n) state matrix of f (df/dx, constant).
        forcing: callable u -> f(0, u), the input's contribution (n,).
        sampling_time: filter period Ts (s).
        process_cov: (n, n) process-noise covariance per period Ts.
        measured: state index of each measured entry.
        measurement_std: standard deviation of each measured entry (m, m/s): one
            number for all, or one each.
        x0: (n,) initial mean.
        P0: (n, n) initial covariance.
        position: state indices of the position.
        velocity: state indices of the velocity.
        horizon: (T (s), N) of the controller's horizon, for :meth:`estimate`.
        prediction_std: white-acceleration density (m/s^2/sqrt(s)) with which the
            others predict this vehicle at constant velocity (:meth:`prediction`).

    Examples:
        >>> import ccmpc
        >>> uav_filter = ccmpc.filter_for(ccmpc.builtin_scenario("paper-dynamic-obstacles"))
        >>> isinstance(uav_filter, ccmpc.VehicleFilter), uav_filter.prediction(0.1).size
        (True, 0.1)
    """

    def __init__(
        self,
        A: np.ndarray,
        forcing: Callable[[np.ndarray], np.ndarray],
        sampling_time: float,
        process_cov: np.ndarray,
        measured: Sequence[int],
        measurement_std: float | np.ndarray,
        x0: np.ndarray,
        P0: np.ndarray,
        position: Sequence[int] = (6, 7, 8),
        velocity: Sequence[int] = (3, 4, 5),
        horizon: tuple[float, int] = (1.0, 100),
        prediction_std: float = 0.3,
    ):
        n = A.shape[0]
        aug = np.zeros((2 * n, 2 * n))
        aug[:n, :n] = A
        aug[:n, n:] = np.eye(n)
        E = expm(aug * sampling_time)
        self.Ad = np.ascontiguousarray(E[:n, :n])
        self.Bint = np.ascontiguousarray(E[:n, n:])
        self.A = A
        self.forcing = forcing
        self.Q = np.asarray(process_cov, dtype=float)
        self.H = np.zeros((len(measured), n))
        for row, col in enumerate(measured):
            self.H[row, col] = 1.0
        std = np.broadcast_to(np.asarray(measurement_std, dtype=float), (len(measured),))
        self.R = np.diag(std**2)
        self.x = np.array(x0, dtype=float)
        self.P = np.array(P0, dtype=float)
        self.sampling_time = sampling_time
        self._position = slice(position[0], position[-1] + 1)
        self._pv = list(position) + list(velocity)
        self.horizon = horizon
        self.prediction_std = prediction_std
        self._horizon_cache: tuple | None = None
        self._compile_kernels()

    def _compile_kernels(self) -> None:
        """Compile (or load) the kernels the filter calls, for the types it passes."""
        y = np.zeros(self.H.shape[0])
        ops = self.horizon_operators()
        pv = np.arange(3)
        compile_calls(
            [
                (joseph_update, (self.x, self.P, y, self.H, self.R)),
                (input_predict, (self.x, self.P, self.Ad, self.Bint, self.x, self.Q)),
                (horizon_poly, (self.P, ops.M, ops.S, ops.pinv, ops.cols, ops.count)),
                (cv_poly, (self.P, pv, pv, 1.0, np.empty((4, 6)))),
            ]
        )

    @classmethod
    def for_model(
        cls,
        model: VehicleModel,
        sampling_time: float,
        process_cov: np.ndarray,
        measurement_std: np.ndarray,
        x0: np.ndarray,
        P0: np.ndarray,
        horizon: tuple[float, int],
        prediction_std: float,
    ) -> VehicleFilter:
        """The filter of a vehicle model linear in the state (ProblemDefinitionError
        otherwise), with the model's own compiled dynamics as forcing term."""
        f = compiled_dynamics(model)
        zero = np.zeros(model.n_x)
        return cls(
            model.state_matrix(),
            lambda u: f(zero, u),
            sampling_time,
            process_cov,
            model.measurement_indices(),
            measurement_std,
            x0,
            P0,
            position=model.state.indices("position"),
            velocity=model.state.indices("velocity"),
            horizon=horizon,
            prediction_std=prediction_std,
        )

    def estimate(self) -> Estimate:
        """The mean and the own position covariance cubic over the horizon."""
        return Estimate(self.x, self.horizon_covariance_poly(*self.horizon))

    @property
    def pv_indices(self) -> list[int]:
        """State indices of the position (3) then the velocity (3)."""
        return list(self._pv)

    def prediction(self, size: float = 0.0) -> BodyPrediction:
        """This vehicle as the others predict it: constant velocity from the estimate."""
        pv = self._pv
        return constant_velocity_prediction(
            self.x[pv[:3]], self.x[pv[3:]], self.P[np.ix_(pv, pv)], self.prediction_std, size
        )

    def predict(self, u: np.ndarray) -> None:
        """Time update over one period with the input u held."""
        self.x, self.P = input_predict(self.x, self.P, self.Ad, self.Bint, self.forcing(u), self.Q)

    def correct(self, y: np.ndarray) -> None:
        """Measurement update with the measured entries y."""
        y = np.ascontiguousarray(y, dtype=float)
        self.x, self.P = joseph_update(self.x, self.P, y, self.H, self.R)

    def horizon_operators(
        self, horizon: float | None = None, steps: int | None = None
    ) -> HorizonOperators:
        """The constant operators of the own covariance cubic over a horizon (s) of
        ``steps`` steps (default: :attr:`horizon`), computed once per horizon."""
        if horizon is None or steps is None:
            horizon, steps = self.horizon
        key = (horizon, steps)
        if self._horizon_cache is None or self._horizon_cache[0] != key:
            ops = horizon_operators(
                self.A, self.Q, self.sampling_time, self._position, horizon, steps
            )
            self._horizon_cache = (key, ops)
        return self._horizon_cache[1]

    def horizon_covariance(
        self, horizon: float, steps: int, P: np.ndarray | None = None
    ) -> np.ndarray:
        """Exact position covariance (steps+1, 3, 3) over the horizon from the current
        P (or the given one)."""
        ops = self.horizon_operators(horizon, steps)
        return np.einsum("kij,jl,kml->kim", ops.M, self.P if P is None else P, ops.M) + ops.S

    def horizon_covariance_poly(
        self, horizon: float, steps: int, P: np.ndarray | None = None
    ) -> np.ndarray:
        """(4, 6) least-squares cubic in tau of :meth:`horizon_covariance`."""
        ops = self.horizon_operators(horizon, steps)
        P = self.P if P is None else np.ascontiguousarray(P, dtype=float)
        return horizon_poly(P, ops.M, ops.S, ops.pinv, ops.cols, ops.count)
