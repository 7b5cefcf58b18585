"""The Kalman filters' arithmetic, as numba kernels shared by every filter.

:class:`~ccmpc.estimation.VehicleFilter` and :class:`~ccmpc.estimation.ObstacleFilter`
call these one object at a time; the compiled simulation step
(:mod:`ccmpc.sim.fast_loop`) calls the same kernels for all bodies from inside its own
kernel. The matrix products go through BLAS and the solve through NumPy's own LAPACK
(:mod:`ccmpc.estimation._lapack`), so that a kernel computes the bits NumPy computes
for the same formula (``tests/unit/test_compiled_step.py`` checks them against NumPy
written out).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ccmpc.estimation._lapack import solve

__all__ = ["input_predict", "joseph_update", "linear_predict"]


@njit(cache=True, error_model="numpy")
def joseph_update(x, P, y, H, R):
    """Corrected mean and covariance for the measurement y = H x + v, v ~ N(0, R).

    The covariance is updated in Joseph form, (I - K H) P (I - K H)^T + K R K^T,
    which stays symmetric and positive semidefinite under rounding.
    """
    innovation = y - H @ x
    HP = H @ P
    S = HP @ H.T + R
    K = solve(S, HP).T  # F order, as NumPy's ``solve(...).T``
    x_new = x + K @ innovation
    I_KH = np.eye(P.shape[0]) - K @ H
    return x_new, I_KH @ P @ I_KH.T + K @ R @ K.T


@njit(cache=True, error_model="numpy")
def linear_predict(x, P, F, Q):
    """(F x, F P F^T + Q): the time update without input."""
    return F @ x, F @ P @ F.T + Q


@njit(cache=True, error_model="numpy")
def input_predict(x, P, Ad, Bint, forcing, Q):
    """(Ad x + Bint f, Ad P Ad^T + Q): the time update with the input's forcing term f."""
    return Ad @ x + Bint @ forcing, Ad @ P @ Ad.T + Q
