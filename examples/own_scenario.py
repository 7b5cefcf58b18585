"""Your own scenario: a TOML file through ``ccmpc check``, ``run``, ``compare`` and
``summarize``.

The tutorial ``docs/tutorials/your-own-scenario.md`` walks through this file.

The scenario is ``examples/my_scenario.toml`` (or ``--scenario FILE``): three UAVs
abreast fly north while a sphere crosses from the east and a tilted ellipsoid drifts
in from the north-west. The script runs the four commands a user types, prints each
command line and what it printed, and stops at the first that fails:

1. ``ccmpc check`` on the file, and on a copy with a misspelt key (to show the
   message; that one is expected to fail with exit status 2);
2. ``ccmpc run`` with CCMPC, seed 1: ``trajectory.png``, ``trajectory.npz``,
   ``metrics.json``;
3. ``ccmpc compare`` of CCMPC and deterministic MPC on the same seeds: Table 1 of
   this scenario (``table.md``, ``table.json``) and the paired differences;
4. ``ccmpc summarize`` of that folder: ``statistics.md`` and its JSON files.

Usage::

    python examples/own_scenario.py                    # 30 s runs, compare on 4 seeds
    python examples/own_scenario.py --quick            # 3 s runs, 2 seeds
    python examples/own_scenario.py --scenario mine.toml --runs 10 --jobs 2

Writes into ``--out`` (default ``runs/own-scenario``): ``run/``, ``compare/``.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def shown(path: Path) -> Path:
    """The path relative to the working folder when it is below it (shorter output)."""
    try:
        return path.resolve().relative_to(Path.cwd())
    except ValueError:
        return path


def ccmpc_command() -> list[str]:
    """The ``ccmpc`` console script of this Python (its environment's ``bin/``)."""
    beside = Path(sys.executable).with_name("ccmpc")
    found = str(beside) if beside.is_file() else shutil.which("ccmpc")
    if found is None:
        raise SystemExit("error: the ccmpc command is not installed (pip install -e .)")
    return [found]


def run(args: list[str], expect: int = 0) -> str:
    """Run ``ccmpc ARGS``, print the command line and its output; exit if its status
    is not ``expect``."""
    print(f"$ ccmpc {' '.join(args)}", flush=True)
    t0 = time.perf_counter()
    done = subprocess.run(ccmpc_command() + args, capture_output=True, text=True, check=False)
    text = (done.stdout + done.stderr).rstrip()
    if text:
        print(text)
    print(f"[exit status {done.returncode}, {time.perf_counter() - t0:.1f} s]\n", flush=True)
    if done.returncode != expect:
        raise SystemExit(f"error: ccmpc {args[0]} exited with {done.returncode}")
    return text


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description="A scenario of your own through the ccmpc CLI.")
    p.add_argument("--scenario", default=str(HERE / "my_scenario.toml"), help="scenario TOML")
    p.add_argument("--runs", type=int, default=4, help="seeds per method in compare")
    p.add_argument("--jobs", type=int, default=2, help="worker processes of compare")
    p.add_argument("--duration", type=float, default=None, help="s per run (default: the file's)")
    p.add_argument("--quick", action="store_true", help="3 s runs, 2 seeds, 1 job")
    p.add_argument("--out", default="runs/own-scenario", help="output folder")
    args = p.parse_args(argv)
    if args.quick:
        args.runs, args.jobs = 2, 1
        args.duration = 3.0 if args.duration is None else args.duration
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    scenario = shown(Path(args.scenario))
    duration = [] if args.duration is None else ["--duration", f"{args.duration:g}"]

    # 1. check: the file, then a copy with a typo (what a mistake looks like)
    run(["check", str(scenario)])
    typo = out / "typo.toml"
    typo.write_text(scenario.read_text().replace("velocity_std", "velocity_sd", 1))
    run(["check", str(typo)], expect=2)

    # 2. one run with CCMPC
    run(["run", str(scenario), "--method", "ccmpc", "--seed", "1", "--out", str(out / "run"),
         *duration])  # fmt: skip

    # 3. both methods on the same seeds (rerunning the same line resumes)
    compare = out / "compare"
    run(["compare", str(scenario), "--runs", str(args.runs), "--jobs", str(args.jobs),
         "--out", str(compare), *duration])  # fmt: skip

    # 4. the statistics of that folder
    run(["summarize", str(compare)])
    print(f"files: {out / 'run'}, {compare}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
