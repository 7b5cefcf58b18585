"""Scale benchmark: team sizes, compile time, cost per UAV-step.

Usage::

    python benchmarks/scale.py [--sizes 3,5,10,20] [--duration 10] [--seed 1]
                               [--out benchmarks/results/scale.json]

Teams are the first n UAVs of the built-in ``swarm-20`` (a 4 x 5 grid, 1 m apart,
flying 12 m along -x), with its five moving obstacles and without them. Each
(size, obstacles) configuration runs in its own process with an empty code cache,
so that its first step measures the cold build: SymPy derivation, code generation
and numba compilation of every OCP the team needs (``compile_s``). The same
process then flies ``--duration`` seconds (seed ``--seed``) and reports, from the
run's ``solve_time`` (the controllers' decisions, ControlInfo.decision_seconds):

* per UAV-step: median and p99 (ms);
* per control step, all UAVs together on one core: median and p99 (ms), and
  both over Ts ("real time" is p99 / Ts <= 1);
* the whole simulation step (wall time of the run / steps, ms), which adds the
  plants, filters, trackers, predictions, logging diagnostics and records;
* brakes, recoveries and collisions of the run (a check, not a statistic).

Targets: ``swarm-20`` in real time (p99 / Ts <= 1 on one core), per-UAV-step
cost at 20 UAVs within 1.2x of the cost at 3, cold compile of a 20-UAV scenario
under 60 s. Prints a table and writes JSON with the commit, the CPU model, the
cores and the command line (:mod:`provenance`).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from provenance import default_out, describe, provenance, shown


def one(size: int, obstacles: bool, duration: float, seed: int) -> dict:
    """Measure one configuration in this process (its cache is empty)."""
    from ccmpc.scenarios import resolve_scenario
    from ccmpc.sim.simulate import simulate

    base = resolve_scenario("swarm-20")
    scenario = base.replace(uavs=base.uavs[:size], obstacles=base.obstacles if obstacles else ())
    start = time.perf_counter()
    simulate(scenario, seed=seed, duration=0.02)  # builds and compiles every OCP
    compile_s = time.perf_counter() - start
    start = time.perf_counter()
    run = simulate(scenario, seed=seed, duration=duration)
    wall = time.perf_counter() - start
    ts = scenario.controller.sampling_time
    per_uav = run.solve_time.reshape(-1) * 1e3
    per_step = run.solve_time.sum(axis=1) * 1e3
    return {
        "uavs": size,
        "obstacles": len(scenario.obstacles),
        "duration_s": duration,
        "seed": seed,
        "compile_s": compile_s,
        "uav_step_ms_median": float(np.median(per_uav)),
        "uav_step_ms_p99": float(np.percentile(per_uav, 99)),
        "control_step_ms_median": float(np.median(per_step)),
        "control_step_ms_p99": float(np.percentile(per_step, 99)),
        "control_step_over_ts_median": float(np.median(per_step) / (ts * 1e3)),
        "control_step_over_ts_p99": float(np.percentile(per_step, 99) / (ts * 1e3)),
        "simulation_step_ms": 1e3 * wall / run.t.size,
        "brakes": int(run.fallbacks),
        "recoveries": int(run.recoveries),
        "collision": run.status.name == "COLLISION",
    }


def _measure(size: int, obstacles: bool, duration: float, seed: int) -> dict:
    """Run :func:`one` in a fresh process with a fresh, empty code cache."""
    with tempfile.TemporaryDirectory(prefix="ccmpc-scale-") as cache:
        env = dict(os.environ, CCMPC_CACHE_DIR=cache, NUMBA_NUM_THREADS="1")
        cmd = [sys.executable, __file__, "--one", f"{size},{int(obstacles)},{duration},{seed}"]
        done = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise SystemExit(f"scale.py: size {size} failed:\n{done.stderr.strip()}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="3,5,10,20")
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--out", type=Path, default=default_out("scale"))
    parser.add_argument("--one", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        size, obstacles, duration, seed = args.one.split(",")
        print(json.dumps(one(int(size), obstacles == "1", float(duration), int(seed))))
        return
    origin = provenance()
    print(describe(origin), flush=True)
    sizes = [int(s) for s in args.sizes.split(",")]
    rows = [
        _measure(n, obstacles, args.duration, args.seed)
        for obstacles in (True, False)
        for n in sizes
    ]
    print(
        f"{'UAVs':>5}{'obst':>5}{'compile s':>10}{'UAV-step med':>13}{'p99 ms':>8}"
        f"{'step med ms':>12}{'p99 ms':>8}{'med/Ts':>7}{'p99/Ts':>7}{'sim step ms':>12}"
        f"{'brakes':>7}{'recov':>6}{'coll':>5}"
    )
    for r in rows:
        print(
            f"{r['uavs']:>5}{r['obstacles']:>5}{r['compile_s']:>10.1f}"
            f"{r['uav_step_ms_median']:>13.3f}{r['uav_step_ms_p99']:>8.3f}"
            f"{r['control_step_ms_median']:>12.2f}{r['control_step_ms_p99']:>8.2f}"
            f"{r['control_step_over_ts_median']:>7.2f}{r['control_step_over_ts_p99']:>7.2f}"
            f"{r['simulation_step_ms']:>12.2f}{r['brakes']:>7}{r['recoveries']:>6}"
            f"{'yes' if r['collision'] else 'no':>5}"
        )
    by = {(r["uavs"], r["obstacles"] > 0): r for r in rows}
    for obstacles in (True, False):
        small, large = by.get((min(sizes), obstacles)), by.get((max(sizes), obstacles))
        if small and large:
            ratio = large["uav_step_ms_median"] / small["uav_step_ms_median"]
            print(
                f"{'with' if obstacles else 'without'} obstacles: per-UAV-step median at "
                f"{max(sizes)} / at {min(sizes)} UAVs = {ratio:.2f}x"
            )
    from ccmpc.files import atomic_write_json

    report = {
        "benchmark": "scale",
        "provenance": origin,
        "machine": {"python": platform.python_version(), "cpus": os.cpu_count()},
        "rows": rows,
    }
    atomic_write_json(args.out, report)
    print(f"wrote {shown(args.out)}")


if __name__ == "__main__":
    main()
