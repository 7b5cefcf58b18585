"""Sweep summaries: per method and parameter value, the Table 1 metrics with 95 %
intervals, collision rates with Wilson intervals, fallbacks; and the plots.

* mean, sample standard deviation and the 95 % Student-t interval of the mean
  of each metric (per UAV);
* collision rate per run (runs with at least one collision / runs) and per
  UAV-step (UAV-steps in contact / UAV-steps), each with its 95 % Wilson score
  interval, which stays meaningful at 0 events (its upper end is then the
  "rule of three"-like bound);
* fallbacks: total and per run.
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

__all__ = ["plot_summary", "summarise_records", "summary_markdown", "wilson_interval"]

Z95 = 1.959963984540054


def wilson_interval(successes: int, trials: int, z: float = Z95) -> tuple[float, float]:
    """95 % Wilson score interval of a binomial proportion."""
    if trials <= 0:
        return (math.nan, math.nan)
    p = successes / trials
    denom = 1.0 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denom
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denom
    lo = 0.0 if successes == 0 else max(0.0, centre - half)
    hi = 1.0 if successes == trials else min(1.0, centre + half)
    return (lo, hi)


def _mean_interval(values: list[float]) -> dict[str, Any]:
    arr = np.asarray(values, dtype=float)
    n = arr.size
    if n == 0:
        return {"n": 0, "mean": None, "std": None, "ci95": [None, None]}
    mean = float(arr.mean())
    if n == 1:
        return {"n": 1, "mean": mean, "std": 0.0, "ci95": [mean, mean]}
    std = float(arr.std(ddof=1))
    half = float(stats.t.ppf(0.975, n - 1) * std / math.sqrt(n))
    return {"n": n, "mean": mean, "std": std, "ci95": [mean - half, mean + half]}


def _group_label(record: dict[str, Any]) -> str:
    return json.dumps(record["params"], sort_keys=True)


def summarise_records(records: list[dict[str, Any]]) -> dict[str, Any]:
    """summary.json content."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in records:
        groups[(r["method"], _group_label(r))].append(r)
    out = []
    for (method, label), rs in sorted(groups.items()):
        metrics = [r["metrics"] for r in rs]
        n_uav = len(metrics[0]["uavs"])
        uavs = []
        for i in range(n_uav):
            conv = [m["uavs"][i]["convergence_time_s"] for m in metrics]
            uavs.append(
                {
                    "id": i + 1,
                    "convergence_time_s": {
                        **_mean_interval([c for c in conv if c is not None]),
                        "converged": sum(c is not None for c in conv),
                    },
                    "orbital_length_m": _mean_interval(
                        [m["uavs"][i]["orbital_length_m"] for m in metrics]
                    ),
                    "rms_m": _mean_interval([m["uavs"][i]["rms_m"] for m in metrics]),
                }
            )
        runs_with = sum(m["collisions"] > 0 for m in metrics)
        steps_in = sum(m.get("collision_steps", 0) for m in metrics)
        steps_all = sum(m.get("uav_steps", 0) for m in metrics)
        fallbacks = [m["fallbacks"] for m in metrics]
        clearances = [  # none at all with one UAV and no obstacle: null in summary.json
            u["min_clearance_m"]
            for m in metrics
            for u in m["uavs"]
            if u["min_clearance_m"] is not None
        ]
        out.append(
            {
                "method": method,
                "params": json.loads(label),
                "runs": len(rs),
                "uavs": uavs,
                "collisions": int(sum(m["collisions"] for m in metrics)),
                "collision_rate_per_run": {
                    "rate": runs_with / len(rs),
                    "events": runs_with,
                    "trials": len(rs),
                    "wilson95": list(wilson_interval(runs_with, len(rs))),
                },
                "collision_rate_per_uav_step": {
                    "rate": steps_in / steps_all if steps_all else None,
                    "events": steps_in,
                    "trials": steps_all,
                    "wilson95": list(wilson_interval(steps_in, steps_all)),
                },
                "fallbacks": {"total": int(sum(fallbacks)), "per_run": float(np.mean(fallbacks))},
                "min_clearance_m": float(min(clearances)) if clearances else None,
            }
        )
    return {"groups": out, "runs": len(records)}


