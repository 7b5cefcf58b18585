"""Sweep throughput on the embedded Dask LocalCluster, the Python loop against the
compiled simulation step, and whether both give the same results bit for bit.

Usage::

    python benchmarks/sweep.py [--scenario paper-dynamic-obstacles] [--runs 8]
                               [--duration 30] [--workers 2] [--repeats 3]
                               [--paths python,compiled]
                               [--out benchmarks/results/sweep.json]

The same grid (CCMPC, ``--runs`` seeds of ``--scenario`` on its own grid of the
horizon, ``--duration`` s each, default the scenario's) runs into a fresh folder
once per path and repeat, the paths alternating, after the generated code is in
the on-disk cache (``--paths compiled``: the compiled step alone, the sweeps'
default path; no comparison then). Throughput
counts completed runs over the wall time from the call to the last result
(cluster start, worker start-up and each worker's first load of the compiled
code included); per core divides by the workers. The figures are medians over
the repeats; the machine's load average is reported beside them (other jobs
on the machine slow both paths alike, not their ratio), and so is the CPU
time per run of ``--serial-runs`` runs executed one after another in this
process, which the load does not inflate. Bit equality: every
run's metrics and trajectory arrays of the two paths, except the wall-clock
solve times (what ``--no-timing`` writes as zeros). Target: the compiled step
at least 5x the runs per minute per core of the Python loop. The report records
the commit, the CPU model, the cores and the command line (:mod:`provenance`).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
from pathlib import Path

import numpy as np

from ccmpc.files import atomic_write_json
from provenance import default_out, describe, provenance, shown

#: what differs between two runs of one seed only through the wall clock
_TIMING_METRICS = ("solve_time_ms",)
PATHS = {"python": False, "compiled": True}


def _results(folder: Path) -> dict[str, tuple[dict, dict]]:
    """Per run key: (metrics without timing, trajectory arrays without solve_time)."""
    out = {}
    for line in (folder / "runs.jsonl").read_text().splitlines():
        record = json.loads(line)
        metrics = {k: v for k, v in record["metrics"].items() if k not in _TIMING_METRICS}
        with np.load(folder / record["trajectory"]) as npz:
            arrays = {k: npz[k] for k in npz.files if k not in ("solve_time", "command_time")}
        out[f"{record['method']}/{record['seed']}"] = (metrics, arrays)
    return out


def _differences(a: dict, b: dict) -> list[str]:
    """What differs between the runs of two paths (empty: identical bit for bit)."""
    if a.keys() != b.keys():
        return ["run keys"]
    diffs = []
    for key in sorted(a):
        (ma, xa), (mb, xb) = a[key], b[key]
        if ma != mb:
            diffs.append(f"{key}: metrics")
        for name in xa:
            if name not in xb or not np.array_equal(xa[name], xb[name], equal_nan=True):
                diffs.append(f"{key}: {name}")
    return diffs


def _cpu_per_run(specs, compiled: bool, runs: int) -> list[float]:
    """CPU seconds of each of ``runs`` runs executed one after another in this process
    (after a first, untimed run: code loaded), as a sweep worker executes them."""
    import time
    from dataclasses import asdict

    from ccmpc.sweep.runner import execute_run

    payloads = [{**asdict(s), "params": [list(p) for p in s.params]} for s in specs]
    execute_run(payloads[0], None, compiled)
    seconds = []
    for payload in payloads[1 : runs + 1]:
        start = time.process_time()
        execute_run(payload, None, compiled)
        seconds.append(time.process_time() - start)
    return seconds


def _arguments() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper-dynamic-obstacles")
    parser.add_argument("--runs", type=int, default=8)
    parser.add_argument("--duration", type=float, default=None, help="s (default: the scenario's)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--serial-runs", type=int, default=3, help="runs timed in CPU seconds, per path"
    )
    parser.add_argument(
        "--paths", default="python,compiled", help="of python,compiled (comma-separated)"
    )
    parser.add_argument("--out", type=Path, default=default_out("sweep"))
    args = parser.parse_args()
    args.paths = [p for p in args.paths.split(",") if p]
    unknown = [p for p in args.paths if p not in PATHS]
    if unknown or not args.paths:
        parser.error(f"--paths: expected python and/or compiled, got {args.paths}")
    if not 1 <= args.serial_runs < args.runs:
        parser.error("--serial-runs: at least 1 and fewer than --runs (the first run loads)")
    return args


def _comparison(medians: dict, cpu_medians: dict, differences: list[str]) -> dict:
    """The compiled step against the Python loop (printed and returned for the report)."""
    ratio = (
        medians["compiled"]["runs_per_minute_per_core"]
        / medians["python"]["runs_per_minute_per_core"]
    )
    per_cpu = cpu_medians["python"] / cpu_medians["compiled"]
    print(f"compiled / python, runs per minute per core: {ratio:.2f}x (target >= 5x)")
    print(f"compiled / python, runs per CPU-minute: {per_cpu:.2f}x")
    print(f"identical results bit for bit (timing aside): {not differences} {differences[:5]}")
    return {
        "compiled_over_python_per_core": ratio,
        "compiled_over_python_per_cpu_second": per_cpu,
        "identical_bit_for_bit": not differences,
        "differences": differences,
    }


def main() -> None:
    args = _arguments()
    chosen = {p: PATHS[p] for p in args.paths}
    origin = provenance()
    print(describe(origin), flush=True)

    from ccmpc.scenarios import resolve_scenario
    from ccmpc.sweep.grid import build_grid
    from ccmpc.sweep.runner import _warm_up, run_sweep

    specs = build_grid(args.scenario, ["ccmpc"], [], args.runs, 1, args.duration)
    duration = specs[0].duration_s
    _warm_up(specs)
    load_before = os.getloadavg()
    rows: dict[str, list[dict]] = {p: [] for p in chosen}
    first_results: dict[str, dict] = {}
    with tempfile.TemporaryDirectory(prefix="ccmpc-sweep-bench-") as tmp:
        for repeat in range(args.repeats):
            for path, compiled in chosen.items():
                folder = Path(tmp) / f"{path}-{repeat}"
                report = run_sweep(
                    specs,
                    folder,
                    workers=args.workers,
                    keep_trajectories=True,
                    compiled_step=compiled,
                )
                per_minute = report.ran / report.seconds * 60.0
                rows[path].append(
                    {
                        "runs": report.ran,
                        "seconds": report.seconds,
                        "runs_per_minute": per_minute,
                        "runs_per_minute_per_core": per_minute / args.workers,
                        "first_task_latency_s": report.first_result_s,
                        "load_average_1min_after": os.getloadavg()[0],
                    }
                )
                if repeat == 0:
                    first_results[path] = _results(folder)
        both = len(first_results) == 2
        differences = (
            _differences(first_results["python"], first_results["compiled"]) if both else []
        )
    cpu = {
        path: _cpu_per_run(specs, compiled, args.serial_runs) for path, compiled in chosen.items()
    }
    cpu_medians = {path: statistics.median(v) for path, v in cpu.items()}
    medians = {
        path: {
            key: statistics.median(r[key] for r in rs)
            for key in ("seconds", "runs_per_minute", "runs_per_minute_per_core")
        }
        for path, rs in rows.items()
    }
    scenario = resolve_scenario(args.scenario)
    print(
        f"{args.scenario} ({scenario.controller.steps} stages over "
        f"{scenario.controller.horizon:g} s): {args.runs} runs of {duration:g} s, "
        f"{args.workers} workers, {args.repeats} repeats"
    )
    print(f"{'path':>10}{'seconds':>9}{'runs/min':>10}{'per core':>10}   (medians)")
    for path, m in medians.items():
        print(
            f"{path:>10}{m['seconds']:>9.1f}{m['runs_per_minute']:>10.2f}"
            f"{m['runs_per_minute_per_core']:>10.2f}"
        )
    print(
        "CPU seconds per run, one process (load-independent): "
        + ", ".join(
            f"{p} {v:.2f} ({60.0 / v:.2f} runs per CPU-minute)" for p, v in cpu_medians.items()
        )
    )
    report = {
        "benchmark": "sweep",
        "provenance": origin,
        "grid": {
            "scenario": args.scenario,
            "steps": scenario.controller.steps,
            "method": "ccmpc",
            "runs": args.runs,
            "duration_s": duration,
        },
        "workers": args.workers,
        "repeats": args.repeats,
        "cpus": os.cpu_count(),
        "load_average_before": list(load_before),
        "results": rows,
        "medians": medians,
        "cpu_seconds_per_run": cpu,
        "cpu_seconds_per_run_median": cpu_medians,
        "runs_per_cpu_minute": {p: 60.0 / v for p, v in cpu_medians.items()},
    }
    if both:
        report.update(_comparison(medians, cpu_medians, differences))
    print(f"load average before: {load_before[0]:.2f} (1 min), cpus {os.cpu_count()}")
    atomic_write_json(args.out, report)
    print(f"wrote {shown(args.out)}")


if __name__ == "__main__":
    main()
