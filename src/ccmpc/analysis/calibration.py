"""The calibration curve of the stage-0 violation probability, over a sweep's runs.

Each run's metrics.json ``calibration`` holds, per bin of predicted stage-0
violation probability (:data:`ccmpc.analysis.encounters.CALIBRATION_BINS`),
the samples (UAV-body-steps, per run), how many of them had the true relative
position in the predicted violating half-space, and (in records that hold
it: a bin of three entries) the sum of their predicted probabilities. Summed
over the runs of a method and group of swept settings (e.g. one delta) this
gives, per bin:

* ``empirical_frequency`` = violations / samples, with its Wilson 95 % interval;
* ``runs_with_samples`` and ``run_bootstrap95``: the samples of one run are
  consecutive steps of the same encounter, strongly correlated, so the Wilson
  interval (which takes them as independent) is too narrow when a few runs
  hold a bin's violations. The bootstrap resamples whole runs (seeded, 2000
  resamples; the percentile interval of the pooled frequency) and is the
  interval to read; [None, None] with fewer than 2 contributing runs;
* ``mean_predicted``: sum of predicted probabilities / samples, the x of the
  curve; None if a run of the pool holds only [samples, violations] per bin:
  the plot then places the bin at its geometric centre (or a decade
  below the upper edge for the bin starting at 0) and says so.

A calibrated prediction lies on y = x. The constraint only claims that the
probability the *plan* violates the half-space is at most delta, so bins above
delta should be rare for CCMPC. Every run enters, whatever its solver did: the
prediction is the estimator's, made before the solve. Empty bins have
``samples`` 0 and no frequency (the plot leaves them out).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ccmpc.analysis.encounters import CALIBRATION_BINS
from ccmpc.analysis.groups import Run, group_runs
from ccmpc.analysis.stats import wilson_interval
from ccmpc.errors import DataError

__all__ = ["calibration_curve", "calibration_report", "plot_position"]


def plot_position(lo: float, hi: float, mean_predicted: float | None) -> float:
    """Where a bin goes on the plot's x axis: its mean predicted probability, else
    its geometric centre (hi / 10 for a bin that starts at 0)."""
    if mean_predicted is not None:
        return mean_predicted
    return math.sqrt(lo * hi) if lo > 0 else hi / 10


def calibration_curve(
    rows_per_run: Sequence[Sequence[Sequence[float]]],
    edges: Sequence[float] = CALIBRATION_BINS,
) -> list[dict[str, Any]]:
    """Pool per-run calibration rows ([samples, violations(, predicted_sum)] per bin)
    into the curve: one entry per bin (module docs)."""
    n_bins = len(edges) - 1
    samples = [0] * n_bins
    violations = [0] * n_bins
    predicted = [0.0] * n_bins
    complete = [True] * n_bins
    per_run = np.zeros((len(rows_per_run), 2, n_bins))
    for i, rows in enumerate(rows_per_run):
        if len(rows) != n_bins:
            raise DataError(
                f"calibration of run {i}: {len(rows)} bins, expected {n_bins} "
                "(runs of different ccmpc versions?)"
            )
        for b, row in enumerate(rows):
            samples[b] += int(row[0])
            violations[b] += int(row[1])
            per_run[i, :, b] = row[0], row[1]
            if len(row) > 2:
                predicted[b] += float(row[2])
            elif row[0]:
                complete[b] = False
    boot = _run_bootstrap(per_run)
    curve = []
    for b in range(n_bins):
        n = samples[b]
        lo, hi = wilson_interval(violations[b], n)
        contributing = int(np.count_nonzero(per_run[:, 0, b]))
        curve.append(
            {
                "bin": [float(edges[b]), float(edges[b + 1])],
                "samples": n,
                "violations": violations[b],
                "empirical_frequency": violations[b] / n if n else None,
                "wilson95": [lo, hi] if n else [None, None],
                "runs_with_samples": contributing,
                "run_bootstrap95": boot[b] if contributing >= 2 else [None, None],
                "mean_predicted": predicted[b] / n if n and complete[b] else None,
            }
        )
    return curve


BOOTSTRAP_RESAMPLES = 2000


def _run_bootstrap(per_run: np.ndarray, seed: int = 0) -> list[list[float | None]]:
    """Per bin, the 95 % percentile interval of violations / samples over resamples
    of whole runs (per_run: (runs, 2, bins) of samples and violations)."""
    n_runs, _, n_bins = per_run.shape
    if n_runs == 0:
        return [[None, None]] * n_bins
    rng = np.random.default_rng(seed)
    counts = np.zeros((BOOTSTRAP_RESAMPLES, n_runs))
    for r in range(BOOTSTRAP_RESAMPLES):  # run multiplicities of each resample
        counts[r] = np.bincount(rng.integers(0, n_runs, n_runs), minlength=n_runs)
    samples = counts @ per_run[:, 0, :]  # (resamples, bins)
    violations = counts @ per_run[:, 1, :]
    out: list[list[float | None]] = []
    for b in range(n_bins):
        ok = samples[:, b] > 0
        if not ok.any():
            out.append([None, None])
            continue
        freq = violations[ok, b] / samples[ok, b]
        out.append([float(np.quantile(freq, 0.025)), float(np.quantile(freq, 0.975))])
    return out


def _delta(params: dict[str, Any], default: float | None) -> float | None:
    value = params.get("controller.delta", default)
    return float(value) if isinstance(value, int | float) else default


def calibration_report(
    runs: Sequence[Run], by: Sequence[str], default_delta: float | None = None
) -> dict[str, Any]:
    """calibration.json content: per group of ``by`` values and method, the pooled
    curve; ``deltas``: the group's delta values (swept, else ``default_delta``;
    several if the group pools them; empty if unknown). Runs without calibration
    records are counted."""
    groups = []
    for params, members in group_runs(runs, by):
        deltas = {_delta(r.params_dict, default_delta) for r in members} - {None}
        entry: dict[str, Any] = {
            "params": params,
            "deltas": sorted(deltas),
            "methods": [],
        }
        for method in sorted({r.method for r in members}):
            mine = [r.metrics for r in members if r.method == method]
            rows = [m.calibration for m in mine if m.calibration is not None]
            entry["methods"].append(
                {
                    "method": method,
                    "runs": len(mine),
                    "runs_without_calibration": len(mine) - len(rows),
                    "bins": calibration_curve(rows),
                }
            )
        groups.append(entry)
    return {
        "predicted": "stage-0 violation probability on the estimate (per UAV, body and step)",
        "empirical": "the true relative position lay in the predicted violating half-space",
        "edges": list(CALIBRATION_BINS),
        "by": list(by),
        "groups": groups,
    }