def _fmt(stat: dict[str, Any], digits: int = 2) -> str:
    if stat["mean"] is None:
        return "-"
    lo, hi = stat["ci95"]
    return f"{stat['mean']:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def summary_markdown(summary: dict[str, Any], title: str) -> str:
    """summary.md: one row per method, parameter value and UAV."""
    lines = [
        f"# {title}",
        "",
        f"{summary['runs']} runs. Means with 95 % intervals.",
        "",
        "| method | params | UAV | convergence [s] (conv.) | orbital length [m] | RMS [m] |",
        "|---|---|---|---|---|---|",
    ]
    for g in summary["groups"]:
        params = ", ".join(f"{k}={v:g}" for k, v in g["params"].items()) or "-"
        for u in g["uavs"]:
            c = u["convergence_time_s"]
            lines.append(
                f"| {g['method']} | {params} | {u['id']} | {_fmt(c, 1)} "
                f"({c['converged']}/{g['runs']}) | {_fmt(u['orbital_length_m'])} | "
                f"{_fmt(u['rms_m'])} |"
            )
    lines += [
        "",
        "| method | params | runs | collisions | runs with one (Wilson 95 %) | "
        "per UAV-step (Wilson 95 %) | fallbacks / run | min clearance [m] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for g in summary["groups"]:
        params = ", ".join(f"{k}={v:g}" for k, v in g["params"].items()) or "-"
        pr, ps = g["collision_rate_per_run"], g["collision_rate_per_uav_step"]
        clr = g["min_clearance_m"]
        lines.append(
            f"| {g['method']} | {params} | {g['runs']} | {g['collisions']} | "
            f"{pr['rate']:.3g} [{pr['wilson95'][0]:.2g}, {pr['wilson95'][1]:.2g}] | "
            f"{ps['rate']:.2g} [{ps['wilson95'][0]:.2g}, {ps['wilson95'][1]:.2g}] | "
            f"{g['fallbacks']['per_run']:.2f} | {'-' if clr is None else f'{clr:.3f}'} |"
        )
    return "\n".join(lines) + "\n"


def plot_summary(records: list[dict[str, Any]], summary: dict[str, Any], out: Path) -> list[Path]:
    """metric_distributions.png and, when delta varies, collision_rate_vs_delta.png."""
    # a Figure without pyplot: the caller's matplotlib backend is left alone
    from matplotlib.figure import Figure
    from matplotlib.ticker import LogLocator, NullFormatter

    written = []
    groups: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in records:
        params = ", ".join(f"{k.split('.')[-1]}={v:g}" for k, v in sorted(r["params"].items()))
        groups[r["method"] + (f"\n{params}" if params else "")].append(r["metrics"])
    labels = sorted(groups)
    fig = Figure(figsize=(max(10, 1.6 * len(labels) * 3 / 2), 4.2))
    axes = fig.subplots(1, 3)
    for ax, (name, unit) in zip(
        axes, [("convergence_time_s", "s"), ("orbital_length_m", "m"), ("rms_m", "m")], strict=True
    ):
        data = [
            [u[name] for m in groups[lab] for u in m["uavs"] if u[name] is not None]
            for lab in labels
        ]
        ax.boxplot(data, tick_labels=labels, showmeans=True)
        ax.set_title(f"{name.rsplit('_', 1)[0].replace('_', ' ')} [{unit}] (all UAVs)")
        ax.tick_params(axis="x", labelsize=7)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    path = out / "metric_distributions.png"
    _save(fig, path)
    written.append(path)

    with_delta = [g for g in summary["groups"] if "controller.delta" in g["params"]]
    if with_delta:
        fig = Figure(figsize=(6, 5))
        ax = fig.subplots()
        for method, marker in (("ccmpc", "o"), ("deterministic", "s")):
            rows = sorted(
                (g for g in with_delta if g["method"] == method),
                key=lambda g: g["params"]["controller.delta"],
            )
            if not rows:
                continue
            d = np.array([g["params"]["controller.delta"] for g in rows])
            rate = np.array([g["collision_rate_per_uav_step"]["rate"] for g in rows])
            lo = np.array([g["collision_rate_per_uav_step"]["wilson95"][0] for g in rows])
            hi = np.array([g["collision_rate_per_uav_step"]["wilson95"][1] for g in rows])
            hit = rate > 0
            if np.any(hit):
                ax.errorbar(
                    d[hit],
                    rate[hit],
                    yerr=[rate[hit] - lo[hit], hi[hit] - rate[hit]],
                    fmt=marker,
                    label=f"{method}: rate (Wilson 95 %)",
                    capsize=3,
                )
            if np.any(~hit):
                ax.scatter(
                    d[~hit], hi[~hit], marker="v", label=f"{method}: no collision, upper 95 % bound"
                )
        span = np.array(
            [
                min(g["params"]["controller.delta"] for g in with_delta) / 2,
                max(g["params"]["controller.delta"] for g in with_delta) * 2,
            ]
        )
        ax.plot(span, span, "k--", lw=1, label="rate = delta")
        ax.set_xscale("log")
        ax.set_yscale("log")

        for axis in (ax.xaxis, ax.yaxis):
            axis.set_major_locator(LogLocator(base=10))
            axis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("delta (collision-probability threshold)")
        ax.set_ylabel("collisions per UAV-step")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3, which="both")
        fig.tight_layout()
        path = out / "collision_rate_vs_delta.png"
        _save(fig, path)
        written.append(path)
    return written


def _save(fig, path: Path) -> None:
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    fig.savefig(tmp, dpi=110)
    tmp.replace(path)
