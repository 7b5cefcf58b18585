"""GMRES building blocks (Arnoldi with modified Gram-Schmidt, Givens rotations).

The pieces are numba kernels that do not know how the matrix-vector product is
formed, so the same code serves the matrix-free, forward-difference GMRES of
C/GMRES (in the generated solver module) and :func:`gmres_dense`, the
explicit-matrix version the tests compare with ``numpy.linalg.solve``.

GMRES runs a fixed number of iterations ``kmax`` without restart, as in
Ohtsuka's C/GMRES: inside a continuation method, kmax is a tuning value. A short
run acts as a regulariser when the Jacobian of the optimality conditions is
indefinite (barrier terms during an encounter); a long run is not "more
accurate" there and can diverge.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "arnoldi_orthogonalize",
    "dot",
    "givens_update",
    "gmres_dense",
    "gmres_solution_update",
]

#: A Krylov direction whose norm falls below this is treated as a lucky breakdown.
BREAKDOWN_TOL = 1e-300


@njit(cache=True)
def dot(a, b, blocked):  # pragma: no cover - numba
    """The dot product of two 1-D arrays of the same length.

    Sequential (``blocked`` False): the terms added in index order, one after the
    other, each addition waiting for the previous one. Blocked: four partial
    sums over the indices 4k, 4k+1, 4k+2, 4k+3 (the remainder into the first),
    added as (s0 + s1) + (s2 + s3) at the end: the four chains run side by side,
    about twice as fast at GMRES's sizes (a few hundred entries; measured), with
    the same result on every run and machine with IEEE doubles but not the
    sequential one's last bits. No fast-math flag is involved, so a cached and a
    fresh compile agree.
    """
    n = a.shape[0]
    if not blocked:
        s = 0.0
        for i in range(n):
            s += a[i] * b[i]
        return s
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    m = n - n % 4
    for i in range(0, m, 4):
        s0 += a[i] * b[i]
        s1 += a[i + 1] * b[i + 1]
        s2 += a[i + 2] * b[i + 2]
        s3 += a[i + 3] * b[i + 3]
    for i in range(m, n):
        s0 += a[i] * b[i]
    return (s0 + s1) + (s2 + s3)


@njit(cache=True)
def arnoldi_orthogonalize(basis, hessenberg, k, w, blocked):  # pragma: no cover - numba
    """Orthogonalise w against basis[0..k] and store it as basis[k+1].

    Args:
        basis: (kmax+1, n) Krylov basis, rows 0..k filled and orthonormal.
        hessenberg: (kmax+1, kmax) upper Hessenberg matrix; column k is filled.
        k: index of the current iteration.
        w: (n,) the product A @ basis[k]; overwritten.
        blocked: sum the dot products and the norm in four partial sums
            (:func:`dot`); False keeps the sequential order.

    Returns:
        The norm of the orthogonalised vector, hessenberg[k+1, k].
    """
    n = w.shape[0]
    for j in range(k + 1):
        s = dot(basis[j], w, blocked)
        hessenberg[j, k] = s
        for i in range(n):
            w[i] -= s * basis[j, i]
    norm = math.sqrt(dot(w, w, blocked))
    hessenberg[k + 1, k] = norm
    if norm > BREAKDOWN_TOL:
        inv = 1.0 / norm
        for i in range(n):
            basis[k + 1, i] = w[i] * inv
    else:
        for i in range(n):
            basis[k + 1, i] = 0.0
    return norm


@njit(cache=True)
def givens_update(hessenberg, cos_, sin_, g, k):  # pragma: no cover - numba
    """Apply the previous Givens rotations to column k and annihilate H[k+1, k].

    Args:
        hessenberg: (kmax+1, kmax) matrix, column k freshly filled by Arnoldi.
        cos_, sin_: (kmax,) rotation coefficients; entry k is computed here.
        g: (kmax+1,) rotated right-hand side (g[0] = ||r0|| initially).
        k: iteration index.

    Returns:
        |g[k+1]|, the residual norm of the least-squares problem after k+1 steps.
    """
    for j in range(k):
        a = hessenberg[j, k]
        b = hessenberg[j + 1, k]
        hessenberg[j, k] = cos_[j] * a + sin_[j] * b
        hessenberg[j + 1, k] = -sin_[j] * a + cos_[j] * b
    a = hessenberg[k, k]
    b = hessenberg[k + 1, k]
    r = math.sqrt(a * a + b * b)
    if r > 0.0:
        c = a / r
        s = b / r
    else:
        c = 1.0
        s = 0.0
    cos_[k] = c
    sin_[k] = s
    hessenberg[k, k] = r
    hessenberg[k + 1, k] = 0.0
    g[k + 1] = -s * g[k]
    g[k] = c * g[k]
    return abs(g[k + 1])


@njit(cache=True)
def gmres_solution_update(hessenberg, g, basis, m, x, y):  # pragma: no cover - numba
    """Solve the m x m triangular system R y = g and add basis[:m]^T y to x.

    Args:
        hessenberg: the rotated Hessenberg matrix (upper triangular part used).
        g: rotated right-hand side.
        basis: Krylov basis.
        m: number of completed iterations.
        x: (n,) solution, updated in place.
        y: (kmax,) workspace.
    """
    for i in range(m - 1, -1, -1):
        s = g[i]
        for j in range(i + 1, m):
            s -= hessenberg[i, j] * y[j]
        d = hessenberg[i, i]
        y[i] = s / d if d != 0.0 else 0.0
    n = x.shape[0]
    for j in range(m):
        yj = y[j]
        for i in range(n):
            x[i] += yj * basis[j, i]


@njit(cache=True)
def gmres_dense(A, b, x0, kmax, tol, blocked=False):  # pragma: no cover - numba
    """GMRES for an explicit matrix, without restart.

    Args:
        A: (n, n) matrix.
        b: (n,) right-hand side.
        x0: (n,) initial guess.
        kmax: maximum number of iterations (clipped to n).
        tol: stop once the residual norm is below ``tol * ||b||``.
        blocked: the Arnoldi step's summation (:func:`dot`).

    Returns:
        (x, residual_norm, iterations).
    """
    n = b.shape[0]
    kmax = min(kmax, n)
    basis = np.zeros((kmax + 1, n))
    hessenberg = np.zeros((kmax + 1, kmax))
    cos_ = np.zeros(kmax)
    sin_ = np.zeros(kmax)
    g = np.zeros(kmax + 1)
    y = np.zeros(kmax)
    x = x0.copy()
    r = b - A @ x
    beta = math.sqrt(np.sum(r * r))
    bnorm = math.sqrt(np.sum(b * b))
    if beta <= tol * bnorm or beta == 0.0:
        return x, beta, 0
    for i in range(n):
        basis[0, i] = r[i] / beta
    g[0] = beta
    m = 0
    res = beta
    for k in range(kmax):
        w = A @ basis[k]
        h_next = arnoldi_orthogonalize(basis, hessenberg, k, w, blocked)
        res = givens_update(hessenberg, cos_, sin_, g, k)
        m = k + 1
        if res <= tol * bnorm or h_next <= BREAKDOWN_TOL:
            break
    gmres_solution_update(hessenberg, g, basis, m, x, y)
    return x, res, m
