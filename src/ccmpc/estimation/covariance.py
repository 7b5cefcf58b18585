"""Position covariances over the prediction horizon as cubic polynomials in tau.

Every body's position covariance over the horizon is handed to the OCP as
``Sigma(tau) = C0 + C1 tau + C2 tau^2 + C3 tau^3`` (tau: prediction time, s),
stored as a (4, 6) array: row k holds C_k's six unique entries in the order
(xx, yy, zz, xy, xz, yz) (:data:`SYM_INDEX`). :func:`cubic_covariance` evaluates
it for NumPy arrays and for SymPy symbols alike, so that the OCP and the Python
side use one formula. :func:`cv_poly` is the constant-velocity cubic as a numba
kernel: the trackers call it through :func:`cv_position_covariance_poly`, the
compiled simulation step from inside its own kernel.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numba import njit

__all__ = [
    "SYM_INDEX",
    "cubic_covariance",
    "cv_poly",
    "cv_position_covariance_poly",
    "poly_covariance",
    "shifted_covariance_poly",
    "sym6",
]

SYM_INDEX = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))
#: :data:`SYM_INDEX` as two index arrays (rows, columns), for the kernels
SYM_ROWS = np.array([i for i, _ in SYM_INDEX])
SYM_COLUMNS = np.array([j for _, j in SYM_INDEX])
_PV = np.arange(6)


def sym6(m: np.ndarray) -> np.ndarray:
    """The 6 unique entries of a symmetric 3x3 (xx, yy, zz, xy, xz, yz)."""
    return np.array([m[i, j] for i, j in SYM_INDEX])


def cubic_covariance(coeffs: Sequence, tau):
    """Sigma(tau) = C0 + tau (C1 + tau (C2 + tau C3)) by Horner's rule, on whole rows:
    ``coeffs[k]`` is the row of power k (a NumPy array of the six entries, or a SymPy
    row matrix), so that NumPy and SymPy evaluate the same formula entry by entry."""
    return coeffs[0] + tau * (coeffs[1] + tau * (coeffs[2] + tau * coeffs[3]))


def poly_covariance(coeffs: np.ndarray, tau: float) -> np.ndarray:
    """3x3 covariance from (4, 6) cubic coefficients at prediction time tau (s)."""
    xx, yy, zz, xy, xz, yz = cubic_covariance(coeffs, tau)
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def cv_position_covariance_poly(P: np.ndarray, accel_std: float) -> np.ndarray:
    """Exact (4, 6) cubic of the position covariance of a constant-velocity model.

    P is the 6x6 covariance of [p, v]; white acceleration noise of spectral
    density accel_std^2 (m^2/s^3) adds accel_std^2 tau^3 / 3 on the diagonal.
    """
    out = np.empty((4, 6))
    cv_poly(np.ascontiguousarray(P, dtype=float), _PV[:3], _PV[3:], accel_std**2 / 3.0, out)
    return out


@njit(cache=True, error_model="numpy")
def cv_poly(P, p, v, q_diag, out):
    """Fill out (4, 6) with the constant-velocity cubic of the position covariance
    from the [p, v] entries of P (p, v: index arrays of 3 into P's rows) and
    accel_std^2 / 3 (``q_diag``, m^2/s^3)."""
    for e in range(6):
        i, j = SYM_ROWS[e], SYM_COLUMNS[e]
        out[0, e] = P[p[i], p[j]]
        out[1, e] = P[p[i], v[j]] + P[p[j], v[i]]
        out[2, e] = P[v[i], v[j]]
        out[3, e] = q_diag if i == j else 0.0


def shifted_covariance_poly(coeffs: np.ndarray, age: float) -> np.ndarray:
    """The (4, 6) cubic of Sigma(tau + age): a prediction made ``age`` s ago (>= 0)
    re-based on now, exact (binomial re-expansion, row j = sum_k C(k, j) age^(k-j) C_k)."""
    a = float(age)
    c0, c1, c2, c3 = coeffs
    return np.array(
        [
            c0 + a * (c1 + a * (c2 + a * c3)),
            c1 + a * (2.0 * c2 + 3.0 * a * c3),
            c2 + 3.0 * a * c3,
            c3,
        ]
    )
