"""The Kalman measurement update (Joseph form), shared by every filter."""

from __future__ import annotations

import numpy as np

__all__ = ["joseph_update"]


def joseph_update(
    x: np.ndarray, P: np.ndarray, y: np.ndarray, H: np.ndarray, R: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Corrected mean and covariance for the measurement y = H x + v, v ~ N(0, R).

    The covariance is updated in Joseph form, (I - K H) P (I - K H)^T + K R K^T,
    which stays symmetric and positive semidefinite under rounding.
    """
    innovation = y - H @ x
    S = H @ P @ H.T + R
    K = np.linalg.solve(S, H @ P).T
    x = x + K @ innovation
    I_KH = np.eye(P.shape[0]) - K @ H
    return x, I_KH @ P @ I_KH.T + K @ R @ K.T
