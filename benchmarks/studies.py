"""Studies of the paper scenario: noise sensitivity and two formulations that trap it.

Usage::

    python benchmarks/studies.py [--seeds 10] [--jobs 2] [--out benchmarks/results/studies.json]

Each study runs the paper's dynamic-obstacle scenario with one setting changed
(everything else as shipped) over the same seeds, and reports per setting the
mean chance margin at the first and last stage, the smallest clearance, the
collisions, the fallbacks and the mean orbital length. Studies:

* ``obstacle_noise``: the obstacle tracker's acceleration noise (how
  unpredictable obstacles are taken to be), 0.03 / 0.1 / 0.3 m/s^2/sqrt(s);
* ``uav_noise``: the UAV process noise, 0.005 / 0.01 / 0.02 m/s^2 per step;
* ``delta``: the collision-probability threshold, 1e-4 / 3e-3 / 3e-2;
* ``traps``: the raw 1/g^2 barrier, and the literal kinked penalty with l1 = 100
  (the paper's forms; the controller's defaults are the relaxed barrier and the
  softplus penalty).

The report records the commit, the CPU model, the cores and the command line
(:mod:`provenance`).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from ccmpc.files import atomic_write_json
from provenance import default_out, describe, provenance, shown

STUDIES = {
    "obstacle_noise": [("noise", "obstacle_acceleration_std", v) for v in (0.03, 0.1, 0.3)],
    "uav_noise": [("noise", "process_acceleration_std", v) for v in (0.005, 0.01, 0.02)],
    "delta": [("controller", "delta", v) for v in (1e-4, 3e-3, 3e-2)],
    "traps": [
        ("controller", "barrier_form", "raw"),
        ("controller", "penalty_form+weight", ("literal", 100.0)),
    ],
}


def _one(task):
    section, key, value, method, seed = task
    from ccmpc.scenarios import resolve_scenario
    from ccmpc.sim.run import run_metrics
    from ccmpc.sim.simulate import simulate

    sc = resolve_scenario("paper-dynamic-obstacles")
    if key == "penalty_form+weight":
        form, weight = value
        sc = sc.replace(
            controller=dataclasses.replace(sc.controller, penalty_form=form, penalty_weight=weight)
        )
    elif section == "noise":
        sc = sc.replace(noise=dataclasses.replace(sc.noise, **{key: value}))
    else:
        sc = sc.replace(controller=dataclasses.replace(sc.controller, **{key: value}))
    return run_metrics(simulate(sc, method=method, seed=seed))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--only", nargs="*", default=list(STUDIES))
    parser.add_argument("--out", type=Path, default=default_out("studies"))
    args = parser.parse_args()
    origin = provenance()
    print(describe(origin), flush=True)
    tasks = []
    for study in args.only:
        for section, key, value in STUDIES[study]:
            for seed in range(1, args.seeds + 1):
                tasks.append((study, section, key, value, "ccmpc", seed))
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        results = list(pool.map(_one, [t[1:] for t in tasks]))
    rows = {}
    for task, m in zip(tasks, results, strict=True):
        label = (task[0], task[2], json.dumps(task[3]))
        rows.setdefault(label, []).append(m)
    report = []
    print(
        f"{'study':<15}{'setting':<42}{'margin 1st':>11}{'last':>7}{'min clr':>9}"
        f"{'coll':>6}{'fb':>6}{'length':>8}"
    )
    for (study, key, value), ms in rows.items():
        row = {
            "study": study,
            "key": key,
            "value": json.loads(value),
            "runs": len(ms),
            "chance_margin_first_m": float(
                np.mean([m["chance_margin_m"]["first_stage"] for m in ms])
            ),
            "chance_margin_last_m": float(
                np.mean([m["chance_margin_m"]["last_stage"] for m in ms])
            ),
            "min_clearance_m": float(min(u["min_clearance_m"] for m in ms for u in m["uavs"])),
            "collisions": int(sum(m["collisions"] for m in ms)),
            "fallbacks": int(sum(m["fallbacks"] for m in ms)),
            "orbital_length_m": float(
                np.mean([u["orbital_length_m"] for m in ms for u in m["uavs"]])
            ),
        }
        report.append(row)
        print(
            f"{study:<15}{key + ' = ' + value:<42}{row['chance_margin_first_m']:>11.3f}"
            f"{row['chance_margin_last_m']:>7.3f}{row['min_clearance_m']:>9.3f}"
            f"{row['collisions']:>6}{row['fallbacks']:>6}{row['orbital_length_m']:>8.2f}"
        )
    atomic_write_json(
        args.out,
        {"benchmark": "studies", "provenance": origin, "seeds": args.seeds, "rows": report},
    )
    print(f"wrote {shown(args.out)}")


if __name__ == "__main__":
    main()
