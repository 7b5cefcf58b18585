"""The compiled simulation step against the Python loop: the simulation overhead per
step beside the solve time, and whether the run files are identical.

Usage::

    python benchmarks/compiled_step.py [--repeats 3] [--duration 30]
                                       [--out benchmarks/results/compiled_step.json]

Overhead: the paper scenario (3 UAVs, 2 obstacles, CCMPC, seed 1), the wall
time of the loop (:func:`ccmpc.sim.loop.run_loop`) minus the controllers'
decisions (the solve time the run records), as a fraction of that solve time;
and the loop alone, minus the whole controller calls (``command_time``, which
add the chance margins and the plan's end the controllers compute for the
logs); medians over ``--repeats`` runs per path, after one warm-up run each.
Target: at most 25 % with the compiled step.

Files: ``trajectory.npz`` and ``metrics.json`` of both paths with the solve
times written as zeros (``--no-timing``), compared byte for byte, for the paper
scenario (both methods), ``paper-formation-change`` and ``circle-swap-6``
(CCMPC), seed 1, ``--duration`` s (default: the scenario's). The report
records the commit, the CPU model, the cores and the command line
(:mod:`provenance`).
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

import ccmpc.sim.simulate as simulate_module
from ccmpc.files import atomic_write_json, write_trajectory
from ccmpc.scenarios import resolve_scenario
from ccmpc.sim.run import run_metrics
from provenance import default_out, describe, provenance, shown

PATHS = {"python": False, "compiled": True}
CASES = (
    ("paper-dynamic-obstacles", "ccmpc"),
    ("paper-dynamic-obstacles", "deterministic"),
    ("paper-formation-change", "ccmpc"),
    ("circle-swap-6", "ccmpc"),
)


def _overhead(compiled: bool, duration: float) -> dict[str, float]:
    """One timed run: loop wall time, solve time, overhead per step (ms) and fraction."""
    walls: list[float] = []
    real = simulate_module.run_loop

    def timed(*args, **kwargs):
        start = time.perf_counter()
        status = real(*args, **kwargs)
        walls.append(time.perf_counter() - start)
        return status

    simulate_module.run_loop = timed
    try:
        scenario = resolve_scenario("paper-dynamic-obstacles")
        result = simulate_module.simulate(
            scenario, seed=1, duration=duration, compiled_step=compiled
        )
    finally:
        simulate_module.run_loop = real
    solve, steps = float(result.solve_time.sum()), result.t.size
    calls = float(result.command_time.sum())
    return {
        "loop_s": walls[0],
        "solve_s": solve,
        "solve_ms_per_step": 1e3 * solve / steps,
        "overhead_ms_per_step": 1e3 * (walls[0] - solve) / steps,
        "overhead_fraction_of_solve": (walls[0] - solve) / solve,
        # the loop alone: everything but the whole controller calls (the controllers'
        # diagnostics for the logs, margins and the plan's end, are not in it)
        "loop_overhead_ms_per_step": 1e3 * (walls[0] - calls) / steps,
        "loop_overhead_fraction_of_solve": (walls[0] - calls) / solve,
    }


def _files(
    scenario: str, method: str, compiled: bool, duration: float | None, folder: Path
) -> tuple[bytes, bytes]:
    """The two run files of one path, as bytes."""
    result = simulate_module.simulate(
        resolve_scenario(scenario),
        method=method,
        seed=1,
        duration=duration,
        record_timing=False,
        compiled_step=compiled,
    )
    folder.mkdir(parents=True)
    write_trajectory(folder / "trajectory.npz", result.arrays())
    atomic_write_json(folder / "metrics.json", run_metrics(result))
    return (folder / "trajectory.npz").read_bytes(), (folder / "metrics.json").read_bytes()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--duration", type=float, default=None)
    parser.add_argument("--out", type=Path, default=default_out("compiled_step"))
    args = parser.parse_args()
    origin = provenance()
    print(describe(origin), flush=True)

    load_before = os.getloadavg()
    overhead: dict[str, list[dict]] = {p: [] for p in PATHS}
    for compiled in PATHS.values():
        _overhead(compiled, 0.1)  # warm-up: code loaded, kernels compiled or cached
    for _ in range(args.repeats):
        for path, compiled in PATHS.items():  # alternating, so that load changes hit both
            overhead[path].append(_overhead(compiled, args.duration or 30.0))
    medians = {
        path: {k: statistics.median(r[k] for r in rows) for k in rows[0]}
        for path, rows in overhead.items()
    }
    files = []
    with tempfile.TemporaryDirectory(prefix="ccmpc-compiled-step-") as tmp:
        for scenario, method in CASES:
            got = {
                path: _files(
                    scenario, method, compiled, args.duration, Path(tmp) / path / scenario / method
                )
                for path, compiled in PATHS.items()
            }
            same = [a == b for a, b in zip(got["python"], got["compiled"], strict=True)]
            files.append(
                {
                    "scenario": scenario,
                    "method": method,
                    "trajectory_npz_identical": same[0],
                    "metrics_json_identical": same[1],
                }
            )
    for path, m in medians.items():
        print(
            f"{path:>9}: solve {m['solve_ms_per_step']:.3f} ms/step, overhead "
            f"{m['overhead_ms_per_step']:.3f} ms/step = "
            f"{100 * m['overhead_fraction_of_solve']:.1f} % of the solve time (median); "
            f"without the controllers' diagnostics {m['loop_overhead_ms_per_step']:.3f} "
            f"ms/step = {100 * m['loop_overhead_fraction_of_solve']:.1f} %"
        )
    for f in files:
        print(
            f"{f['scenario']:>24} {f['method']:>14}: trajectory.npz identical "
            f"{f['trajectory_npz_identical']}, metrics.json identical {f['metrics_json_identical']}"
        )
    print(f"load average before: {load_before[0]:.2f} (1 min), cpus {os.cpu_count()}")
    atomic_write_json(
        args.out,
        {
            "benchmark": "compiled_step",
            "provenance": origin,
            "cpus": os.cpu_count(),
            "load_average_before": list(load_before),
            "overhead": overhead,
            "medians": medians,
            "files": files,
        },
    )
    print(f"wrote {shown(args.out)}")


if __name__ == "__main__":
    main()
