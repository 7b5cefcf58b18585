"""Solver trust benchmark: brakes, recoveries, refused steps and collisions per run.

For each scenario (both paper scenarios and ``circle-swap-6`` by default) and
each MPC method, runs ``--seeds`` noise seeds through the sweep engine (Dask,
resumable: rerunning the same command skips finished runs; records in
``OUT/<scenario>/runs.jsonl``) and prints, per scenario and method:

* brakes (``fallbacks``, the controller's last resort) in total and runs with any;
* recoveries (episodes of flying the shifted last good plan after a refused
  step) in total and per run;
* wrong-branch steps (SolverStatus WRONG_BRANCH: a dummy input or bound
  multiplier off the interior branch) and every other refused-step status;
* unconverged steps (SolverStatus UNCONVERGED: ||F|| above the controller's
  ``unconverged_residual`` for ``unconverged_steps`` taken steps in a row; each
  starts a recovery);
* collisions, split into runs whose collision happened with no brake in the
  run and runs that also braked (a collision while the solver had failed is
  not the method's).

Targets: 0 brakes and 0 wrong-branch steps, at most one recovery per 10 runs,
0 CCMPC collisions. Writes benchmarks/results/fallbacks.json (``--json``) with
the commit, the CPU model, the cores and the command line (:mod:`provenance`).

    python benchmarks/fallbacks.py --seeds 50 --out runs/fallbacks
"""

from __future__ import annotations

import argparse
import json
import time
from collections import Counter
from pathlib import Path

from ccmpc.analysis.run_records import record_key
from ccmpc.files import atomic_write_json
from ccmpc.sweep.grid import build_grid
from ccmpc.sweep.runner import run_sweep
from provenance import default_out, describe, provenance, shown

SCENARIOS = ("paper-dynamic-obstacles", "paper-formation-change", "circle-swap-6")
METHODS = ("ccmpc", "deterministic")
REFUSED = ("NONFINITE_RESIDUAL", "DIVERGED", "NONFINITE_SOLUTION", "SOLUTION_TOO_LARGE")


def summarise(records: list[dict]) -> dict:
    """Totals of one (scenario, method) group of runs.jsonl records."""
    metrics = [r["metrics"] for r in records]
    status: Counter[str] = Counter()
    for m in metrics:
        status.update(m.get("solver_status", {}))
    brakes = [m["fallbacks"] for m in metrics]
    recoveries = [m.get("recoveries", 0) for m in metrics]
    collided = [m for m in metrics if m["collisions"] > 0]
    return {
        "runs": len(metrics),
        "brakes": int(sum(brakes)),
        "runs_with_brakes": sum(1 for b in brakes if b),
        "recoveries": int(sum(recoveries)),
        "recoveries_per_run": sum(recoveries) / max(len(metrics), 1),
        "wrong_branch_steps": int(status.get("WRONG_BRANCH", 0)),
        "refused_steps": {k: int(status.get(k, 0)) for k in REFUSED},
        "step_limited_steps": int(status.get("STEP_LIMITED", 0)),
        "residual_growth_steps": int(status.get("RESIDUAL_GROWTH", 0)),
        "unconverged_steps": int(status.get("UNCONVERGED", 0)),
        "steps": int(sum(status.values())),
        "collision_runs_nominal": sum(1 for m in collided if m["fallbacks"] == 0),
        "collision_runs_with_brakes": sum(1 for m in collided if m["fallbacks"] > 0),
        # UAV-steps in contact by what commanded the UAV (a record without the key adds 0)
        "collision_steps_during": {
            mode: sum((m.get("collision_steps_during") or {}).get(mode, 0) for m in metrics)
            for mode in ("nominal", "recovery", "brake")
        },
        "collision_seeds": sorted(r["seed"] for r in records if r["metrics"]["collisions"] > 0),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=50)
    parser.add_argument("--first-seed", type=int, default=1)
    parser.add_argument("--scenarios", default=",".join(SCENARIOS))
    parser.add_argument("--methods", default=",".join(METHODS))
    parser.add_argument("--duration", type=float, default=None, help="s (default: scenario's)")
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--out", default="runs/fallbacks")
    parser.add_argument("--json", type=Path, default=default_out("fallbacks"))
    args = parser.parse_args()
    origin = provenance()
    print(describe(origin), flush=True)
    methods = args.methods.split(",")
    rows = []
    for scenario in args.scenarios.split(","):
        specs = build_grid(scenario, methods, [], args.seeds, args.first_seed, args.duration)
        folder = Path(args.out) / scenario
        start = time.monotonic()
        report = run_sweep(specs, folder, workers=args.workers)
        wall = time.monotonic() - start
        keys = {s.key for s in specs}
        with open(folder / "runs.jsonl") as handle:
            records = [json.loads(line) for line in handle if line.strip()]
        records = [r for r in records if record_key(r) in keys]
        for method in methods:
            group = [r for r in records if r["method"] == method]
            rows.append({"scenario": scenario, "method": method, **summarise(group)})
        print(f"{scenario}: {report.ran} runs in {wall:.0f} s ({report.already_done} resumed)")
    header = (
        "| scenario | method | runs | brakes (runs) | recoveries (/run) | wrong branch | "
        "refused steps | unconverged | collisions nominal / with brakes |"
    )
    print(header)
    print("|" + "---|" * 9)
    for r in rows:
        refused = sum(r["refused_steps"].values())
        print(
            f"| {r['scenario']} | {r['method']} | {r['runs']} | {r['brakes']} "
            f"({r['runs_with_brakes']}) | {r['recoveries']} ({r['recoveries_per_run']:.2f}) | "
            f"{r['wrong_branch_steps']} | {refused} | {r['unconverged_steps']} | "
            f"{r['collision_runs_nominal']} / "
            f"{r['collision_runs_with_brakes']} |"
        )
    atomic_write_json(args.json, {"benchmark": "fallbacks", "provenance": origin,
                                  "seeds": args.seeds, "first_seed": args.first_seed,
                                  "rows": rows})  # fmt: skip
    print(f"wrote {shown(args.json)}")


if __name__ == "__main__":
    main()
