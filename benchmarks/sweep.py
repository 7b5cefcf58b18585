"""Sweep throughput on the embedded Dask LocalCluster, the Python loop against the
compiled simulation step, and whether both give the same results bit for bit.

Usage::

    python benchmarks/sweep.py [--runs 8] [--duration 30] [--workers 2] [--repeats 3]
                               [--out benchmarks/results/sweep.json]

The same grid (CCMPC, ``--runs`` seeds of the paper scenario, ``--duration`` s
each) runs into a fresh folder once per path and repeat, the two paths
alternating, after the generated code is in the on-disk cache. Throughput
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=8)
    parser.add_argument("--duration", type=float, default=30.0)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--serial-runs", type=int, default=3, help="runs timed in CPU seconds, per path"
    )
    parser.add_argument("--out", type=Path, default=default_out("sweep"))
    args = parser.parse_args()
    origin = provenance()
    print(describe(origin), flush=True)

    from ccmpc.sweep.grid import build_grid
    from ccmpc.sweep.runner import _warm_up, run_sweep

    specs = build_grid("paper-dynamic-obstacles", ["ccmpc"], [], args.runs, 1, args.duration)
    _warm_up(specs)
    load_before = os.getloadavg()
    rows: dict[str, list[dict]] = {p: [] for p in PATHS}
    first_results: dict[str, dict] = {}
    with tempfile.TemporaryDirectory(prefix="ccmpc-sweep-bench-") as tmp:
        for repeat in range(args.repeats):
            for path, compiled in PATHS.items():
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
        differences = _differences(first_results["python"], first_results["compiled"])
    cpu = {
        path: _cpu_per_run(specs, compiled, args.serial_runs) for path, compiled in PATHS.items()
    }
    cpu_medians = {path: statistics.median(v) for path, v in cpu.items()}
    medians = {
        path: {
            key: statistics.median(r[key] for r in rs)
            for key in ("seconds", "runs_per_minute", "runs_per_minute_per_core")
        }
        for path, rs in rows.items()
    }
    ratio = (
        medians["compiled"]["runs_per_minute_per_core"]
        / medians["python"]["runs_per_minute_per_core"]
    )
    print(
        f"{args.runs} runs of {args.duration:g} s, {args.workers} workers, {args.repeats} repeats"
    )
    print(f"{'path':>10}{'seconds':>9}{'runs/min':>10}{'per core':>10}   (medians)")
    for path, m in medians.items():
        print(
            f"{path:>10}{m['seconds']:>9.1f}{m['runs_per_minute']:>10.2f}"
            f"{m['runs_per_minute_per_core']:>10.2f}"
        )
    print(f"compiled / python, runs per minute per core: {ratio:.2f}x (target >= 5x)")
    print(
        "CPU seconds per run, one process (load-independent): "
        + ", ".join(f"{p} {v:.2f}" for p, v in cpu_medians.items())
        + f" -> {cpu_medians['python'] / cpu_medians['compiled']:.2f}x runs per CPU-minute"
    )
    print(f"identical results bit for bit (timing aside): {not differences} {differences[:5]}")
    print(f"load average before: {load_before[0]:.2f} (1 min), cpus {os.cpu_count()}")
    report = {
        "benchmark": "sweep",
        "provenance": origin,
        "grid": {
            "scenario": "paper-dynamic-obstacles",
            "method": "ccmpc",
            "runs": args.runs,
            "duration_s": args.duration,
        },
        "workers": args.workers,
        "repeats": args.repeats,
        "cpus": os.cpu_count(),
        "load_average_before": list(load_before),
        "results": rows,
        "medians": medians,
        "compiled_over_python_per_core": ratio,
        "cpu_seconds_per_run": cpu,
        "cpu_seconds_per_run_median": cpu_medians,
        "compiled_over_python_per_cpu_second": cpu_medians["python"] / cpu_medians["compiled"],
        "identical_bit_for_bit": not differences,
        "differences": differences,
    }
    atomic_write_json(args.out, report)
    print(f"wrote {shown(args.out)}")


if __name__ == "__main__":
    main()
