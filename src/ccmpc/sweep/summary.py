"""Sweep summaries: per method and parameter value, the Table 1 metrics with 95 %
intervals, collision rates with Wilson intervals, fallbacks; and the plots.

* mean, sample standard deviation and the 95 % Student-t interval of the mean
  of each metric (per UAV);
* collision rate per run (runs with at least one collision / runs) and per
  UAV-step (UAV-steps in contact / UAV-steps), each with its 95 % Wilson score
  interval, which stays meaningful at 0 events (its upper end is then the
  "rule of three"-like bound);
* fallbacks: total and per run.

Every record's metrics are read through
:class:`~ccmpc.analysis.metrics.RunMetrics` and every statistic comes from
:mod:`ccmpc.analysis.stats`; Table 1 (:mod:`ccmpc.analysis.compare`) is the
same per-UAV summary of the runs of a ``ccmpc compare``.
"""

from __future__ import annotations

import itertools
import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from ccmpc.analysis.metrics import RunMetrics
from ccmpc.analysis.run_records import min_clearance, per_uav, record_metrics
from ccmpc.analysis.stats import wilson_interval

__all__ = [
    "distributions_figure",
    "plot_summary",
    "summarise_records",
    "summary_markdown",
    "wilson_interval",
]


def _group_label(record: dict[str, Any]) -> str:
    return json.dumps(record["params"], sort_keys=True)


def summarise_records(records: list[dict[str, Any]]) -> dict[str, Any]:
    """summary.json content."""
    groups: dict[tuple[str, str], list[RunMetrics]] = defaultdict(list)
    for r in records:
        groups[(r["method"], _group_label(r))].append(record_metrics(r))
    out = []
    for (method, label), metrics in sorted(groups.items()):
        uavs = [
            {
                "id": u.id,
                "convergence_time_s": {**u.convergence_time_s.to_dict(), "converged": u.converged},
                "orbital_length_m": u.orbital_length_m.to_dict(),
                "rms_m": u.rms_m.to_dict(),
            }
            for u in per_uav(metrics)
        ]
        runs = len(metrics)
        runs_with = sum(m.collisions > 0 for m in metrics)
        steps_in = sum(m.collision_steps for m in metrics)
        steps_all = sum(m.uav_steps for m in metrics)
        fallbacks = [m.fallbacks for m in metrics]
        out.append(
            {
                "method": method,
                "params": json.loads(label),
                "runs": runs,
                "uavs": uavs,
                "collisions": int(sum(m.collisions for m in metrics)),
                "collision_rate_per_run": {
                    "rate": runs_with / runs,
                    "events": runs_with,
                    "trials": runs,
                    "wilson95": list(wilson_interval(runs_with, runs)),
                },
                "collision_rate_per_uav_step": {
                    "rate": steps_in / steps_all if steps_all else None,
                    "events": steps_in,
                    "trials": steps_all,
                    "wilson95": list(wilson_interval(steps_in, steps_all)),
                },
                "fallbacks": {"total": int(sum(fallbacks)), "per_run": float(np.mean(fallbacks))},
                # none at all with one UAV and no obstacle: null in summary.json
                "min_clearance_m": min_clearance(metrics),
            }
        )
    return {"groups": out, "runs": len(records)}


def _fmt(stat: dict[str, Any], digits: int = 2) -> str:
    if stat["mean"] is None:
        return "-"
    lo, hi = stat["ci95"]
    return f"{stat['mean']:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def _value(v) -> str:
    """A swept value for a label: numbers in short form, names as they are."""
    return f"{v:g}" if isinstance(v, int | float) else str(v)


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
        params = ", ".join(f"{k}={_value(v)}" for k, v in g["params"].items()) or "-"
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
        params = ", ".join(f"{k}={_value(v)}" for k, v in g["params"].items()) or "-"
        pr, ps = g["collision_rate_per_run"], g["collision_rate_per_uav_step"]
        clr = g["min_clearance_m"]
        per_step = (
            "-"  # no UAV-step at all
            if ps["rate"] is None
            else f"{ps['rate']:.2g} [{ps['wilson95'][0]:.2g}, {ps['wilson95'][1]:.2g}]"
        )
        lines.append(
            f"| {g['method']} | {params} | {g['runs']} | {g['collisions']} | "
            f"{pr['rate']:.3g} [{pr['wilson95'][0]:.2g}, {pr['wilson95'][1]:.2g}] | "
            f"{per_step} | "
            f"{g['fallbacks']['per_run']:.2f} | {'-' if clr is None else f'{clr:.3f}'} |"
        )
    return "\n".join(lines) + "\n"


def plot_summary(records: list[dict[str, Any]], summary: dict[str, Any], out: Path) -> list[Path]:
    """metric_distributions.png and, when delta varies, collision_rate_vs_delta.png."""
    from ccmpc.analysis.plots import save_figure

    written = []
    path = out / "metric_distributions.png"
    save_figure(distributions_figure(records), path)
    written.append(path)

    with_delta = [g for g in summary["groups"] if "controller.delta" in g["params"]]
    if with_delta:
        path = out / "collision_rate_vs_delta.png"
        _plot_collision_rate_vs_delta(with_delta, path)
        written.append(path)
    return written


def distributions_figure(records: list[dict[str, Any]]):
    """The figure of metric_distributions.png: convergence time, orbital length and
    RMS of every UAV, one box per method and swept settings (a matplotlib Figure)."""
    # a Figure without pyplot: the caller's matplotlib backend is left alone
    from matplotlib.figure import Figure

    groups: dict[str, list[RunMetrics]] = defaultdict(list)
    for r in records:
        # one line per swept setting, so that a box's label is as narrow as its
        # longest setting
        params = "\n".join(
            f"{k.split('.')[-1]}={_value(v)}" for k, v in sorted(r["params"].items())
        )
        groups[r["method"] + (f"\n{params}" if params else "")].append(record_metrics(r))
    labels = sorted(groups)
    # a box per label in each of the 3 panels, each as wide as its label's longest
    # line at 7 pt (about 0.075 in per character) and at least 0.55 in
    longest = max((len(line) for lab in labels for line in lab.split("\n")), default=1)
    per_box = max(0.55, 0.075 * longest)
    fig = Figure(figsize=(max(10.0, 3 * len(labels) * per_box + 1.5), 4.2))
    axes = fig.subplots(1, 3)
    for ax, (name, unit) in zip(
        axes, [("convergence_time_s", "s"), ("orbital_length_m", "m"), ("rms_m", "m")], strict=True
    ):
        data = [
            [getattr(u, name) for m in groups[lab] for u in m.uavs if getattr(u, name) is not None]
            for lab in labels
        ]
        ax.boxplot(data, tick_labels=labels, showmeans=True)
        ax.set_title(f"{name.rsplit('_', 1)[0].replace('_', ' ')} [{unit}] (all UAVs)")
        ax.tick_params(axis="x", labelsize=7)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def _plot_collision_rate_vs_delta(with_delta: list[dict[str, Any]], path: Path) -> None:
    """Collision rate per UAV-step against delta (log-log), per method, with the
    Wilson intervals; runs without a collision show the interval's upper end."""
    from matplotlib.figure import Figure
    from matplotlib.ticker import LogLocator, NullFormatter

    from ccmpc.analysis.plots import save_figure

    fig = Figure(figsize=(6, 5))
    ax = fig.subplots()
    methods = sorted({g["method"] for g in with_delta})
    for method, marker in zip(methods, itertools.cycle("osD^v<>"), strict=False):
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
    save_figure(fig, path)
