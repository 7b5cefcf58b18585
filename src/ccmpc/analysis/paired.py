"""Paired differences between methods on the same seeds, with 95 % intervals.

Every method of a sweep sees the same noise for a given seed (and grid point),
so the question "is CCMPC better than X" is answered by the differences of the
two runs of each seed, not by two separate means with their spreads (the
seed-to-seed spread, common to both methods, cancels in the difference).

Sign: a difference is **method − reference**, per pair (run of the same seed
and the same value of every swept setting), in the metric's unit. The
reference is ``ccmpc`` by default. Each metric says which direction is better
(``better``: ``lower`` for times, lengths, RMS, oscillation and counts;
``higher`` for the clearance), and every result counts the pairs that favour
each side, so no one has to remember the sign: with ``better = "lower"`` a
positive mean difference means the method is worse than the reference.

Metrics, per UAV and for the team (``uav = "team"``):

* ``convergence_time_s`` (s): pairs where both runs converged; the pairs where
  only one did are counted (``only_reference`` / ``only_method`` have a value).
  Team: the time the last UAV converged (none if one never did);
* ``orbital_length_m`` (m; team: mean over the UAVs), ``rms_m`` (m; team: the
  RMS over time and UAVs, sqrt of the mean of the squared per-UAV RMS);
* ``tracking_power_above_0p5hz_m2`` (m^2) and ``input_total_variation_per_s``
  (1/s): the oscillation measures (team: mean over the UAVs);
* ``min_clearance_m`` (m, higher is better; team: the run's smallest);
* per run (team only): ``collisions`` (contact events), ``fallbacks`` (brakes)
  and ``recoveries``.

Runs whose solver failed are not mixed in (a result confounded by solver
fallbacks is not the method's). A run *failed* if its status is
``numerical_failure`` (it stopped early, its metrics cover a shorter flight) or
it *braked* (``fallbacks`` > 0). The performance metrics pair only runs of
which neither failed; the pairs left out are counted by reason
(``excluded``). The solver counts themselves (brakes, recoveries) are paired
over every pair without a numerical failure, since a brake is what they
measure. ``include_braked=True`` keeps braked runs in the performance
metrics (for a scenario where every run brakes at least once).

Interval: the default is the Student-t interval of the mean paired difference
(:func:`ccmpc.analysis.stats.describe`): exact for normal differences, and
compare's default of 5 seeds is far too few for a percentile bootstrap, whose
coverage is well below 95 % at n <= 10 (it ignores the t quantile's width).
``interval="bootstrap"`` gives a seeded percentile bootstrap (10 000
resamples), a check against skewed differences when there are many pairs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from ccmpc.analysis.groups import Run, group_runs
from ccmpc.analysis.metrics import RunMetrics
from ccmpc.analysis.stats import bootstrap_interval, describe
from ccmpc.errors import UsageError

__all__ = [
    "INTERVALS",
    "METRICS",
    "Comparison",
    "MetricSpec",
    "PairedDifference",
    "compare_methods",
    "paired_difference",
    "paired_report",
    "run_state",
]

#: interval methods of the paired differences; the first is the default
INTERVALS = ("t", "bootstrap")


@dataclass(frozen=True)
class MetricSpec:
    """A paired metric: its key, unit, better direction and where it lives."""

    name: str
    unit: str
    better: str  # "lower" or "higher"
    per_uav: bool = True
    solver_count: bool = False  # paired over braked runs too


METRICS = (
    MetricSpec("convergence_time_s", "s", "lower"),
    MetricSpec("orbital_length_m", "m", "lower"),
    MetricSpec("rms_m", "m", "lower"),
    MetricSpec("tracking_power_above_0p5hz_m2", "m^2", "lower"),
    MetricSpec("input_total_variation_per_s", "1/s", "lower"),
    MetricSpec("min_clearance_m", "m", "higher"),
    MetricSpec("collisions", "events per run", "lower", per_uav=False),
    MetricSpec("fallbacks", "brakes per run", "lower", per_uav=False, solver_count=True),
    MetricSpec("recoveries", "per run", "lower", per_uav=False, solver_count=True),
)


@dataclass(frozen=True)
class PairedDifference:
    """The paired difference method − reference of one metric over the pairs.

    Attributes:
        metric, unit, better: what (see the module docs); ``uav``: 1-based UAV or "team".
        n: pairs with a value in both runs.
        mean, std: mean and sample std of the differences (unit of the metric).
        ci95: 95 % interval of the mean difference (``interval``: "t" or "bootstrap");
            (None, None) with fewer than 2 pairs.
        favours_reference, favours_method, ties: pairs in which each side was better.
        only_reference, only_method: pairs in which only that run had a value
            (a UAV that converged in one run only).
    """

    metric: str
    uav: int | str
    unit: str
    better: str
    n: int
    mean: float | None
    std: float | None
    ci95: tuple[float | None, float | None]
    interval: str
    favours_reference: int
    favours_method: int
    ties: int
    only_reference: int = 0
    only_method: int = 0

    @property
    def verdict(self) -> str | None:
        """ "reference" or "method" if the interval excludes 0 on that side's
        better direction, "neither" if it holds 0, None with fewer than 2 pairs."""
        lo, hi = self.ci95
        if self.n < 2 or lo is None or hi is None:
            return None
        if lo <= 0.0 <= hi:
            return "neither"
        method_larger = lo > 0.0
        return "reference" if method_larger == (self.better == "lower") else "method"

    def to_dict(self) -> dict[str, Any]:
        return {
            "metric": self.metric,
            "uav": self.uav,
            "unit": self.unit,
            "better": self.better,
            "n": self.n,
            "mean": self.mean,
            "std": self.std,
            "ci95": list(self.ci95),
            "interval": self.interval,
            "favours_reference": self.favours_reference,
            "favours_method": self.favours_method,
            "ties": self.ties,
            "only_reference": self.only_reference,
            "only_method": self.only_method,
            "verdict": self.verdict,
        }


def paired_difference(
    method: Sequence[float | None],
    reference: Sequence[float | None],
    *,
    better: str = "lower",
    interval: str = "t",
    confidence: float = 0.95,
    seed: int = 0,
    metric: str = "",
    uav: int | str = "team",
    unit: str = "",
) -> PairedDifference:
    """Paired difference of two aligned sequences (pair k: ``method[k]`` and
    ``reference[k]``; None: no value in that run). ``seed``: of the bootstrap."""
    if len(method) != len(reference):
        raise ValueError("paired_difference: the two sequences must have the same length")
    if better not in ("lower", "higher"):
        raise ValueError(f"better: 'lower' or 'higher', got {better!r}")
    if interval not in INTERVALS:
        raise ValueError(f"interval: one of {INTERVALS}, got {interval!r}")
    both = [(m, r) for m, r in zip(method, reference, strict=True) if _ok(m) and _ok(r)]
    diffs = [m - r for m, r in both]
    d = describe(diffs, confidence)
    if d.n < 2:
        ci: tuple[float | None, float | None] = (None, None)  # no spread, no interval
    elif interval == "bootstrap":
        ci = bootstrap_interval(diffs, confidence, seed=seed)
    else:
        ci = d.ci95
    sign = 1.0 if better == "lower" else -1.0  # > 0: the method is worse
    return PairedDifference(
        metric=metric,
        uav=uav,
        unit=unit,
        better=better,
        n=d.n,
        mean=d.mean,
        std=d.std,
        ci95=ci,
        interval=interval,
        favours_reference=sum(sign * x > 0 for x in diffs),
        favours_method=sum(sign * x < 0 for x in diffs),
        ties=sum(x == 0 for x in diffs),
        only_reference=sum(_ok(r) and not _ok(m) for m, r in zip(method, reference, strict=True)),
        only_method=sum(_ok(m) and not _ok(r) for m, r in zip(method, reference, strict=True)),
    )


def _ok(value: float | None) -> bool:
    return value is not None and math.isfinite(value)


# --- values of one run ---------------------------------------------------------------------


def _team(metrics: RunMetrics, name: str) -> float | None:
    if name == "min_clearance_m":
        return metrics.min_clearance_m
    values = [getattr(u, name) for u in metrics.uavs]
    if any(v is None for v in values):
        return None  # a UAV never converged, or a record without the measure
    if name == "convergence_time_s":
        return max(values)
    if name == "rms_m":
        return math.sqrt(sum(v * v for v in values) / len(values))
    return sum(values) / len(values)


def metric_value(metrics: RunMetrics, spec: MetricSpec, uav: int | str) -> float | None:
    """The value of ``spec`` in one run, for UAV ``uav`` (1-based) or the "team"."""
    if not spec.per_uav:
        value = getattr(metrics, spec.name)
        return None if value is None else float(value)
    if uav == "team":
        return _team(metrics, spec.name)
    return getattr(metrics.uavs[int(uav) - 1], spec.name)


def run_state(metrics: RunMetrics, include_braked: bool = False) -> str:
    """``numerical_failure``, ``braked`` (fallbacks > 0; "ok" with include_braked) or "ok"."""
    if metrics.status == "numerical_failure":
        return "numerical_failure"
    if metrics.fallbacks > 0 and not include_braked:
        return "braked"
    return "ok"


# --- one method against the reference ---------------------------------------------------------


@dataclass(frozen=True)
class Comparison:
    """One method against the reference in one group of runs.

    Attributes:
        method, reference: the two methods; ``params``: the group's swept settings.
        pairs: seeds (grid points) with a run of both methods.
        used_pairs: of those, the pairs in the performance metrics (neither failed).
        excluded: pairs left out of the performance metrics, by the reason (a pair
            counts under each run that failed): ``reference_numerical_failure``,
            ``method_numerical_failure``, ``reference_braked``, ``method_braked``.
        reference_only, method_only: runs without a partner of the other method.
        differences: per metric and UAV, then the team.
    """

    method: str
    reference: str
    params: dict[str, Any]
    pairs: int
    used_pairs: int
    excluded: dict[str, int]
    reference_only: int
    method_only: int
    differences: tuple[PairedDifference, ...] = field(default=())

    def to_dict(self) -> dict[str, Any]:
        return {
            "method": self.method,
            "reference": self.reference,
            "params": dict(self.params),
            "pairs": self.pairs,
            "used_pairs": self.used_pairs,
            "excluded": dict(self.excluded),
            "reference_only": self.reference_only,
            "method_only": self.method_only,
            "differences": [d.to_dict() for d in self.differences],
        }


def _by_pair(runs: Sequence[Run], method: str) -> dict[tuple[Any, ...], RunMetrics]:
    return {(r.seed, r.params): r.metrics for r in runs if r.method == method}


def _usable_pairs(common, mine, theirs, include_braked: bool):
    """Of the common (seed, params) pairs: those where both runs are usable, those where
    neither failed numerically (for the solver's counts), and why the others are not."""
    excluded = {
        "reference_numerical_failure": 0,
        "method_numerical_failure": 0,
        "reference_braked": 0,
        "method_braked": 0,
    }
    used, solver_pairs = [], []
    for key in common:
        states = {
            "reference": run_state(theirs[key], include_braked),
            "method": run_state(mine[key], include_braked),
        }
        for side, state in states.items():
            if state != "ok":
                excluded[f"{side}_{state}"] += 1
        if "numerical_failure" not in states.values():
            solver_pairs.append(key)
        if set(states.values()) == {"ok"}:
            used.append(key)
    return used, solver_pairs, excluded


def compare_methods(
    runs: Sequence[Run],
    method: str,
    reference: str,
    params: dict[str, Any] | None = None,
    *,
    interval: str = "t",
    include_braked: bool = False,
    seed: int = 0,
) -> Comparison:
    """Paired differences of ``method`` − ``reference`` over ``runs`` (one group)."""
    mine, theirs = _by_pair(runs, method), _by_pair(runs, reference)
    common = sorted(set(mine) & set(theirs), key=lambda k: (k[0] is None, k[0] or 0, str(k[1])))
    used, solver_pairs, excluded = _usable_pairs(common, mine, theirs, include_braked)
    n_uavs = min((len(m.uavs) for m in [*mine.values(), *theirs.values()]), default=0)
    differences = []
    for spec in METRICS:
        keys = solver_pairs if spec.solver_count else used
        scopes: list[int | str] = [*range(1, n_uavs + 1), "team"] if spec.per_uav else ["team"]
        for uav in scopes:
            differences.append(
                paired_difference(
                    [metric_value(mine[k], spec, uav) for k in keys],
                    [metric_value(theirs[k], spec, uav) for k in keys],
                    better=spec.better,
                    interval=interval,
                    seed=seed,
                    metric=spec.name,
                    uav=uav,
                    unit=spec.unit,
                )
            )
    return Comparison(
        method=method,
        reference=reference,
        params=dict(params or {}),
        pairs=len(common),
        used_pairs=len(used),
        excluded=excluded,
        reference_only=len(set(theirs) - set(mine)),
        method_only=len(set(mine) - set(theirs)),
        differences=tuple(differences),
    )


def paired_report(
    runs: Sequence[Run],
    reference: str,
    by: Sequence[str],
    *,
    interval: str = "t",
    include_braked: bool = False,
    seed: int = 0,
) -> dict[str, Any]:
    """paired.json content: every other method against ``reference``, per group of
    ``by`` values (:func:`ccmpc.analysis.groups.group_runs`)."""
    if interval not in INTERVALS:
        raise UsageError(f"--interval {interval}: one of {', '.join(INTERVALS)}")
    groups = []
    for params, members in group_runs(runs, by):
        methods = sorted({r.method for r in members} - {reference})
        comparisons = [
            compare_methods(
                members,
                m,
                reference,
                params,
                interval=interval,
                include_braked=include_braked,
                seed=seed,
            ).to_dict()
            for m in methods
        ]
        groups.append({"params": params, "comparisons": comparisons})
    return {
        "reference": reference,
        "difference": "method - reference (per pair: same seed, same swept settings)",
        "interval": interval,
        "confidence": 0.95,
        "include_braked": include_braked,
        "by": list(by),
        "groups": groups,
    }
