"""The encounter records' arithmetic (:mod:`ccmpc.sim.records`) as numba kernels.

:class:`~ccmpc.sim.records.EncounterRecorder` records one UAV through
:func:`record_step` and the whole team through :func:`record_team_step` (the
compiled simulation step), the truth through :func:`truth_step`. The products go
through BLAS in the operand layouts NumPy uses for the same formula. The kernels
stop short of the violation probability: they store, per stage, the mean distance
beyond the half-space and its standard deviation, and
:func:`violation_probabilities` applies SciPy's ``erfc`` to them.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from scipy.special import erfc

__all__ = [
    "halfspace",
    "kept_bodies",
    "record_step",
    "record_team_step",
    "truth_step",
    "violation_probabilities",
]

_SQRT2 = math.sqrt(2.0)


@njit(cache=True, error_model="numpy")
def _poly_cov(c, tau):
    """3x3 from a (4, 6) cubic at tau (:func:`ccmpc.estimation.covariance.poly_covariance`)."""
    e = c[0] + tau * (c[1] + tau * (c[2] + tau * c[3]))
    out = np.empty((3, 3))
    out[0, 0], out[0, 1], out[0, 2] = e[0], e[3], e[4]
    out[1, 0], out[1, 1], out[1, 2] = e[3], e[1], e[5]
    out[2, 0], out[2, 1], out[2, 2] = e[4], e[5], e[2]
    return out


@njit(cache=True, error_model="numpy")
def halfspace(omega, relative, covariance, offset, kappa, out):
    """out = (g, mean, std, normal (3)) of the half-space a^T Omega r <= offset for the
    relative position r ~ N(relative, covariance), a the unit vector along Omega r
    (NaN where Omega r is zero): g of the chance constraint, the mean distance beyond
    the boundary, its standard deviation and the world-frame normal Omega^T a."""
    pt = omega @ relative
    norm = math.sqrt(np.dot(pt, pt))
    if norm == 0.0:
        out[:] = np.nan
        return
    a = pt / norm
    mean = norm - offset
    std = math.sqrt(max(np.dot(a @ omega @ covariance @ omega.T, a), 0.0))
    out[0] = mean - kappa * _SQRT2 * std
    out[1] = mean
    out[2] = std
    out[3:6] = omega.T @ a


@njit(cache=True, error_model="numpy")
def record_step(
    k,
    i,
    own_poly,
    position,
    planned_last,
    positions,
    velocities,
    polys,
    rows,
    omegas,
    offsets,
    kept,
    kappa,
    horizon,
    index,
    values,
    halfspaces,
    cursor,
    first,
):
    """UAV i's records at step k against its kept bodies ``kept`` (body indices b,
    ascending), appended from record ``cursor`` on; returns the next free record.

    Body b is row ``rows[b]`` of positions, velocities (., 3) and polys (., 4, 6), with
    omegas[b] (3, 3) and offsets[b]. Record m gets index[m] = (k, i, b), values[m] =
    (g, mean and std at stage 0, mean and std at the last stage) and, for the truth,
    the stage-0 half-space (normal, offset) in halfspaces[m - first]."""
    T = horizon
    own0 = _poly_cov(own_poly, 0.0)
    ownT = _poly_cov(own_poly, T)
    out = np.empty(6)
    m = cursor
    for b in kept:
        r = rows[b]
        omega = omegas[b]
        cov0 = own0 + _poly_cov(polys[r], 0.0)
        halfspace(omega, position - positions[r], cov0, offsets[b], kappa, out)
        index[m, 0], index[m, 1], index[m, 2] = k, i, b
        values[m, 0] = out[0]
        values[m, 1] = out[1]
        values[m, 2] = out[2]
        halfspaces[m - first, :3] = out[3:6]
        halfspaces[m - first, 3] = offsets[b]
        covT = ownT + _poly_cov(polys[r], T)
        relT = planned_last - (positions[r] + velocities[r] * T)
        halfspace(omega, relT, covT, offsets[b], kappa, out)
        values[m, 3] = out[1]
        values[m, 4] = out[2]
        m += 1
    return m


@njit(cache=True, error_model="numpy")
def kept_bodies(slots):
    """The body indices of ``slots`` (-1: an empty slot) in ascending order."""
    out = np.empty(slots.size, dtype=np.int64)
    count = 0
    for s in slots:
        if s >= 0:
            j = count
            while j > 0 and out[j - 1] > s:  # insertion sort: a handful of slots
                out[j] = out[j - 1]
                j -= 1
            out[j] = s
            count += 1
    return out[:count]


@njit(cache=True, error_model="numpy")
def record_team_step(
    k,
    own_polys,
    own_positions,
    planned_lasts,
    positions,
    velocities,
    polys,
    rows,
    omegas,
    offsets,
    slots,
    kappa,
    horizon,
    index,
    values,
    halfspaces,
    cursor,
):
    """:func:`record_step` for every UAV i of the team at step k, in one call: UAV i's
    own cubic own_polys[i], estimate own_positions[i], plan's end planned_lasts[i],
    body rows rows[i], omegas[i], offsets[i] and kept bodies ``kept_bodies(slots[i])``;
    returns the next free record."""
    first = cursor
    for i in range(own_polys.shape[0]):
        cursor = record_step(
            k,
            i,
            own_polys[i],
            own_positions[i],
            planned_lasts[i],
            positions,
            velocities,
            polys,
            rows[i],
            omegas[i],
            offsets[i],
            kept_bodies(slots[i]),
            kappa,
            horizon,
            index,
            values,
            halfspaces,
            cursor,
            first,
        )
    return cursor


@njit(cache=True, error_model="numpy")
def truth_step(p_true, obstacle_true, rows, index, halfspaces, inside, first, end):
    """inside[m] for the records first <= m < end of one step: whether the true
    relative position of UAV i = index[m, 1] to its body b = index[m, 2] (row
    rows[i, b] of the obstacles, then the UAVs) lay in the predicted half-space
    halfspaces[m - first] (normal, offset)."""
    n_o = obstacle_true.shape[0]
    for m in range(first, end):
        i, b = index[m, 1], index[m, 2]
        r = rows[i, b]
        normal = halfspaces[m - first, :3].copy()
        other = obstacle_true[r] if r < n_o else p_true[r - n_o]
        inside[m] = np.dot(normal, p_true[i] - other) <= halfspaces[m - first, 3]


def violation_probabilities(stats: np.ndarray) -> np.ndarray:
    """Phi(-mean / std) from (..., 2) (mean, std): 0 or 1 at std = 0, NaN where the
    record is NaN."""
    mean, std = stats[..., 0], stats[..., 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        p = 0.5 * erfc(mean / (std * _SQRT2))
    p = np.where(std == 0.0, np.where(mean > 0, 0.0, 1.0), p)
    return np.where(np.isnan(std), np.nan, p)
