"""Kalman filters (DESIGN 2, "Estimation") and covariance prediction over the horizon.

* :class:`UAVFilter`: the 11-state model is linear in the state (the inputs
  enter through the commanded acceleration only), so the filter is an exact
  linear Kalman filter: ``x+ = Ad x + Bint f(0, u)`` with ``Ad = expm(A Ts)`` and
  ``Bint = int_0^Ts expm(A s) ds`` (input held, as in the plant). The
  measurement is ``[p (3), s_x, s_y, v_z]``: position, the *lagged* horizontal
  sensor velocity s (not v), and the vertical velocity, each with standard
  deviation 0.09 (paper 4.1).
* :class:`ObstacleFilter`: constant-velocity Kalman filter from noisy positions.
* Over the horizon the position covariance is predicted once per control step,
  before the solve, and handed to the OCP as a cubic polynomial in the
  prediction time tau: ``Sigma(tau) = C0 + C1 tau + C2 tau^2 + C3 tau^3``. For
  the constant-velocity model with white-acceleration noise this is exact
  (:func:`cv_position_covariance_poly`); for the UAV model it is a
  least-squares fit to the exact propagation ``Gamma+ = A Gamma A^T + Q``
  (:meth:`UAVFilter.horizon_covariance_poly`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

__all__ = [
    "ObstacleFilter",
    "UAVFilter",
    "cv_position_covariance_poly",
    "poly_covariance",
]

#: indices of the measured quantities in the 11-state vector: p (6,7,8), s (9,10), v_z (5)
UAV_MEASURED = (6, 7, 8, 9, 10, 5)
SYM_INDEX = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))


def sym6(m: np.ndarray) -> np.ndarray:
    """The 6 unique entries of a symmetric 3x3 (xx, yy, zz, xy, xz, yz)."""
    return np.array([m[i, j] for i, j in SYM_INDEX])


def poly_covariance(coeffs: np.ndarray, tau: float) -> np.ndarray:
    """3x3 covariance from (4, 6) cubic coefficients at prediction time tau (s)."""
    c = coeffs[0] + tau * (coeffs[1] + tau * (coeffs[2] + tau * coeffs[3]))
    xx, yy, zz, xy, xz, yz = c
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def cv_position_covariance_poly(P: np.ndarray, accel_std: float) -> np.ndarray:
    """Exact (4, 6) cubic of the position covariance of a constant-velocity model.

    P is the 6x6 covariance of [p, v]; white acceleration noise of spectral
    density accel_std^2 (m^2/s^3) adds accel_std^2 tau^3 / 3 on the diagonal.
    """
    Ppp, Ppv, Pvv = P[:3, :3], P[:3, 3:], P[3:, 3:]
    q = accel_std**2 / 3.0 * np.eye(3)
    return np.array([sym6(Ppp), sym6(Ppv + Ppv.T), sym6(Pvv), sym6(q)])


class UAVFilter:
    """Exact discrete Kalman filter of the linear-in-state UAV model.

    Args:
        A: (11, 11) state matrix of f (df/dx, constant).
        forcing: callable u -> f(0, u), the input's contribution (11,).
        sampling_time: filter period Ts (s).
        process_cov: (11, 11) process-noise covariance per period Ts.
        measurement_std: standard deviation of the measured entries [p (3), s_x, s_y,
            v_z] (m, m/s): one number for all, or six.
        x0, P0: initial mean and covariance.
    """

    def __init__(self, A, forcing, sampling_time, process_cov, measurement_std, x0, P0):
        n = A.shape[0]
        aug = np.zeros((2 * n, 2 * n))
        aug[:n, :n] = A
        aug[:n, n:] = np.eye(n)
        E = expm(aug * sampling_time)
        self.Ad = E[:n, :n]
        self.Bint = E[:n, n:]
        self.A = A
        self.forcing = forcing
        self.Q = np.asarray(process_cov, dtype=float)
        self.H = np.zeros((6, n))
        for row, col in enumerate(UAV_MEASURED):
            self.H[row, col] = 1.0
        std = np.broadcast_to(np.asarray(measurement_std, dtype=float), (6,))
        self.R = np.diag(std**2)
        self.x = np.array(x0, dtype=float)
        self.P = np.array(P0, dtype=float)
        self.sampling_time = sampling_time
        self._horizon_cache: tuple | None = None

    def predict(self, u: np.ndarray) -> None:
        """Time update over one period with the input u held."""
        self.x = self.Ad @ self.x + self.Bint @ self.forcing(u)
        self.P = self.Ad @ self.P @ self.Ad.T + self.Q

    def correct(self, y: np.ndarray) -> None:
        """Measurement update with y = [p, s_x, s_y, v_z]."""
        innovation = y - self.H @ self.x
        S = self.H @ self.P @ self.H.T + self.R
        K = np.linalg.solve(S, self.H @ self.P).T
        self.x = self.x + K @ innovation
        I_KH = np.eye(self.P.shape[0]) - K @ self.H
        self.P = I_KH @ self.P @ I_KH.T + K @ self.R @ K.T  # Joseph form

    def _horizon_operators(self, horizon: float, steps: int):
        key = (horizon, steps)
        if self._horizon_cache is None or self._horizon_cache[0] != key:
            n = self.A.shape[0]
            dt = horizon / steps
            Ad = expm(self.A * dt)
            Qdt = self.Q * (dt / self.sampling_time)
            M = np.empty((steps + 1, 3, n))
            S = np.empty((steps + 1, 3, 3))
            Ak = np.eye(n)
            acc = np.zeros((n, n))
            for k in range(steps + 1):
                M[k] = Ak[6:9]
                S[k] = acc[6:9, 6:9]
                acc = Ad @ acc @ Ad.T + Qdt
                Ak = Ad @ Ak
            tau = np.arange(steps + 1) * dt
            V = np.vander(tau, 4, increasing=True)
            self._horizon_cache = (key, M, S, np.linalg.pinv(V))
        return self._horizon_cache[1:]

    def horizon_covariance(self, horizon: float, steps: int) -> np.ndarray:
        """Exact position covariance (steps+1, 3, 3) over the horizon from the current P."""
        M, S, _ = self._horizon_operators(horizon, steps)
        return np.einsum("kij,jl,kml->kim", M, self.P, M) + S

    def horizon_covariance_poly(self, horizon: float, steps: int) -> np.ndarray:
        """(4, 6) least-squares cubic in tau of :meth:`horizon_covariance`."""
        _, _, pinv = self._horizon_operators(horizon, steps)
        cov = self.horizon_covariance(horizon, steps)
        flat = np.stack([cov[:, i, j] for i, j in SYM_INDEX], axis=1)
        return pinv @ flat


@dataclass
class ObstacleFilter:
    """Constant-velocity Kalman filter of an obstacle from noisy positions.

    Attributes:
        x: mean [p (3), v (3)] (m, m/s).
        P: 6x6 covariance.
        accel_std: white-acceleration noise density (m/s^2/sqrt(s)): how
            unpredictable the obstacle is (birds far more than UAVs).
        measurement_std: position measurement standard deviation (m).
    """

    x: np.ndarray
    P: np.ndarray
    accel_std: float
    measurement_std: float

    def predict(self, dt: float) -> None:
        F = np.eye(6)
        F[:3, 3:] = dt * np.eye(3)
        q = self.accel_std**2
        Q = np.zeros((6, 6))
        Q[:3, :3] = q * dt**3 / 3 * np.eye(3)
        Q[:3, 3:] = Q[3:, :3] = q * dt**2 / 2 * np.eye(3)
        Q[3:, 3:] = q * dt * np.eye(3)
        self.x = F @ self.x
        self.P = F @ self.P @ F.T + Q

    def correct(self, y: np.ndarray) -> None:
        H = np.zeros((3, 6))
        H[:, :3] = np.eye(3)
        S = H @ self.P @ H.T + self.measurement_std**2 * np.eye(3)
        K = np.linalg.solve(S, H @ self.P).T
        self.x = self.x + K @ (y - H @ self.x)
        I_KH = np.eye(6) - K @ H
        self.P = I_KH @ self.P @ I_KH.T + K @ (self.measurement_std**2 * np.eye(3)) @ K.T

    def horizon_covariance_poly(self) -> np.ndarray:
        """Exact (4, 6) cubic of the predicted position covariance."""
        return cv_position_covariance_poly(self.P, self.accel_std)
