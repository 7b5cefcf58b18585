"""Scale benchmark: team sizes, compile time, cost per UAV-step, the step's phases.

Usage::

    python benchmarks/scale.py [--sizes 3,5,10,20] [--duration 10] [--seed 1]
                               [--steps N] [--threads N] [--warm]
                               [--with-obstacles-only]
                               [--out benchmarks/results/scale.json]

Teams of up to 20 UAVs are the first n UAVs of the built-in ``swarm-20`` (a 4 x 5
grid, 1 m apart, flying 12 m along -x), with its five moving obstacles and without
them. A larger n is a square-ish grid 1 m apart (10 x 10 for 100) with six moving
obstacles: swarm-20's five, their paths stretched across the wider grid (lateral
start and speed times 2.5), and a sixth crossing along -y at x = 0. ``--steps``
sets ``controller.steps`` (the same horizon on that many stages; zeta and kmax
unchanged); ``--threads`` the threads of the UAVs' commands in a step (default 1:
one core). Each (size, obstacles) configuration runs in its own process with an
empty code cache, so that its first step measures the cold build: SymPy
derivation, code generation and numba compilation of every OCP the team needs
(``compile_s``); ``--warm`` uses the default cache instead (compile_s is then
the warm load). The same process then flies ``--duration`` seconds (seed
``--seed``) and reports, from the run's ``solve_time`` (the controllers'
decisions, ControlInfo.decision_seconds):

* per UAV-step: median and p99 (ms);
* per control step, all UAVs together on one core: median and p99 (ms), and
  both over Ts ("real time" is p99 / Ts <= 1);
* the whole simulation step (wall time of the run / steps, ms), which adds the
  plants, filters, trackers, predictions, logging diagnostics and records;
* the step's phases (:mod:`step_phases`), ms per control step: the solver
  steps, the neighbourhood, the packing, the diagnostics (margins, plan), the
  filters, the records, the log and the rest of the loop, and the loop's
  ``overhead``: everything in it that is not a solver step, over the solver
  steps' time (target <= 0.25), and over the decisions' time;
* brakes, recoveries and collisions of the run (a check, not a statistic).

Targets: ``swarm-20`` in real time (p99 / Ts <= 1 on one core), per-UAV-step
cost at 20 UAVs within 1.2x of the cost at 3, cold compile of a 20-UAV scenario
under 60 s. Prints a table and writes JSON with the commit, the CPU model, the
cores and the command line (:mod:`provenance`).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from provenance import default_out, describe, provenance, shown
from step_phases import timed_phases

#: the phases of the breakdown table, in order (step_phases.PHASES, loop aside)
SHOWN_PHASES = ("solver", "neighbourhood", "packing", "margins", "plan", "filters",
                "records", "log")  # fmt: skip


def team(size: int, obstacles: bool, steps: int | None):
    """The benchmark's scenario of ``size`` UAVs (see the module docs)."""
    from ccmpc.scenarios import resolve_scenario
    from ccmpc.sweep.grid import apply_params

    base = resolve_scenario("swarm-20")
    if steps is not None:
        base = apply_params(base, {"controller.steps": steps})
    if size <= len(base.uavs):
        return base.replace(uavs=base.uavs[:size], obstacles=base.obstacles if obstacles else ())
    columns = math.ceil(math.sqrt(size))
    rows = math.ceil(size / columns)
    offsets = [
        (r - (rows - 1) / 2, c - (columns - 1) / 2, 0.0)
        for r in range(rows)
        for c in range(columns)
    ][:size]
    first = base.uavs[0]
    uavs = tuple(dataclasses.replace(first, offset=o, target_offset=o) for o in offsets)
    crossing = [
        dataclasses.replace(
            o, center=(o.center[0], 2.5 * o.center[1], o.center[2]),
            velocity=(o.velocity[0], 2.5 * o.velocity[1], o.velocity[2]),
        )
        for o in base.obstacles
    ]  # fmt: skip
    sixth = dataclasses.replace(base.obstacles[0], center=(0.0, 11.5, 0.0),
                                velocity=(0.0, -1.5, 0.0))  # fmt: skip
    return base.replace(uavs=uavs, obstacles=(*crossing, sixth) if obstacles else ())


def one(size: int, obstacles: bool, duration: float, seed: int, steps: int | None,
        threads: int = 1) -> dict:  # fmt: skip
    """Measure one configuration in this process (its cache is empty unless --warm)."""
    from ccmpc.sim.simulate import simulate

    scenario = team(size, obstacles, steps)
    start = time.perf_counter()
    simulate(scenario, seed=seed, duration=0.02, threads=threads)  # builds and compiles
    compile_s = time.perf_counter() - start
    start = time.perf_counter()
    with timed_phases() as seconds:
        run = simulate(scenario, seed=seed, duration=duration, threads=threads)
    wall = time.perf_counter() - start
    ts = scenario.controller.sampling_time
    per_uav = run.solve_time.reshape(-1) * 1e3
    per_step = run.solve_time.sum(axis=1) * 1e3
    return {
        "uavs": size,
        "obstacles": len(scenario.obstacles),
        "steps": scenario.controller.steps,
        "threads": threads,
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
        "phases_ms_per_step": _phases(seconds, run),
        "brakes": int(run.fallbacks),
        "recoveries": int(run.recoveries),
        "collision": run.status.name == "COLLISION",
    }


