"""Encounter statistics of a run: true clearances per pair, encounters, collisions per
encounter, oscillation, and the calibration of the predicted violation probability.

* ``clearance`` (K, n, B): the true surface gap (m) between UAV i's ball and body
  b (obstacles first, then the other UAVs in index order: the order of the
  per-step records of :mod:`ccmpc.sim.records`); <= 0 is contact.
* An *encounter* of a (UAV, body) pair is a maximal stretch of steps with
  clearance below ``distance`` (default 1 m); it *collides* if the clearance
  reaches 0 in it. Rates per encounter are what a per-pair bound such as
  delta can be compared with, unlike rates diluted over every UAV-step.
* Oscillation per UAV: the mean-square power (m^2) of the tracking error
  p - p_ref above 0.5 Hz (one-sided periodogram over the run, Parseval), and
  the input total variation per second (sum over inputs and steps of |du| / s).
* Calibration: the stage-0 predicted violation probability, pooled over
  steps, UAVs and bodies and binned, against the empirical frequency with
  which the true relative position lay in the predicted violating half-space.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ccmpc.world.shapes import distances_to_ellipsoid

__all__ = [
    "CALIBRATION_BINS",
    "calibration_counts",
    "encounters",
    "oscillation",
    "pair_clearance",
]

#: edges of the predicted-probability bins of the calibration curve
CALIBRATION_BINS = (0.0, 1e-6, 1e-4, 1e-3, 3e-3, 1e-2, 3e-2, 0.1, 0.3, 1.0)
#: frequency above which the tracking error counts as oscillation (Hz)
OSCILLATION_HZ = 0.5


def pair_clearance(arrays: dict[str, np.ndarray]) -> np.ndarray:
    """True clearance (K, n, B) (m) of every UAV to every other body (module docs)."""
    p, radius = arrays["p"], arrays["uav_radius"]
    obs_p, axes, rot = arrays["obstacle_p"], arrays["obstacle_axes"], arrays["obstacle_rotation"]
    K, n, _ = p.shape
    n_o = axes.shape[0]
    out = np.empty((K, n, n_o + n - 1))
    for o in range(n_o):
        body = np.einsum("ij,knj->kni", rot[o], p - obs_p[:, o : o + 1, :])
        d = distances_to_ellipsoid(body.reshape(-1, 3), axes[o]).reshape(K, n)
        out[:, :, o] = d - radius[None, :]
    for i in range(n):
        others = [j for j in range(n) if j != i]
        for b, j in enumerate(others):
            sep = np.linalg.norm(p[:, i] - p[:, j], axis=1)
            out[:, i, n_o + b] = sep - radius[i] - radius[j]
    return out


def encounters(clearance: np.ndarray, distance: float = 1.0) -> dict[str, int]:
    """Encounters (per pair, both directions of a UAV pair counted once each UAV)
    and those that collided; ``clearance`` as :func:`pair_clearance`."""
    near = clearance < distance
    contact = clearance <= 0.0
    total = collided = 0
    K = near.shape[0]
    for i in range(near.shape[1]):
        for b in range(near.shape[2]):
            k = 0
            while k < K:
                if not near[k, i, b]:
                    k += 1
                    continue
                start = k
                while k < K and near[k, i, b]:
                    k += 1
                total += 1
                collided += bool(np.any(contact[start:k, i, b]))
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
    if "violation_probability" not in arrays:
        return []
    predicted = arrays["violation_probability"][..., 0].reshape(-1)
    truth = arrays["in_violating_halfspace"].reshape(-1)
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
