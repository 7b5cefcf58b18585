"""The encounter records of one step (:mod:`ccmpc.sim.records`) as a numba kernel.

Same operations in the same order as :meth:`EncounterRecorder.record` and
:meth:`EncounterRecorder.truth` (products through BLAS with the same operand
layouts). The kernel stops short of the violation probability: it stores, per
stage, the mean distance beyond the half-space and its standard deviation, and
:func:`violation_probabilities` applies SciPy's ``erfc`` to them (the function
the Python records call), once per run.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from scipy.special import erfc

from ccmpc.sim.records import EncounterRecorder

__all__ = [
    "RecordArrays",
    "record_step",
    "record_team_step",
    "truth_step",
    "violation_probabilities",
]

_SQRT2 = math.sqrt(2.0)


@njit(cache=True, error_model="numpy")
def _poly_cov(c, tau):
    """3x3 from a (4, 6) cubic at tau (as ``poly_covariance``)."""
    e = c[0] + tau * (c[1] + tau * (c[2] + tau * c[3]))
    out = np.empty((3, 3))
    out[0, 0], out[0, 1], out[0, 2] = e[0], e[3], e[4]
    out[1, 0], out[1, 1], out[1, 2] = e[3], e[1], e[5]
    out[2, 0], out[2, 1], out[2, 2] = e[4], e[5], e[2]
    return out


@njit(cache=True, error_model="numpy")
def _halfspace(omega, relative, covariance, offset, kappa, out):
    """out = (g, mean, std, normal (3)) of ``records._halfspace`` (NaN at norm 0)."""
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
    bodies,
    omegas,
    offsets,
    kappa,
    horizon,
    chance_g,
    stats,
    halfspaces,
):
    """UAV i's records at step k against its bodies b, rows ``bodies[b]`` of positions,
    velocities (., 3) and polys (., 4, 6), with omegas (B, 3, 3) and offsets (B,):
    chance_g[k, i, b], the (mean, std) of both stages in stats[k, i, b, stage], the
    stage-0 half-space (normal, offset) in halfspaces[i, b]."""
    T = horizon
    own0 = _poly_cov(own_poly, 0.0)
    ownT = _poly_cov(own_poly, T)
    out = np.empty(6)
    for b in range(bodies.size):
        r = bodies[b]
        omega = omegas[b]
        cov0 = own0 + _poly_cov(polys[r], 0.0)
        _halfspace(omega, position - positions[r], cov0, offsets[b], kappa, out)
        chance_g[k, i, b] = out[0]
        stats[k, i, b, 0, 0] = out[1]
        stats[k, i, b, 0, 1] = out[2]
        halfspaces[i, b, :3] = out[3:6]
        halfspaces[i, b, 3] = offsets[b]
        covT = ownT + _poly_cov(polys[r], T)
        relT = planned_last - (positions[r] + velocities[r] * T)
        _halfspace(omega, relT, covT, offsets[b], kappa, out)
        stats[k, i, b, 1, 0] = out[1]
        stats[k, i, b, 1, 1] = out[2]


@njit(cache=True, error_model="numpy")
def record_team_step(
    k,
    own_polys,
    own_positions,
    planned_lasts,
    positions,
    velocities,
    polys,
    bodies,
    omegas,
    offsets,
    kappa,
    horizon,
    chance_g,
    stats,
    halfspaces,
):
    """:func:`record_step` for every UAV i of the team at step k, in one call: UAV i's
    own cubic own_polys[i], estimate own_positions[i], plan's end planned_lasts[i],
    body rows bodies[i], omegas[i] and offsets[i]."""
    for i in range(own_polys.shape[0]):
        record_step(
            k,
            i,
            own_polys[i],
            own_positions[i],
            planned_lasts[i],
            positions,
            velocities,
            polys,
            bodies[i],
            omegas[i],
            offsets[i],
            kappa,
            horizon,
            chance_g,
            stats,
            halfspaces,
        )


@njit(cache=True, error_model="numpy")
def truth_step(k, p_true, obstacle_true, halfspaces, inside):
    """inside[k, i, b]: whether the true relative position lay in UAV i's predicted
    half-space of body b (as ``EncounterRecorder.truth``)."""
    n, n_o = p_true.shape[0], obstacle_true.shape[0]
    for i in range(n):
        b = 0
        for o in range(n_o):
            normal = halfspaces[i, b, :3].copy()
            inside[k, i, b] = np.dot(normal, p_true[i] - obstacle_true[o]) <= halfspaces[i, b, 3]
            b += 1
        for j in range(n):
            if j != i:
                normal = halfspaces[i, b, :3].copy()
                inside[k, i, b] = np.dot(normal, p_true[i] - p_true[j]) <= halfspaces[i, b, 3]
                b += 1


def violation_probabilities(stats: np.ndarray) -> np.ndarray:
    """Phi(-mean / std) from (..., 2) (mean, std), as ``records._halfspace``: 0 or 1 at
    std = 0, NaN where the record is NaN."""
    mean, std = stats[..., 0], stats[..., 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        p = 0.5 * erfc(mean / (std * _SQRT2))
    p = np.where(std == 0.0, np.where(mean > 0, 0.0, 1.0), p)
    return np.where(np.isnan(std), np.nan, p)


class RecordArrays:
    """An :class:`~ccmpc.sim.records.EncounterRecorder`'s per-UAV constants as arrays
    (n UAVs, n_o obstacles, K steps), filled by :func:`record_step` and
    :func:`truth_step` in the recorder's own arrays."""

    def __init__(self, recorder: EncounterRecorder, n: int, n_o: int, K: int) -> None:
        B = n_o + n - 1
        self.recorder = recorder
        self.bodies = np.empty((n, B), dtype=np.int64)  # rows of the body arrays per UAV
        self.omegas = np.empty((n, B, 3, 3))
        self.offsets = np.empty((n, B))
        radii = recorder.radii
        for i in range(n):
            others = [j for j in range(n) if j != i]
            rows = list(range(n_o)) + [n_o + j for j in others]
            self.bodies[i] = rows
            for b in range(B):
                if b < n_o:
                    self.omegas[i, b] = recorder.omegas[i][b]
                    self.offsets[i, b] = 1.0
                else:
                    self.omegas[i, b] = np.eye(3)
                    self.offsets[i, b] = radii[i] + radii[others[b - n_o]]
        self.stats = np.full((K, n, B, 2, 2), np.nan)  # (mean, std) per stage
        self.halfspaces = recorder._halfspaces
        self.inside = recorder.in_violating_halfspace
        self.nan3 = np.full(3, np.nan)

        self.lasts = np.empty((n, 3))

    def record_team(self, k, own_polys, own_positions, infos, body_pos, body_vel, body_polys):
        """Every UAV's records at step k (:func:`record_team_step`): own_polys (n, 4, 6)
        and own_positions (n, 3) as the controllers received them, infos their
        ControlInfo (the plan's end, NaN where there is none)."""
        lasts = self.lasts
        for i, info in enumerate(infos):
            last = info.planned_last_position
            lasts[i] = self.nan3 if last is None else last
        r = self.recorder
        record_team_step(
            k,
            own_polys,
            own_positions,
            lasts,
            body_pos,
            body_vel,
            body_polys,
            self.bodies,
            self.omegas,
            self.offsets,
            r.kappa,
            r.horizon,
            r.chance_g,
            self.stats,
            self.halfspaces,
        )

    def finish(self, steps: int) -> None:
        """The violation probabilities of the recorded steps (NaN beyond)."""
        p = violation_probabilities(self.stats[:steps])
        self.recorder.violation_probability[:steps] = p
