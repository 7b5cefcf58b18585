"""A vehicle filter's own position covariance over the controller's horizon, as the
(4, 6) cubic in tau that the OCP takes (:mod:`ccmpc.estimation.covariance`).

The exact propagation ``Gamma+ = A Gamma A^T + Q`` from the filter's covariance P
is linear in P: the position block at stage k is ``M_k P M_k^T + S_k``
(:class:`HorizonOperators`, computed once per horizon), and the cubic a fixed
least-squares projection of the stages. :func:`horizon_poly` evaluates it as a
numba kernel, for :meth:`VehicleFilter.horizon_covariance_poly` and for the
compiled simulation step alike.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.linalg import expm

from ccmpc.estimation.covariance import SYM_COLUMNS, SYM_ROWS

__all__ = ["HorizonOperators", "horizon_operators", "horizon_poly", "nonzero_columns"]


@dataclass(frozen=True)
class HorizonOperators:
    """The constant operators of the cubic over a horizon of K - 1 steps (n states).

    Attributes:
        M: (K, 3, n) position rows of A_d^k (stage k at tau = k dt).
        S: (K, 3, 3) position block of the accumulated process noise.
        pinv: (4, K) least-squares projection of the stages onto the cubic.
        cols: (K, 3, n) per (stage, row) the columns of M that are not exactly
            zero, padded with -1 (:func:`nonzero_columns`).
        count: (K, 3) how many there are.
    """

    M: np.ndarray
    S: np.ndarray
    pinv: np.ndarray
    cols: np.ndarray
    count: np.ndarray


def horizon_operators(
    A: np.ndarray,
    process_cov: np.ndarray,
    sampling_time: float,
    position: slice,
    horizon: float,
    steps: int,
) -> HorizonOperators:
    """The operators of the continuous model dx/dt = A x + ... over ``steps`` steps
    of a horizon (s), the process noise ``process_cov`` per ``sampling_time`` (s)
    scaled to the horizon's step; ``position``: the position's state indices."""
    n = A.shape[0]
    dt = horizon / steps
    Ad = expm(A * dt)
    Qdt = process_cov * (dt / sampling_time)
    M = np.empty((steps + 1, 3, n))
    S = np.empty((steps + 1, 3, 3))
    Ak = np.eye(n)
    acc = np.zeros((n, n))
    for k in range(steps + 1):
        M[k] = Ak[position]
        S[k] = acc[position, position]
        acc = Ad @ acc @ Ad.T + Qdt
        Ak = Ad @ Ak
    tau = np.arange(steps + 1) * dt
    pinv = np.ascontiguousarray(np.linalg.pinv(np.vander(tau, 4, increasing=True)))
    cols, count = nonzero_columns(M)
    return HorizonOperators(M, S, pinv, cols, count)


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
    """(4, 6) least-squares cubic of the position covariance M_k P M_k^T + S_k over
    the horizon (the operators of :class:`HorizonOperators`).

    The products run as NumPy evaluates ``einsum("kij,jl,kml->kim", M, P, M)``: a
    running sum over j then l of ``(M P) M`` products, leaving out the products
    whose M entry is an exact zero (adding them changes no bit).
    """
    K = M.shape[0]
    flat = np.empty((K, 6))
    for k in range(K):
        for e in range(6):
            i, m = SYM_ROWS[e], SYM_COLUMNS[e]
            acc = 0.0
            for a in range(count[k, i]):
                j = cols[k, i, a]
                for b in range(count[k, m]):
                    l = cols[k, m, b]
                    acc = M[k, i, j] * P[j, l] * M[k, m, l] + acc
            flat[k, e] = acc + S[k, i, m]
    return pinv @ flat
