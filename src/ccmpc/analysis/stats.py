"""The statistics of every summary (Table 1, sweep summaries): one implementation.

* :func:`describe`: sample size, mean, sample standard deviation (ddof = 1; 0
  for a single value) and the 95 % Student-t interval of the mean;
* :func:`bootstrap_interval`: a seeded percentile bootstrap interval of the
  mean (the alternative to the t interval for paired differences; see
  :mod:`ccmpc.analysis.paired` for which one is the default and why);
* :func:`wilson_interval`: the 95 % Wilson score interval of a binomial
  proportion, which stays meaningful at 0 events (its upper end is then the
  "rule of three"-like bound).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

__all__ = ["Z95", "Description", "bootstrap_interval", "describe", "wilson_interval"]

#: two-sided 95 % quantile of the standard normal distribution
Z95 = 1.959963984540054


@dataclass(frozen=True)
class Description:
    """Sample statistics of one metric over runs (None where there is no value)."""

    n: int
    mean: float | None
    std: float | None
    ci95: tuple[float | None, float | None]

    def mean_std(self) -> dict[str, float | None]:
        """``{"mean", "std"}`` (Table 1's shape)."""
        return {"mean": self.mean, "std": self.std}

    def to_dict(self) -> dict[str, object]:
        """``{"n", "mean", "std", "ci95": [lo, hi]}`` (the sweep summary's shape)."""
        return {"n": self.n, "mean": self.mean, "std": self.std, "ci95": list(self.ci95)}


def describe(values: Sequence[float], confidence: float = 0.95) -> Description:
    """Mean, sample std and the Student-t interval of the mean of ``values``."""
    arr = np.asarray(values, dtype=float)
    n = int(arr.size)
    if n == 0:
        return Description(0, None, None, (None, None))
    mean = float(arr.mean())
    if n == 1:
        return Description(1, mean, 0.0, (mean, mean))
    std = float(arr.std(ddof=1))
    half = float(stats.t.ppf(0.5 + confidence / 2, n - 1) * std / math.sqrt(n))
    return Description(n, mean, std, (mean - half, mean + half))


def bootstrap_interval(
    values: Sequence[float],
    confidence: float = 0.95,
    *,
    resamples: int = 10_000,
    seed: int = 0,
) -> tuple[float | None, float | None]:
    """Percentile bootstrap interval of the mean of ``values``: ``resamples`` resamples
    with replacement drawn from ``numpy.random.default_rng(seed)`` (so the same
    values give the same interval). (None, None) without values; (v, v) for one."""
    arr = np.asarray(values, dtype=float)
    if arr.size == 0:
        return (None, None)
    if arr.size == 1:
        return (float(arr[0]), float(arr[0]))
    rng = np.random.default_rng(seed)
    means = arr[rng.integers(0, arr.size, size=(resamples, arr.size))].mean(axis=1)
    tail = 100 * (1 - confidence) / 2
    lo, hi = np.percentile(means, [tail, 100 - tail])
    return (float(lo), float(hi))


def wilson_interval(successes: int, trials: int, z: float = Z95) -> tuple[float, float]:
    """95 % Wilson score interval of a binomial proportion (nan, nan) without trials."""
    if trials <= 0:
        return (math.nan, math.nan)
    p = successes / trials
    denom = 1.0 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denom
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denom
    lo = 0.0 if successes == 0 else max(0.0, centre - half)
    hi = 1.0 if successes == trials else min(1.0, centre + half)
    return (lo, hi)
