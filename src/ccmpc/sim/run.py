"""A finished run as files: trajectory.npz, metrics.json and trajectory.png (DESIGN 4)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ccmpc.analysis.metrics import compute_metrics
from ccmpc.sim.result import atomic_write_json, write_trajectory
from ccmpc.sim.simulate import RunResult

__all__ = ["run_metrics", "write_run"]


def run_metrics(result: RunResult) -> dict[str, Any]:
    """metrics.json content of a run."""
    m = compute_metrics(result.arrays())
    ccmpc = result.method == "ccmpc"
    return {
        "scenario": result.scenario.name,
        "method": result.method,
        "seed": result.seed,
        "duration_s": float(result.t[-1]),
        "uavs": m["uavs"],
        "collisions": m["collisions"],
        "collision_steps": m["collision_steps"],
        "collision_steps_during": m["collision_steps_during"],
        "uav_steps": m["uav_steps"],
        "min_separation_m": m["min_separation_m"],
        "fallbacks": result.fallbacks,
        "recoveries": result.recoveries,
        "solver_status": dict(sorted(result.status_counts.items())),
        "chance_margin_m": {
            "first_stage": result.chance_margin_first if ccmpc else 0.0,
            "last_stage": result.chance_margin_last if ccmpc else 0.0,
        },
        "solve_time_ms": m["solve_time_ms"],
    }


def write_run(result: RunResult, out: Path) -> dict[str, Any]:
    """Write the three files of a run into ``out`` (each atomically); returns the metrics."""
    from ccmpc.analysis.plots import plot_3d, plot_top

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    metrics = run_metrics(result)
    arrays = result.arrays()
    title = f"{result.scenario.name} — {result.method} (seed {result.seed})"
    if arrays["obstacle_axes"].shape[0] > 0:
        plot_3d(arrays, out / "trajectory.png", title)
    else:
        plot_top(arrays, out / "trajectory.png", title)
    write_trajectory(out / "trajectory.npz", arrays)
    atomic_write_json(out / "metrics.json", metrics)
    return metrics
