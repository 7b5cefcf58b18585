"""Constant-velocity Kalman filter of an obstacle from noisy positions.

Its arithmetic is that of the numba kernels of :mod:`ccmpc.estimation.kalman` and
:func:`ccmpc.estimation.covariance.cv_poly`, which the compiled simulation step calls
for all obstacles at once; the filter compiles them when it is built.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ccmpc.estimation.covariance import cv_poly, cv_position_covariance_poly
from ccmpc.estimation.kalman import joseph_update, linear_predict
from ccmpc.estimation.predictor import BodyPrediction, constant_velocity_prediction
from ccmpc.ocp.eager import compile_calls

__all__ = ["ObstacleFilter"]


@dataclass
class ObstacleFilter:
    """Constant-velocity Kalman filter of an obstacle from noisy positions.

    Attributes:
        x: mean [p (3), v (3)] (m, m/s).
        P: 6x6 covariance.
        accel_std: white-acceleration noise density (m/s^2/sqrt(s)): how
            unpredictable the tracker takes the obstacle to be.
        measurement_std: position measurement standard deviation (m).

    Examples:
        >>> import numpy as np
        >>> import ccmpc
        >>> tracker = ccmpc.ObstacleFilter(np.zeros(6), np.eye(6), accel_std=0.5,
        ...                                measurement_std=0.03)
        >>> tracker.predict(0.1)
        >>> tracker.correct(np.array([0.1, 0.0, 0.0]))
        >>> bool(0 < tracker.prediction().position[0] < 0.1)
        True
    """

    x: np.ndarray
    P: np.ndarray
    accel_std: float
    measurement_std: float

    def __post_init__(self) -> None:
        self.x = np.array(self.x, dtype=float)
        self.P = np.array(self.P, dtype=float)
        F, _ = self.transition(0.0)
        H, R = self.measurement_model()
        y, pv = np.zeros(3), np.arange(3)
        compile_calls(
            [
                (linear_predict, (self.x, self.P, F, F)),
                (joseph_update, (self.x, self.P, y, H, R)),
                (cv_poly, (self.P, pv, pv, 1.0, np.empty((4, 6)))),
            ]
        )

    def current_accel_std(self) -> float:
        """The white-acceleration density in force, as its square root
        (m/s^2/sqrt(s)): ``accel_std`` (a tracker of adaptive noise overrides it)."""
        return self.accel_std

    def predict(self, dt: float) -> None:
        """Time update over dt (s) with the white-acceleration model."""
        self.x, self.P = linear_predict(self.x, self.P, *self.transition(dt))

    def transition(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """(F, Q) of the time update over dt (s): x+ = F x, P+ = F P F^T + Q."""
        F = np.eye(6)
        F[:3, 3:] = dt * np.eye(3)
        q = self.current_accel_std() ** 2
        Q = np.zeros((6, 6))
        Q[:3, :3] = q * dt**3 / 3 * np.eye(3)
        Q[:3, 3:] = Q[3:, :3] = q * dt**2 / 2 * np.eye(3)
        Q[3:, 3:] = q * dt * np.eye(3)
        return F, Q

    def correct(self, y: np.ndarray) -> None:
        """Measurement update with a position y (m)."""
        y = np.ascontiguousarray(y, dtype=float)
        self.x, self.P = joseph_update(self.x, self.P, y, *self.measurement_model())

    def measurement_model(self) -> tuple[np.ndarray, np.ndarray]:
        """(H, R) of the position measurement y = H x + v, v ~ N(0, R)."""
        H = np.zeros((3, 6))
        H[:, :3] = np.eye(3)
        return H, self.measurement_std**2 * np.eye(3)

    def horizon_covariance_poly(self) -> np.ndarray:
        """Exact (4, 6) cubic of the predicted position covariance."""
        return cv_position_covariance_poly(self.P, self.current_accel_std())

    def prediction(self, size: float = 0.0) -> BodyPrediction:
        """The obstacle as the controllers see it: constant velocity from the estimate."""
        return constant_velocity_prediction(
            self.x[:3], self.x[3:], self.P, self.current_accel_std(), size
        )
