"""Table 1 of the paper from many runs: per method and UAV, mean and spread.

``ccmpc compare`` is a sweep over methods on the same seeds (one runs.jsonl,
see :mod:`ccmpc.sweep`); Table 1 is a summary of its records
(:func:`table_from_records`), with the statistics of :mod:`ccmpc.analysis.stats`
and the per-UAV summary the sweep summaries use.

``table.json`` is described in docs/reference/output-files.md; ``table.md``
prints the same numbers beside the paper's (for the paper's dynamic-obstacle
scenario).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from ccmpc.analysis.metrics import RunMetrics
from ccmpc.analysis.run_records import min_clearance, per_uav, record_metrics
from ccmpc.errors import DataError

__all__ = [
    "PAPER_METHODS",
    "PAPER_TABLE_1",
    "summarise",
    "table_from_records",
    "table_markdown",
]

#: Paper, Table 1 (means of five runs): (convergence s, orbital length m, RMS m) per UAV
PAPER_TABLE_1 = {
    "ccmpc": [(20.2, 9.62, 1.54), (22.4, 11.9, 2.16), (20.5, 10.2, 1.82)],
    "deterministic": [(20.4, 11.2, 1.67), (25.4, 13.2, 2.63), (26.5, 12.1, 2.06)],
}

#: the methods of the paper's Table 1: what ``ccmpc compare`` and ``ccmpc sweep`` run
#: unless ``--methods`` names others
PAPER_METHODS = tuple(PAPER_TABLE_1)


def _typed(metrics: RunMetrics | Mapping[str, Any]) -> RunMetrics:
    return metrics if isinstance(metrics, RunMetrics) else RunMetrics.from_dict(metrics)


def summarise(
    scenario: str,
    seeds: Sequence[int],
    runs: Mapping[str, Sequence[RunMetrics | Mapping[str, Any]]],
) -> dict[str, Any]:
    """table.json content from per-run metrics, ``runs[method] = [metrics, ...]``
    (:class:`RunMetrics` or metrics.json objects), methods in table order."""

    methods = {}
    for method, given in runs.items():
        metrics = [_typed(m) for m in given]
        seps = [m.min_separation_m for m in metrics if m.min_separation_m is not None]
        methods[method] = {
            "uavs": [
                {
                    "id": u.id,
                    "convergence_time_s": {
                        **u.convergence_time_s.mean_std(),
                        "converged": u.converged,
                    },
                    "orbital_length_m": u.orbital_length_m.mean_std(),
                    "rms_m": u.rms_m.mean_std(),
                }
                for u in per_uav(metrics)
            ],
            "collisions": int(sum(m.collisions for m in metrics)),
            "runs_with_collision": int(sum(m.collisions > 0 for m in metrics)),
            "min_separation_m": float(min(seps)) if seps else None,
            "min_clearance_m": min_clearance(metrics),
            "fallbacks": int(sum(m.fallbacks for m in metrics)),
            "recoveries": int(sum(m.recoveries or 0 for m in metrics)),
            "solve_time_ms_p99": float(max(m.solve_time_p99_ms for m in metrics)),
        }
    return {"scenario": scenario, "runs": len(seeds), "seeds": list(seeds), "methods": methods}


def table_from_records(
    scenario: str,
    seeds: Sequence[int],
    methods: Sequence[str],
    records: Sequence[Mapping[str, Any]],
) -> dict[str, Any]:
    """table.json content from runs.jsonl records: each method's run of each seed
    (records of other methods or seeds are left out). DataError if one is missing."""

    by_run = {(r["method"], r["seed"]): r for r in records}
    runs: dict[str, list[RunMetrics]] = {}
    for method in methods:
        runs[method] = []
        for seed in seeds:
            if (method, seed) not in by_run:
                raise DataError(f"runs.jsonl: no record of {method} seed {seed}")
            runs[method].append(record_metrics(by_run[(method, seed)]))
    return summarise(scenario, seeds, runs)


def _fmt(stat: dict[str, Any], digits: int = 2) -> str:
    if stat["mean"] is None:
        return "-"
    return f"{stat['mean']:.{digits}f} ± {stat['std']:.{digits}f}"


def table_markdown(table: dict[str, Any]) -> str:
    """Markdown Table 1 (with the paper's numbers for the paper scenario)."""
    paper = table["scenario"] == "paper-dynamic-obstacles"
    lines = [f"# Table 1 — {table['scenario']}, {table['runs']} runs (mean ± std over runs)", ""]
    header = "| method | UAV | convergence [s] (converged) | orbital length [m] | RMS [m] |"
    if paper:
        header += " paper: conv / length / RMS |"
    lines += [header, "|" + "---|" * (header.count("|") - 1)]
    for method, data in table["methods"].items():
        for u in data["uavs"]:
            conv = u["convergence_time_s"]
            row = (
                f"| {method} | {u['id']} | {_fmt(conv, 1)} ({conv['converged']}/"
                f"{table['runs']}) | {_fmt(u['orbital_length_m'])} | {_fmt(u['rms_m'])} |"
            )
            if paper and method in PAPER_TABLE_1 and u["id"] <= 3:
                c, length, rms = PAPER_TABLE_1[method][u["id"] - 1]
                row += f" {c} / {length} / {rms} |"
            lines.append(row)
    lines += [
        "",
        "| method | collisions (runs with one) | min separation [m] | "
        "min clearance [m] | brakes (fallbacks) | recoveries | p99 solve [ms] |",
        "|---|---|---|---|---|---|---|",
    ]
    for method, data in table["methods"].items():
        sep = data["min_separation_m"]
        clr = data["min_clearance_m"]
        lines.append(
            f"| {method} | {data['collisions']} ({data['runs_with_collision']}) | "
            f"{'-' if sep is None else f'{sep:.3f}'} | {'-' if clr is None else f'{clr:.3f}'} | "
            f"{data['fallbacks']} | {data.get('recoveries', 0)} | {data['solve_time_ms_p99']:.2f} |"
        )
    return "\n".join(lines) + "\n"
