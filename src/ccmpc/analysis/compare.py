"""Table 1 of the paper from many runs: per method and UAV, mean and spread.

``table.json`` follows DESIGN 4; ``table.md`` prints the same numbers beside the
paper's (for the paper's dynamic-obstacle scenario).
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["PAPER_TABLE_1", "summarise", "table_markdown"]

#: Paper, Table 1 (means of five runs): (convergence s, orbital length m, RMS m) per UAV
PAPER_TABLE_1 = {
    "ccmpc": [(20.2, 9.62, 1.54), (22.4, 11.9, 2.16), (20.5, 10.2, 1.82)],
    "deterministic": [(20.4, 11.2, 1.67), (25.4, 13.2, 2.63), (26.5, 12.1, 2.06)],
}


def _stats(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"mean": None, "std": None}
    arr = np.asarray(values, dtype=float)
    return {"mean": float(arr.mean()), "std": float(arr.std(ddof=1)) if arr.size > 1 else 0.0}


def summarise(
    scenario: str, seeds: list[int], runs: dict[str, list[dict[str, Any]]]
) -> dict[str, Any]:
    """table.json content from per-run metrics, ``runs[method] = [metrics, ...]``."""
    methods = {}
    for method, metrics in runs.items():
        n_uav = len(metrics[0]["uavs"])
        uavs = []
        for i in range(n_uav):
            conv = [m["uavs"][i]["convergence_time_s"] for m in metrics]
            converged = [c for c in conv if c is not None]
            stats = _stats(converged)
            uavs.append(
                {
                    "id": i + 1,
                    "convergence_time_s": {**stats, "converged": len(converged)},
                    "orbital_length_m": _stats([m["uavs"][i]["orbital_length_m"] for m in metrics]),
                    "rms_m": _stats([m["uavs"][i]["rms_m"] for m in metrics]),
                }
            )
        seps = [m["min_separation_m"] for m in metrics if m["min_separation_m"] is not None]
        clear = [
            u["min_clearance_m"]
            for m in metrics
            for u in m["uavs"]
            if u["min_clearance_m"] is not None
        ]
        methods[method] = {
            "uavs": uavs,
            "collisions": int(sum(m["collisions"] for m in metrics)),
            "runs_with_collision": int(sum(m["collisions"] > 0 for m in metrics)),
            "min_separation_m": float(min(seps)) if seps else None,
            "min_clearance_m": float(min(clear)) if clear else None,
            "fallbacks": int(sum(m["fallbacks"] for m in metrics)),
            "recoveries": int(sum(m.get("recoveries", 0) for m in metrics)),
            "solve_time_ms_p99": float(max(m["solve_time_ms"]["p99"] for m in metrics)),
        }
    return {"scenario": scenario, "runs": len(seeds), "seeds": list(seeds), "methods": methods}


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
