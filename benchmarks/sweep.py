"""Sweep throughput on the embedded Dask LocalCluster: runs per minute at 1 and 2
workers and the first-task latency.

Usage::

    python benchmarks/sweep.py [--runs 12] [--duration 10] [--out benchmarks/results/sweep.json]

The same grid (CCMPC, ``--runs`` seeds of the paper scenario, ``--duration`` s
each) runs once per worker count into a fresh folder, after the generated code
is in the on-disk cache. Throughput counts completed runs over the wall time
from the call to the last result (cluster start included); the first-task
latency is the time from the call to the first result written. Target (issue
4): speed-up >= 1.7x from 1 to 2 workers on 2 cores.
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

from ccmpc.sim.result import atomic_write_json


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=12)
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--out", default="benchmarks/results/sweep.json")
    args = parser.parse_args()

    from ccmpc.sweep.grid import build_grid
    from ccmpc.sweep.runner import _warm_up, run_sweep

    specs = build_grid("paper-dynamic-obstacles", ["ccmpc"], [], args.runs, 1, args.duration)
    _warm_up(specs)
    rows = []
    for workers in (1, 2):
        with tempfile.TemporaryDirectory(prefix="ccmpc-sweep-bench-") as tmp:
            report = run_sweep(specs, tmp, workers=workers)
        rows.append(
            {
                "workers": workers,
                "runs": report.ran,
                "seconds": report.seconds,
                "runs_per_minute": report.ran / report.seconds * 60.0,
                "first_task_latency_s": report.first_result_s,
            }
        )
    speedup = rows[1]["runs_per_minute"] / rows[0]["runs_per_minute"]
    print(f"{'workers':>8}{'runs':>6}{'seconds':>9}{'runs/min':>10}{'first result s':>16}")
    for r in rows:
        print(
            f"{r['workers']:>8}{r['runs']:>6}{r['seconds']:>9.1f}{r['runs_per_minute']:>10.2f}"
            f"{r['first_task_latency_s']:>16.2f}"
        )
    print(f"speed-up 1 -> 2 workers: {speedup:.2f}x (target >= 1.7x)")
    report = {
        "benchmark": "sweep",
        "grid": {"runs": args.runs, "duration_s": args.duration},
        "cpus": os.cpu_count(),
        "results": rows,
        "speedup_1_to_2": speedup,
    }
    out = Path(args.out)
    atomic_write_json(out, report)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
