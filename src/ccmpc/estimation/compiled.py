"""The filters' arithmetic as numba kernels, for the compiled simulation step.

Each kernel performs the same floating-point operations, in the same order, as
its NumPy original, so that the compiled step gives the same bits:

* :func:`joseph_update` is :func:`ccmpc.estimation.kalman.joseph_update`
  (matrix products through BLAS with the same operand layouts, the solve
  through NumPy's own LAPACK, :mod:`ccmpc.estimation._lapack`);
* :func:`linear_predict` is the time update of
  :class:`~ccmpc.estimation.vehicle_filter.VehicleFilter` and
  :class:`~ccmpc.estimation.obstacle_tracker.ObstacleFilter`
  (``x+ = F x (+ G f)``, ``P+ = F P F^T + Q``);
* :func:`horizon_poly` is :meth:`VehicleFilter.horizon_covariance_poly`: the
  ``einsum("kij,jl,kml->kim")`` that NumPy evaluates as a running sum over j
  then l of ``(M P) M`` products, without the products whose M entry is an
  exact zero (adding them changes no bit), then the least-squares cubic;
* :func:`cv_poly` is :func:`ccmpc.estimation.covariance.cv_position_covariance_poly`.

The tests (``tests/unit/test_compiled_step.py``) compare each with its
original on random inputs with ``np.array_equal``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ccmpc.estimation._lapack import solve

__all__ = [
    "cv_poly",
    "horizon_poly",
    "input_predict",
    "joseph_update",
    "linear_predict",
    "nonzero_columns",
]

#: (row, column) of the six unique entries of a symmetric 3x3 (xx, yy, zz, xy, xz, yz)
_SYM_I = np.array([0, 1, 2, 0, 0, 1])
_SYM_J = np.array([0, 1, 2, 1, 2, 2])


@njit(cache=True, error_model="numpy")
def joseph_update(x, P, y, H, R):
    """Corrected (x, P) for y = H x + v, v ~ N(0, R), Joseph form (as kalman.py)."""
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


def nonzero_columns(M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each (stage k, row i) of M (K, 3, n): the columns j with M[k, i, j] != 0
    (padded with -1) and their count."""
    K, rows, n = M.shape
    cols = np.full((K, rows, n), -1, dtype=np.int64)
    count = np.zeros((K, rows), dtype=np.int64)
    for k in range(K):
        for i in range(rows):
            nz = np.flatnonzero(M[k, i] != 0.0)
            cols[k, i, : nz.size] = nz
            count[k, i] = nz.size
    return cols, count


@njit(cache=True, error_model="numpy")
def horizon_poly(P, M, S, pinv, cols, count):
    """(4, 6) cubic of the position covariance M_k P M_k^T + S_k over the horizon.

    M (K, 3, n), S (K, 3, 3), pinv (4, K) as in
    ``VehicleFilter._horizon_operators``; cols, count from :func:`nonzero_columns`.
    """
    K = M.shape[0]
    flat = np.empty((K, 6))
    for k in range(K):
        for e in range(6):
            i, m = _SYM_I[e], _SYM_J[e]
            acc = 0.0
            for a in range(count[k, i]):
                j = cols[k, i, a]
                for b in range(count[k, m]):
                    l = cols[k, m, b]
                    acc = M[k, i, j] * P[j, l] * M[k, m, l] + acc
            flat[k, e] = acc + S[k, i, m]
    return pinv @ flat


@njit(cache=True, error_model="numpy")
def cv_poly(P, p, v, q_diag, out):
    """Fill out (4, 6) with the constant-velocity cubic of the position covariance
    from the [p, v] covariance P[np.ix_(p + v, p + v)] (p, v: index arrays of 3)
    and accel_std^2 / 3 (``q_diag``)."""
    for e in range(6):
        i, j = _SYM_I[e], _SYM_J[e]
        out[0, e] = P[p[i], p[j]]
        out[1, e] = P[p[i], v[j]] + P[p[j], v[i]]
        out[2, e] = P[v[i], v[j]]
        out[3, e] = q_diag if i == j else 0.0


@njit(cache=True, error_model="numpy")
def input_predict(x, P, Ad, Bint, forcing, Q):
    """(Ad x + Bint f, Ad P Ad^T + Q): the vehicle filter's time update with the input's
    forcing f = f(0, u) (as ``VehicleFilter.predict``)."""
    return Ad @ x + Bint @ forcing, Ad @ P @ Ad.T + Q
