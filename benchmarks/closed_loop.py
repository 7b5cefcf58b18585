"""Closed-loop benchmark of the paper's dynamic-obstacle scenario (3 UAVs, 2 obstacles,
N = 100, Ts = 10 ms).

Usage::

    python benchmarks/closed_loop.py [--seeds 3] [--out benchmarks/results/closed_loop.json]

Reports, per method, the median and p99 solve time per UAV-step (the
controller's decision: its parameter packing, the ``CGMRES.update`` and any
recovery, logged as ``solve_time`` in trajectory.npz; the whole controller call,
which adds the chance margins and the plan's end computed for the logs only, is
``command_time`` and printed beside it), the
controller compute per control step (the three UAVs' solves added up) over Ts,
and the whole simulation step (estimators, predictions, plant) per control
step. Runs are single-threaded, so "per control step" is one core's time.

Targets: compute per control step <= 0.3 Ts (three UAVs in under 3 ms), and
the per-UAV-step median within 1.5x of the generic UAV-sized problem
(``ccmpc.examples.uav_tracking``, 11 states x 4 inputs, N = 100, kmax = 10),
measured in the same run. The reference runs 1000 updates
right after every formation run; the paired ratio (each run's median over the
reference measured right after it, median over the runs) is the one to read on
a machine whose speed drifts, the pooled one (all runs' median over the
references' median) is printed beside it. The report records the commit, the
CPU model, the cores and the command line (:mod:`provenance`).
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

import numpy as np

from ccmpc.files import atomic_write_json
from provenance import default_out, describe, provenance, shown


def _uav_sized_median_ms(updates: int = 3000) -> float:
    """Median ms per update of the generic UAV-sized problem (benchmarks/solver.py's
    ``uav_tracking`` row), measured here so that the ratio is a same-run ratio."""
    from ccmpc.examples import solver_for, uav_tracking
    from ccmpc.ocp.closed_loop import simulate as closed_loop

    s = uav_tracking.SETTINGS
    solver = solver_for(uav_tracking.problem(), s)
    run = closed_loop(solver, np.zeros(11), updates * s.sampling_time, params=[1.0, -1.0, 0.5])
    return float(np.median(run.update_time) * 1e3)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--duration", type=float, default=30.0)
    parser.add_argument("--out", type=Path, default=default_out("closed_loop"))
    args = parser.parse_args()
    origin = provenance()
    print(describe(origin), flush=True)

    from ccmpc.scenarios import resolve_scenario
    from ccmpc.sim.simulate import simulate

    scenario = resolve_scenario("paper-dynamic-obstacles")
    ts = scenario.controller.sampling_time
    for method in ("ccmpc", "deterministic"):  # load (or compile) each method's code once
        simulate(scenario, method=method, duration=0.05)
    rows = []
    references: list[float] = []  # UAV-sized medians (ms), one after every run
    for method in ("ccmpc", "deterministic"):
        per_uav, per_step, wall, whole, paired = [], [], [], [], []
        fallbacks = recoveries = 0
        for seed in range(1, args.seeds + 1):
            start = time.perf_counter()
            r = simulate(scenario, method=method, seed=seed, duration=args.duration)
            wall.append((time.perf_counter() - start) / r.t.size)
            # the reference right after each run: a ratio of two medians measured
            # seconds apart, so that a drift of the machine's speed cancels
            reference_now = _uav_sized_median_ms(updates=1000)
            references.append(reference_now)
            paired.append(float(np.median(r.solve_time) * 1e3 / reference_now))
            per_uav.append(r.solve_time.reshape(-1))
            whole.append(r.command_time.reshape(-1))
            per_step.append(r.solve_time.sum(axis=1))
            fallbacks += r.fallbacks
            recoveries += r.recoveries
        uav = np.concatenate(per_uav) * 1e3
        call = np.concatenate(whole) * 1e3
        step = np.concatenate(per_step) * 1e3
        rows.append(
            {
                "method": method,
                "uav_steps": int(uav.size),
                "solve_ms_median": float(np.median(uav)),
                "solve_ms_p99": float(np.percentile(uav, 99)),
                "command_ms_median": float(np.median(call)),
                "control_step_ms_median": float(np.median(step)),
                "control_step_ms_p99": float(np.percentile(step, 99)),
                "control_step_over_ts_median": float(np.median(step) / (ts * 1e3)),
                "simulation_step_ms_mean": float(np.mean(wall) * 1e3),
                "fallbacks": fallbacks,
                "recoveries": recoveries,
                "paired_ratios": paired,
                "paired_ratio_median": float(np.median(paired)),
            }
        )

    reference = float(np.median(references))
    print(
        f"{'method':<14}{'solve med ms':>13}{'p99 ms':>9}{'call med ms':>12}{'3 UAVs med ms':>15}"
        f"{'p99 ms':>9}{'/ Ts':>7}{'sim step ms':>13}{'brakes':>8}{'recoveries':>12}"
    )
    for r in rows:
        print(
            f"{r['method']:<14}{r['solve_ms_median']:>13.3f}{r['solve_ms_p99']:>9.3f}"
            f"{r['command_ms_median']:>12.3f}"
            f"{r['control_step_ms_median']:>15.3f}{r['control_step_ms_p99']:>9.3f}"
            f"{r['control_step_over_ts_median']:>7.2f}{r['simulation_step_ms_mean']:>13.2f}"
            f"{r['fallbacks']:>8}{r['recoveries']:>12}"
        )
    for r in rows:
        r["ratio_to_uav_sized"] = r["solve_ms_median"] / reference
    print(
        f"UAV-sized problem (examples.uav_tracking: 11 x 4, N = 100, kmax = 10, single "
        f"shooting), 1000 updates after every run: median {reference:.3f} ms per update; "
        "formation / UAV-sized, pooled medians: "
        + ", ".join(f"{r['method']} {r['ratio_to_uav_sized']:.2f}x" for r in rows)
    )
    print(
        "paired (each run against the reference measured right after it), median over "
        "runs [range]: "
        + ", ".join(
            f"{r['method']} {r['paired_ratio_median']:.2f}x "
            f"[{min(r['paired_ratios']):.2f}, {max(r['paired_ratios']):.2f}]"
            for r in rows
        )
    )
    report = {
        "benchmark": "closed_loop",
        "provenance": origin,
        "scenario": "paper-dynamic-obstacles",
        "seeds": args.seeds,
        "duration_s": args.duration,
        "machine": {"python": platform.python_version(), "cpus": os.cpu_count()},
        "uav_sized_reference_ms": reference,
        "uav_sized_reference_ms_runs": references,
        "results": rows,
    }
    atomic_write_json(args.out, report)
    print(f"wrote {shown(args.out)}")


if __name__ == "__main__":
    main()
