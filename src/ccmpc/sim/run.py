"""A finished run as files: trajectory.npz, metrics.json and trajectory.png.

The files are described in docs/reference/output-files.md.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ccmpc.analysis.encounters import calibration_counts, oscillation, run_encounters
from ccmpc.analysis.metrics import RunMetrics, UavMetrics, compute_metrics
from ccmpc.analysis.pair_records import pair_records
from ccmpc.avoidance.registry import get_method
from ccmpc.files import atomic_write_json, write_trajectory
from ccmpc.sim.simulate import RunResult

__all__ = ["measure", "run_metrics", "write_run", "write_run_files"]


def measure(result: RunResult) -> RunMetrics:
    """The metrics of a run (:class:`~ccmpc.analysis.metrics.RunMetrics`).

    Examples:
        >>> import ccmpc
        >>> scenario = ccmpc.builtin_scenario("paper-dynamic-obstacles")
        >>> result = ccmpc.simulate(scenario, seed=1, duration=0.5)
        >>> metrics = ccmpc.measure(result)
        >>> metrics.collisions, len(metrics.uavs), metrics.uavs[0].rms_m > 0
        (0, 3, True)
    """
    arrays = result.arrays()
    m = compute_metrics(arrays)
    chance = get_method(result.method).chance_margin
    shaking = oscillation(arrays)
    met = run_encounters(arrays) if pair_records(arrays) is not None else {}
    calibration = calibration_counts(arrays)
    uavs = tuple(UavMetrics(**{**u, **shaking[i]}) for i, u in enumerate(m["uavs"]))
    return RunMetrics(
        scenario=result.scenario.name,
        method=result.method,
        seed=result.seed,
        duration_s=float(result.t[-1]),
        uavs=uavs,
        collisions=m["collisions"],
        collision_steps=m["collision_steps"],
        collision_steps_during=m["collision_steps_during"],
        uav_steps=m["uav_steps"],
        min_separation_m=m["min_separation_m"],
        fallbacks=result.fallbacks,
        recoveries=result.recoveries,
        solver_status=dict(sorted(result.status_counts.items())),
        chance_margin_first_m=result.chance_margin_first if chance else 0.0,
        chance_margin_last_m=result.chance_margin_last if chance else 0.0,
        solve_time_mean_ms=m["solve_time_ms"]["mean"],
        solve_time_p99_ms=m["solve_time_ms"]["p99"],
        solve_time_max_ms=m["solve_time_ms"]["max"],
        status=result.status.value,
        encounters=met.get("encounters"),
        encounters_with_collision=met.get("encounters_with_collision"),
        calibration=tuple((r["samples"], r["violations"], r["predicted_sum"]) for r in calibration)
        or None,
        relaxed_steps=_relaxed_steps(result),
    )


def _relaxed_steps(result: RunResult) -> int | None:
    """UAV-steps that used a delta above the configured one (None: relaxation off)."""
    if result.delta_in_force is None:
        return None
    return int(np.count_nonzero(result.delta_in_force > result.scenario.controller.delta))


def run_metrics(result: RunResult) -> dict[str, Any]:
    """metrics.json content of a run (``measure(result).to_dict()``)."""
    return measure(result).to_dict()


def write_run_files(arrays: dict[str, np.ndarray], metrics: RunMetrics, out: Path) -> None:
    """Write a run folder (figure, trajectory.npz, metrics.json; each atomically) from
    its arrays and metrics: what ``ccmpc run`` writes, also for a run that finished
    elsewhere (a worker of ``ccmpc compare``)."""
    from ccmpc.analysis.plots import plot_3d, plot_top

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    title = f"{metrics.scenario} — {metrics.method} (seed {metrics.seed})"
    if arrays["obstacle_axes"].shape[0] > 0:
        plot_3d(arrays, out / "trajectory.png", title)
    else:
        plot_top(arrays, out / "trajectory.png", title)
    write_trajectory(out / "trajectory.npz", arrays)
    atomic_write_json(out / "metrics.json", metrics.to_dict())


def write_run(result: RunResult, out: Path) -> dict[str, Any]:
    """Write the three files of a run into ``out`` (each atomically); returns the metrics
    as the metrics.json object.

    Examples:
        >>> import pathlib, tempfile
        >>> import ccmpc
        >>> scenario = ccmpc.builtin_scenario("paper-dynamic-obstacles")
        >>> result = ccmpc.simulate(scenario, seed=1, duration=0.5)
        >>> out = pathlib.Path(tempfile.mkdtemp()) / "run"
        >>> _ = ccmpc.write_run(result, out)
        >>> sorted(p.name for p in out.iterdir())
        ['metrics.json', 'trajectory.npz', 'trajectory.png']
    """
    metrics = measure(result)
    write_run_files(result.arrays(), metrics, out)
    return metrics.to_dict()
