"""Cold compile time of the generated C/GMRES code: what a first run waits for.

Usage::

    python benchmarks/compile_time.py [--rounds 2] [--other-src OTHER_TREE/src]
                                      [--cases lq-ss,cartpole-ms,...]
                                      [--out benchmarks/results/compile_time.json]

Each case runs in a fresh Python process with an empty code cache of its own
(``CCMPC_CACHE_DIR`` a new temporary folder, ``NUMBA_CACHE_DIR`` unset), so
it measures SymPy's code generation plus numba's first build of everything
the case calls, as a new user's first run does. Cases:

* ``lq-ss`` / ``lq-ms``: the two-state LQ oscillator of the tests, one
  initialisation and one update, single / multiple shooting (the template's own
  cost: the kernels are tiny);
* ``cartpole-ss`` / ``hexacopter-ms``: the examples with their settings, one
  initialisation and one update;
* ``paper-ccmpc``: ``ccmpc run paper-dynamic-obstacles --duration 0.2``
  (the formation CCMPC OCP, the plant and the compiled simulation step).

Reported per case: the process's wall time (median over the rounds) and, with
``--other-src``, the same case run with that source tree first on
``PYTHONPATH`` (for example a ``git worktree`` of another commit), interleaved
with this tree's runs in the same rounds, and the ratio this / other. A
machine's speed can drift by up to 2x within minutes and machines differ, so
only same-run ratios compare. Writes JSON with the commit of both trees, the
CPU model, the cores and the command line (:mod:`provenance`).
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ccmpc.files import atomic_write_json
from provenance import default_out, describe, provenance, recorded_path, shown, tree_commit

_SOLVER_CASE = """
import numpy as np
{problem}
solver.initialize(0.0, x0)
solver.update(0.0, x0)
"""

_PROBLEMS = {
    "lq": (
        "import sympy as sp\n"
        "from ccmpc.ocp import CGMRES, OCP\n"
        "x = sp.symbols('x0 x1'); u = sp.symbols('u0')\n"
        "ocp = OCP(list(x), [u], [], [x[1], -x[0] - 0.2 * x[1] + u],\n"
        "          (x[0]**2 + 0.5 * x[1]**2 + 0.1 * u**2) / 2, x[0]**2 + x[1]**2 / 2,\n"
        "          name='compile_time_lq')\n"
        "solver = CGMRES(ocp, horizon=1.0, steps=20, sampling_time=0.001, zeta=1000.0,\n"
        "                kmax=10, shooting='{shooting}')\n"
        "x0 = np.array([1.0, 0.0])\n"
    ),
    "example": (
        "from ccmpc.examples import solver_for, {name}\n"
        "solver = solver_for({name}.problem(), {name}.SETTINGS, shooting='{shooting}')\n"
        "x0 = np.zeros(solver.compiled.n_x)\n"
    ),
}


def _solver_case(problem: str, shooting: str, name: str = "") -> str:
    text = _PROBLEMS[problem].format(shooting=shooting, name=name)
    return _SOLVER_CASE.format(problem=text)


CASES = {
    "lq-ss": ("python", _solver_case("lq", "single")),
    "lq-ms": ("python", _solver_case("lq", "multiple")),
    "cartpole-ss": ("python", _solver_case("example", "single", "cartpole")),
    "hexacopter-ms": ("python", _solver_case("example", "multiple", "hexacopter")),
    "paper-ccmpc": ("cli", "run paper-dynamic-obstacles --duration 0.2 --no-timing --out {out}"),
}


def run_case(case: str, src: str | None) -> float:
    """Wall seconds of one cold run of ``case`` (fresh process, empty cache)."""
    kind, body = CASES[case]
    scratch = Path(tempfile.mkdtemp(prefix="ccmpc-compile-time-"))
    env = dict(os.environ)
    env.pop("NUMBA_CACHE_DIR", None)
    env["CCMPC_CACHE_DIR"] = str(scratch / "cache")
    if src is not None:
        env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
    if kind == "python":
        command = [sys.executable, "-c", body]
    else:
        argv = body.format(out=scratch / "run").split()
        command = [sys.executable, "-c", "import sys; from ccmpc.cli import main; "
                   f"sys.exit(main({argv!r}))"]  # fmt: skip
    try:
        start = time.perf_counter()
        done = subprocess.run(command, env=env, capture_output=True, text=True, check=False)
        wall = time.perf_counter() - start
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    if done.returncode != 0:
        tail = (done.stderr or done.stdout).strip().splitlines()[-1:]
        raise SystemExit(f"compile_time: case {case} failed: {tail}")
    return wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--cases", default=",".join(CASES))
    parser.add_argument("--other-src", default=None,
                        help="a source tree (its src folder) to run side by side")  # fmt: skip
    parser.add_argument("--out", type=Path, default=default_out("compile_time"))
    args = parser.parse_args()
    cases = [c.strip() for c in args.cases.split(",") if c.strip()]
    unknown = [c for c in cases if c not in CASES]
    if unknown:
        parser.exit(2, f"compile_time: unknown case(s) {unknown}; known: {list(CASES)}\n")
    if args.rounds < 1:
        parser.exit(2, "compile_time: --rounds must be >= 1\n")
    if args.other_src is not None and not (Path(args.other_src) / "ccmpc").is_dir():
        parser.exit(2, f"compile_time: --other-src {args.other_src} has no ccmpc package\n")
    origin = provenance()
    print(describe(origin), flush=True)

    walls: dict[str, dict[str, list[float]]] = {c: {"this": [], "other": []} for c in cases}
    for _ in range(args.rounds):
        for case in cases:
            walls[case]["this"].append(run_case(case, None))
            if args.other_src is not None:
                walls[case]["other"].append(run_case(case, args.other_src))

    rows = []
    print(f"{'case':<15} {'this [s]':>9} {'other [s]':>10} {'this/other':>11}")
    for case in cases:
        this = statistics.median(walls[case]["this"])
        other = statistics.median(walls[case]["other"]) if walls[case]["other"] else None
        ratio = this / other if other else None
        rows.append({"case": case, "this_s": this, "other_s": other, "ratio": ratio,
                     "runs": walls[case]})  # fmt: skip
        other_text = f"{other:10.1f}" if other else f"{'-':>10}"
        ratio_text = f"{ratio:11.2f}" if ratio else f"{'-':>11}"
        print(f"{case:<15} {this:9.1f} {other_text} {ratio_text}")
    atomic_write_json(
        args.out,
        {
            "benchmark": "compile_time",
            "provenance": origin,
            "rounds": args.rounds,
            "other_src": recorded_path(args.other_src, "--other-src"),
            "other_commit": tree_commit(args.other_src) if args.other_src else None,
            "machine": platform.machine(),
            "cpu_count": os.cpu_count(),
            "rows": rows,
        },
    )
    print(f"wrote {shown(args.out)}")


if __name__ == "__main__":
    main()
