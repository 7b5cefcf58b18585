"""Decision time per UAV-step of ``swarm-20`` teams: this tree against another, paired.

Usage::

    python benchmarks/decision_paired.py [--other-src OTHER_TREE/src] [--sizes 3,20]
        [--rounds 3] [--duration 4] [--out benchmarks/results/decision_paired.json]

Each measurement is one process that flies the first n UAVs of ``swarm-20``
(with its obstacles; seed 1) for ``--duration`` seconds after a 0.05 s warm-up
run, with the code cache already filled (run it once before: a cold build
would be timed otherwise), and reports the median and p99 of the run's
``solve_time`` (the controllers' decisions: slot selection, packing, solver
step). This tree and ``--other-src`` alternate, the order flipping every round,
so that a drift of the machine's speed (up to 2x within minutes on a shared
2-core machine) reaches both alike; the ratio printed is the median over the rounds
of this tree's median over the other's. Without ``--other-src`` only this
tree is measured. Each row also records the OCP's slot counts (obstacle slots,
UAV slots): a team of n UAVs gets min(``neighbour_slots``, n - 1) UAV slots, so
teams smaller than ``neighbour_slots`` + 1 solve a smaller OCP (``--sizes
3,4,5,6,10,20`` shows the cost growing with the slots and flat beyond). Both
trees share ``$CCMPC_CACHE_DIR`` (their generated modules have different names
when their code differs). The report records the commit of both trees, the
CPU model, the cores and the command line (:mod:`provenance`). Not part of the
test suite.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import numpy as np

from ccmpc.files import atomic_write_json
from provenance import default_out, describe, provenance, recorded_path, shown, tree_commit

_ONE = r"""
import json, sys
import numpy as np
from ccmpc.scenarios import resolve_scenario
from ccmpc.sim.simulate import simulate
size, duration = int(sys.argv[1]), float(sys.argv[2])
base = resolve_scenario("swarm-20")
scenario = base.replace(uavs=base.uavs[:size])
simulate(scenario, method="ccmpc", seed=1, duration=0.05)  # load the cached code
run = simulate(scenario, method="ccmpc", seed=1, duration=duration)
ms = run.solve_time.reshape(-1) * 1e3
# the slot counts make_controller gives the OCP (swarm-20 has more obstacles than
# obstacle slots, so every team size gets the slotted OCP)
nb = scenario.controller.neighbourhood
slots = [min(nb.obstacle_slots, len(scenario.obstacles)), min(nb.neighbour_slots, size - 1)]
print(json.dumps({"median_ms": float(np.median(ms)), "p99_ms": float(np.percentile(ms, 99)),
                  "ocp_slots": slots}))
"""


def _measure(src: str, size: int, duration: float) -> dict:
    env = dict(os.environ, PYTHONPATH=src)
    done = subprocess.run(
        [sys.executable, "-c", _ONE, str(size), str(duration)],
        env=env, capture_output=True, text=True, check=True,
    )  # fmt: skip
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--other-src", default=None, help="a source tree's src folder")
    parser.add_argument("--sizes", default="3,20")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--duration", type=float, default=4.0)
    parser.add_argument("--out", type=Path, default=default_out("decision_paired"))
    args = parser.parse_args()
    if args.other_src is not None and not (Path(args.other_src) / "ccmpc").is_dir():
        parser.exit(2, f"decision_paired: --other-src {args.other_src} has no ccmpc package\n")
    origin = provenance()
    print(describe(origin), flush=True)
    this = str(Path(__file__).resolve().parents[1] / "src")
    trees = {"this": this}
    if args.other_src:
        trees["other"] = str(Path(args.other_src).resolve())
    sizes = [int(s) for s in args.sizes.split(",")]
    results: dict[int, dict[str, list[dict]]] = {n: {k: [] for k in trees} for n in sizes}
    for r in range(args.rounds):
        order = list(trees) if r % 2 == 0 else list(trees)[::-1]
        for n in sizes:
            for name in order:
                results[n][name].append(_measure(trees[name], n, args.duration))
                print(f"round {r + 1}, {n} UAVs, {name}: {results[n][name][-1]}", flush=True)
    rows = []
    header = f"{'UAVs':>4} {'slots':>7} {'this median ms':>15} {'other median ms':>16}"
    print(f"\n{header} {'ratio':>6}")
    for n in sizes:
        this_ms = [m["median_ms"] for m in results[n]["this"]]
        slots = results[n]["this"][0].get("ocp_slots")
        row = {"uavs": n, "ocp_slots": slots, "this": results[n]["this"]}
        line = f"{n:>4} {slots!s:>7} {np.median(this_ms):>15.3f}"
        if "other" in trees:
            other_ms = [m["median_ms"] for m in results[n]["other"]]
            ratio = float(np.median([a / b for a, b in zip(this_ms, other_ms, strict=True)]))
            row.update(other=results[n]["other"], ratio_median=ratio)
            line += f" {np.median(other_ms):>16.3f} {ratio:>6.3f}"
        rows.append(row)
        print(line)
    atomic_write_json(
        args.out,
        {
            "benchmark": "decision_paired",
            "provenance": origin,
            "machine": {"platform": platform.platform(), "cpus": os.cpu_count()},
            "other_src": recorded_path(args.other_src, "--other-src"),
            "other_commit": tree_commit(args.other_src) if args.other_src else None,
            "rounds": args.rounds,
            "duration_s": args.duration,
            "rows": rows,
        },
    )
    print(f"wrote {shown(args.out)}")


if __name__ == "__main__":
    main()
