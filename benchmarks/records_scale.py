"""Size of a run's files and its peak memory against the team's size: the encounter
records grow with the UAVs times their OCP's slots, not with the pairs.

    python benchmarks/records_scale.py [--sizes 20 100] [--duration 5] [--steps 25]
        [--src DIR] [--other-src DIR] [--out FILE]

Each size runs once (seed 1, no timing) in a fresh process, with ``PYTHONPATH`` set to
the tree's src folder (this repository's, or ``--src``; and ``--other-src`` for a
comparison), and writes the run's files as ``ccmpc run`` does, after a 0.1 s run in
another process that fills the code cache (so that the peak memory is the run's, not a
compilation's). 20 is ``swarm-20``; a larger size is ``swarm-20``'s grid widened to that
many UAVs 1 m apart with six moving obstacles (``benchmarks/scale.py``'s team); both on
``--steps`` stages over the same horizon (0: the scenario's own). Printed
and written to ``benchmarks/results/records_scale.json``: per tree and size, the size
of trajectory.npz (MB), of its record arrays (MB), the records kept and the peak
resident memory of the process (MB, ``ru_maxrss``).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
from pathlib import Path

from provenance import REPOSITORY, default_out, describe, provenance, recorded_path

#: simulated time (s) of the run that fills the code cache before each measured run
WARM_UP_S = 0.1
#: the arrays of the records, compact and dense, whose bytes are summed
RECORD_ARRAYS = ("chance_g", "violation_probability", "in_violating_halfspace", "clearance")


def child(size: int, duration: float, steps: int | None) -> dict:
    """One run in this process; its file sizes and peak memory."""
    import numpy as np

    from ccmpc.sim.run import write_run
    from ccmpc.sim.simulate import simulate

    sys.path.insert(0, str(Path(__file__).parent))
    from scale import team

    scenario = team(size, True, steps)
    result = simulate(scenario, seed=1, duration=duration, record_timing=False)
    with tempfile.TemporaryDirectory() as folder:
        metrics = write_run(result, Path(folder))
        path = Path(folder) / "trajectory.npz"
        with np.load(path) as data:
            names = [k for k in data.files if k.removeprefix("record_") in RECORD_ARRAYS]
            record_bytes = sum(data[k].nbytes for k in names)
            kept = data["record_step"].size if "record_step" in data.files else None
        return {
            "uavs": size,
            "steps": scenario.controller.steps,
            "npz_mb": path.stat().st_size / 1e6,
            "record_arrays_mb": record_bytes / 1e6,
            "records_kept": kept,
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3,
            "collisions": metrics["collisions"],
        }


def measure(src: Path, size: int, duration: float, steps: int | None) -> dict:
    """One measured run in a fresh process, after a short one that fills the code
    cache (the peak memory of a compilation is not the records')."""
    env = dict(os.environ, PYTHONPATH=str(src))
    for seconds in (WARM_UP_S, duration):
        args = [sys.executable, __file__, "--child", str(size), "--duration", str(seconds)]
        if steps is not None:
            args += ["--steps", str(steps)]
        done = subprocess.run(args, env=env, capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def table(rows: list[dict]) -> str:
    lines = [
        f"{'tree':<6}{'uavs':>5}{'steps':>6}{'npz MB':>9}{'records MB':>12}"
        f"{'kept':>10}{'peak RSS MB':>13}"
    ]
    for r in rows:
        kept = "dense" if r["records_kept"] is None else str(r["records_kept"])
        lines.append(
            f"{r['tree']:<6}{r['uavs']:>5}{r['steps']:>6}{r['npz_mb']:>9.1f}"
            f"{r['record_arrays_mb']:>12.1f}{kept:>10}{r['peak_rss_mb']:>13.0f}"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[20, 100])
    parser.add_argument("--duration", type=float, default=5.0, help="simulated s")
    parser.add_argument("--steps", type=int, default=25, help="OCP stages (0: the scenario's)")
    parser.add_argument("--src", type=Path, default=REPOSITORY / "src")
    parser.add_argument("--other-src", type=Path, default=None)
    parser.add_argument("--out", type=Path, default=default_out("records_scale"))
    parser.add_argument("--child", type=int, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child is not None:
        print(json.dumps(child(args.child, args.duration, args.steps or None)))
        return 0
    trees = {"this": args.src} | ({"other": args.other_src} if args.other_src else {})
    rows = []
    for name, src in trees.items():
        for size in args.sizes:
            rows.append({"tree": name, **measure(src, size, args.duration, args.steps)})
            print(table(rows[-1:]).splitlines()[-1], flush=True)
    record = provenance(argv)
    print(table(rows))
    print(describe(record))
    record |= {
        "src": recorded_path(args.src, "--src"),
        "other_src": recorded_path(args.other_src, "--other-src"),
        "duration_s": args.duration,
        "rows": rows,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(record, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
