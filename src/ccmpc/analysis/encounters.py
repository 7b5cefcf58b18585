"""Encounter statistics of a run: true clearances per pair, encounters, collisions per
encounter, oscillation, and the calibration of the predicted violation probability.

* clearance: the true surface gap (m) between UAV i's ball and body b (obstacles
  first, then the other UAVs in index order: the order of the per-step records of
  :mod:`ccmpc.sim.records`); <= 0 is contact. It is computed from the true
  positions one UAV at a time (:func:`uav_clearances`, (K, B) each), and stored
  only for the encounter records (:func:`record_clearance`).
* An *encounter* of a (UAV, body) pair is a maximal stretch of steps with
  clearance below ``distance`` (default 1 m); it *collides* if the clearance
  reaches 0 in it. Every pair counts, whether or not the UAV's OCP held the body
  (:func:`run_encounters`). Rates per encounter are what a per-pair bound such as
  delta can be compared with, unlike rates diluted over every UAV-step.
* Oscillation per UAV: the mean-square power (m^2) of the tracking error
  p - p_ref above 0.5 Hz (one-sided periodogram over the run, Parseval), and
  the input total variation per second (sum over inputs and steps of |du| / s).
* Calibration: the stage-0 predicted violation probability, pooled over the
  encounter records (the steps, UAVs and bodies the OCPs held) and binned,
  against the empirical frequency with which the true relative position lay in
  the predicted violating half-space.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np

from ccmpc.analysis.pair_records import pair_records
from ccmpc.errors import DataError
from ccmpc.world.shapes import distances_to_ellipsoid

__all__ = [
    "CALIBRATION_BINS",
    "calibration_counts",
    "encounters",
    "has_contact",
    "oscillation",
    "pair_clearance",
    "record_clearance",
    "run_encounters",
    "uav_clearances",
]

#: edges of the predicted-probability bins of the calibration curve
CALIBRATION_BINS = (0.0, 1e-6, 1e-4, 1e-3, 3e-3, 1e-2, 3e-2, 0.1, 0.3, 1.0)
#: frequency above which the tracking error counts as oscillation (Hz)
OSCILLATION_HZ = 0.5


def uav_clearances(arrays: dict[str, np.ndarray]) -> Iterator[tuple[int, np.ndarray]]:
    """Per UAV i, in order: (i, its true clearance (K, B) (m) to every other body,
    in the records' order) (module docs), one UAV at a time."""
    p, radius = arrays["p"], arrays["uav_radius"]
    obs_p, axes, rot = arrays["obstacle_p"], arrays["obstacle_axes"], arrays["obstacle_rotation"]
    K, n, _ = p.shape
    n_o = axes.shape[0]
    obstacle_gap = np.empty((K, n, n_o))
    for o in range(n_o):
        body = np.einsum("ij,knj->kni", rot[o], p - obs_p[:, o : o + 1, :])
        d = distances_to_ellipsoid(body.reshape(-1, 3), axes[o]).reshape(K, n)
        obstacle_gap[:, :, o] = d - radius[None, :]
    for i in range(n):
        out = np.empty((K, n_o + n - 1))
        out[:, :n_o] = obstacle_gap[:, i]
        others = [j for j in range(n) if j != i]
        for b, j in enumerate(others):
            sep = np.linalg.norm(p[:, i] - p[:, j], axis=1)
            out[:, n_o + b] = sep - radius[i] - radius[j]
        yield i, out


def pair_clearance(arrays: dict[str, np.ndarray]) -> np.ndarray:
    """True clearance (K, n, B) (m) of every UAV to every other body (module docs)."""
    return np.stack([block for _, block in uav_clearances(arrays)], axis=1)


def record_clearance(arrays: dict[str, np.ndarray]) -> np.ndarray:
    """The true clearance (m) of each encounter record of the run's arrays
    (:mod:`ccmpc.analysis.pair_records`): ``record_clearance`` (R,)."""
    records = pair_records(arrays)
    if records is None:
        raise DataError("the run's arrays hold no encounter records")
    out = np.empty(records.step.size)
    for i, block in uav_clearances(arrays):
        mine = records.of_uav(i)
        out[mine] = block[records.step[mine], records.body[mine]]
    return out


def has_contact(arrays: dict[str, np.ndarray]) -> bool:
    """Whether any UAV touched any other body at any step (clearance <= 0)."""
    return any(bool(np.any(block <= 0.0)) for _, block in uav_clearances(arrays))


def _encounter_counts(clearance: np.ndarray, distance: float) -> tuple[int, int]:
    """(encounters, those with contact) over the columns of clearance (K, pairs)."""
    near = clearance < distance
    start = near.copy()
    start[1:] &= ~near[:-1]
    label = np.cumsum(start, axis=0)  # per column, the encounter a step belongs to
    hit = near & (clearance <= 0.0)
    column = np.broadcast_to(np.arange(near.shape[1]), near.shape)
    collided = np.unique(column[hit] * (near.shape[0] + 1) + label[hit]).size
    return int(start.sum()), int(collided)


def encounters(clearance: np.ndarray, distance: float = 1.0) -> dict[str, int]:
    """Encounters (per pair, both directions of a UAV pair counted once each UAV)
    and those that collided; ``clearance`` (K, n, B) as :func:`pair_clearance`."""
    total, collided = _encounter_counts(clearance.reshape(clearance.shape[0], -1), distance)
    return {"encounters": total, "encounters_with_collision": collided}


def run_encounters(arrays: dict[str, np.ndarray], distance: float = 1.0) -> dict[str, int]:
    """:func:`encounters` of every pair of a run, from its true positions (``p``,
    the radii and the obstacles), one UAV at a time."""
    total = collided = 0
    for _, block in uav_clearances(arrays):
        count, hit = _encounter_counts(block, distance)
        total, collided = total + count, collided + hit
    return {"encounters": total, "encounters_with_collision": collided}


def oscillation(arrays: dict[str, np.ndarray]) -> list[dict[str, float]]:
    """Per UAV: ``tracking_power_above_0p5hz_m2`` and ``input_total_variation_per_s``."""
    t, p, target, u = arrays["t"], arrays["p"], arrays["target"], arrays["u"]
    dt = float(t[1] - t[0]) if t.size > 1 else 1.0
    duration = max(float(t[-1] - t[0]), dt)
    freqs = np.fft.rfftfreq(t.size, dt)
    out = []
    for i in range(p.shape[1]):
        e = p[:, i] - target[:, i]
        e = e - e.mean(axis=0)
        spectrum = np.fft.rfft(e, axis=0)
        # Parseval: mean square = sum over the one-sided spectrum (doubling all but
        # the zero and the Nyquist bins) / K^2
        weight = np.full(freqs.size, 2.0)
        weight[0] = 1.0
        if t.size % 2 == 0:
            weight[-1] = 1.0
        power = weight[:, None] * np.abs(spectrum) ** 2 / t.size**2
        high = float(power[freqs > OSCILLATION_HZ].sum())
        variation = float(np.abs(np.diff(u[:, i], axis=0)).sum()) / duration
        out.append(
            {"tracking_power_above_0p5hz_m2": high, "input_total_variation_per_s": variation}
        )
    return out


def calibration_counts(arrays: dict[str, np.ndarray]) -> list[dict[str, Any]]:
    """Per bin of CALIBRATION_BINS (pooled over steps, UAVs and bodies of one run):
    ``samples`` (UAV-body-steps), ``violations`` (of those, the true relative
    position lay in the predicted half-space), ``predicted_sum`` (the sum of their
    predicted stage-0 probabilities, so that bins of many runs pool to a mean) and
    ``mean_predicted`` (None in an empty bin)."""
    records = pair_records(arrays)
    if records is None:
        return []
    predicted = records.violation_probability[:, 0]
    truth = records.in_violating_halfspace
    finite = np.isfinite(predicted)
    predicted, truth = predicted[finite], truth[finite]
    edges = np.asarray(CALIBRATION_BINS)
    index = np.clip(np.searchsorted(edges, predicted, side="right") - 1, 0, edges.size - 2)
    rows = []
    for b in range(edges.size - 1):
        mask = index == b
        count = int(mask.sum())
        rows.append(
            {
                "bin": [float(edges[b]), float(edges[b + 1])],
                "samples": count,
                "violations": int(truth[mask].sum()),
                "predicted_sum": float(predicted[mask].sum()),
                "mean_predicted": float(predicted[mask].mean()) if count else None,
            }
        )
    return rows