def _phases(seconds: dict, run) -> dict:
    """ms per control step of each phase, the rest of the loop and the overheads."""
    steps = run.t.size
    phases = {name: 1e3 * seconds.get(name, 0.0) / steps for name in SHOWN_PHASES}
    loop = 1e3 * seconds["loop"] / steps
    decisions = 1e3 * float(run.solve_time.sum()) / steps
    commands = 1e3 * float(run.command_time.sum()) / steps
    phases["controller_rest"] = commands - sum(
        phases[n] for n in ("solver", "neighbourhood", "packing", "margins", "plan")
    )
    phases["loop_rest"] = loop - commands - sum(phases[n] for n in ("filters", "records", "log"))
    phases["loop"] = loop
    phases["decisions"] = decisions
    solver = phases["solver"] or math.nan  # nan: a tree without the timed solver step
    phases["overhead_over_solver"] = (loop - solver) / solver
    phases["overhead_over_decisions"] = (loop - decisions) / decisions
    return phases


def _measure(size: int, obstacles: bool, args: argparse.Namespace) -> dict:
    """Run :func:`one` in a fresh process (with a fresh, empty code cache unless --warm)."""
    spec = f"{size},{int(obstacles)},{args.duration},{args.seed},{args.steps or 0},{args.threads}"
    cmd = [sys.executable, __file__, "--one", spec]
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    with tempfile.TemporaryDirectory(prefix="ccmpc-scale-") as cache:
        if not args.warm:
            env["CCMPC_CACHE_DIR"] = cache
        done = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise SystemExit(f"scale.py: size {size} failed:\n{done.stderr.strip()}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def _print_runs(rows: list[dict]) -> None:
    print(
        f"{'UAVs':>5}{'obst':>5}{'stages':>7}{'thr':>4}{'compile s':>10}"
        f"{'UAV-step med':>13}{'p99 ms':>8}"
        f"{'step med ms':>12}{'p99 ms':>8}{'med/Ts':>7}{'p99/Ts':>7}{'sim step ms':>12}"
        f"{'brakes':>7}{'recov':>6}{'coll':>5}"
    )
    for r in rows:
        print(
            f"{r['uavs']:>5}{r['obstacles']:>5}{r['steps']:>7}{r['threads']:>4}"
            f"{r['compile_s']:>10.1f}"
            f"{r['uav_step_ms_median']:>13.3f}{r['uav_step_ms_p99']:>8.3f}"
            f"{r['control_step_ms_median']:>12.2f}{r['control_step_ms_p99']:>8.2f}"
            f"{r['control_step_over_ts_median']:>7.2f}{r['control_step_over_ts_p99']:>7.2f}"
            f"{r['simulation_step_ms']:>12.2f}{r['brakes']:>7}{r['recoveries']:>6}"
            f"{'yes' if r['collision'] else 'no':>5}"
        )


def _print_phases(rows: list[dict]) -> None:
    """The phases' table: ms per control step, then the loop's overheads."""
    names = (*SHOWN_PHASES, "controller_rest", "loop_rest", "loop")
    print("ms per control step by phase (overhead: the loop's time that is not a solver")
    print("step, over the solver steps' time and over the decisions' time)")
    print(f"{'UAVs':>5}{'obst':>5}" + "".join(f"{n[:12]:>13}" for n in names)
          + f"{'over solver':>12}{'over decis.':>12}")  # fmt: skip
    for r in rows:
        ph = r["phases_ms_per_step"]
        cells = "".join(f"{ph[n]:>13.2f}" for n in names)
        ratios = f"{ph['overhead_over_solver']:>12.2f}{ph['overhead_over_decisions']:>12.2f}"
        print(f"{r['uavs']:>5}{r['obstacles']:>5}{cells}{ratios}")


def _print_ratios(rows: list[dict], sizes: list[int]) -> None:
    by = {(r["uavs"], r["obstacles"] > 0): r for r in rows}
    for obstacles in (True, False):
        small, large = by.get((min(sizes), obstacles)), by.get((max(sizes), obstacles))
        if small and large:
            ratio = large["uav_step_ms_median"] / small["uav_step_ms_median"]
            print(
                f"{'with' if obstacles else 'without'} obstacles: per-UAV-step median at "
                f"{max(sizes)} / at {min(sizes)} UAVs = {ratio:.2f}x"
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="3,5,10,20")
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--steps", type=int, default=None, help="controller.steps")
    parser.add_argument("--threads", type=int, default=1, help="threads per step")
    parser.add_argument("--warm", action="store_true", help="use the default code cache")
    parser.add_argument("--with-obstacles-only", action="store_true")
    parser.add_argument("--out", type=Path, default=default_out("scale"))
    parser.add_argument("--one", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        size, obstacles, duration, seed, steps, threads = args.one.split(",")
        row = one(int(size), obstacles == "1", float(duration), int(seed), int(steps) or None,
                  int(threads))  # fmt: skip
        print(json.dumps(row))
        return
    origin = provenance()
    print(describe(origin), flush=True)
    sizes = [int(s) for s in args.sizes.split(",")]
    kinds = (True,) if args.with_obstacles_only else (True, False)
    rows = [_measure(n, obstacles, args) for obstacles in kinds for n in sizes]
    _print_runs(rows)
    _print_phases(rows)
    _print_ratios(rows, sizes)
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
