"""Construction time of a solver or controller, cold and warm, and its first updates.

Usage::

    python benchmarks/construction_time.py [--rounds 3] [--cases lq,cartpole,formation]
                                           [--out benchmarks/results/construction_time.json]

Every kernel a solver or the formation controller calls is compiled when it is
built, so construction carries the whole compile and the first update costs what
any update costs. Each measurement runs in a fresh Python process (nothing
compiled in memory):

* cold: with empty code folders (``CCMPC_CACHE_DIR`` and ``NUMBA_CACHE_DIR`` new
  temporary folders), so SymPy writes the kernels and numba compiles all of them,
  ccmpc's own kernels too: a new user's first run;
* warm: the next process on the folders the cold one filled (the generated
  modules and numba's machine code are loaded, nothing is compiled).

Cases:

* ``lq``: the two-state LQ oscillator, single shooting (``CGMRES(...)`` then
  ``initialize``; 20 stages, kmax 5);
* ``cartpole``: the cart-pole swing-up example with its settings
  (:func:`ccmpc.examples.solver_for`, single shooting, input bound by a dummy
  input);
* ``formation``: UAV 0's controller of the built-in scenario
  ``paper-dynamic-obstacles`` (:func:`ccmpc.controller_for`); its first
  ``command`` initializes the solver, refines the plan and takes the first step.

Reported per case and cache state (median over the rounds): construction plus
initialize (s), the first and the second update (ms), and the process's import
time of ccmpc (s). The time spent in SymPy and numba depends on the machine's
load: on a shared machine the cold figures vary by up to 2x between rounds.
Writes JSON with the commit, the CPU model, the cores and the command line
(:mod:`provenance`).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from ccmpc.files import atomic_write_json
from provenance import default_out, describe, provenance, shown

_HEAD = """
import json, time
start = time.perf_counter()
import numpy as np
import ccmpc
imported = time.perf_counter()
"""

_SOLVER_TAIL = """
built = time.perf_counter()
solver.initialize(0.0, x0)
initialized = time.perf_counter()
solver.update(0.001, x0)
first = time.perf_counter()
solver.update(0.002, x0)
second = time.perf_counter()
"""

_CASES = {
    "lq": """
import sympy as sp
from ccmpc.ocp import CGMRES, OCP
x = sp.symbols("x0 x1"); u = sp.symbols("u0")
X, U = sp.Matrix(x), sp.Matrix([u])
f = sp.Matrix([[0.0, 1.0], [-1.0, -0.5]]) * X + sp.Matrix([0.0, 1.0]) * U
L = ((X.T * sp.diag(1.0, 0.5) * X)[0] + 0.1 * u**2) / 2
ocp = OCP(x, [u], [], f, L, (X.T * sp.diag(2.0, 1.0) * X)[0] / 2, name="construction_lq")
solver = CGMRES(ocp, horizon=1.0, steps=20, sampling_time=0.01, zeta=100.0, kmax=5)
x0 = np.array([1.0, 0.0])
"""
    + _SOLVER_TAIL,
    "cartpole": """
from ccmpc.examples import cartpole, solver_for
solver = solver_for(cartpole.problem(), cartpole.SETTINGS)
x0 = np.zeros(solver.compiled.n_x)
"""
    + _SOLVER_TAIL,
    "formation": """
scenario = ccmpc.builtin_scenario("paper-dynamic-obstacles")
controller = ccmpc.controller_for(scenario, 0)
built = time.perf_counter()
# the estimators' set-up is not counted
estimate = ccmpc.filter_for(scenario, 0).estimate()
bodies = [ccmpc.tracker_for(scenario, k).prediction(0.5) for k in range(len(scenario.obstacles))]
bodies += [ccmpc.filter_for(scenario, j).prediction(0.1) for j in range(1, len(scenario.uavs))]
reference = ccmpc.reference_for(scenario, 0)
r0, r1 = reference(0.0), reference(0.05)
t0 = time.perf_counter()
controller.command(0.0, estimate, r0, bodies)
first = time.perf_counter()
controller.command(0.05, estimate, r1, bodies)
second = time.perf_counter()
""",
}


def _script(case: str) -> str:
    body = _CASES[case]
    if case == "formation":
        timing = (
            "first_ms = 1e3 * (first - t0); second_ms = 1e3 * (second - first)\n"
            "construction = built - imported\n"
        )
    else:
        timing = (
            "first_ms = 1e3 * (first - initialized); second_ms = 1e3 * (second - first)\n"
            "construction = initialized - imported\n"
        )
    return (
        _HEAD
        + body
        + timing
        + 'print(json.dumps({"import_s": imported - start, "construction_s": construction,'
        + ' "first_update_ms": first_ms, "second_update_ms": second_ms}))\n'
    )


def run_case(case: str, folder: Path) -> dict:
    """One process of ``case`` on the code folders under ``folder``; its timings."""
    env = dict(os.environ)
    env["CCMPC_CACHE_DIR"] = str(folder / "ccmpc")
    env["NUMBA_CACHE_DIR"] = str(folder / "numba")
    done = subprocess.run(
        [sys.executable, "-c", _script(case)], env=env, capture_output=True, text=True, check=False
    )
    if done.returncode != 0:
        tail = (done.stderr or done.stdout).strip().splitlines()[-1:]
        raise SystemExit(f"construction_time: case {case} failed: {tail}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--cases", default=",".join(_CASES))
    parser.add_argument("--out", type=Path, default=default_out("construction_time"))
    args = parser.parse_args()
    cases = [c.strip() for c in args.cases.split(",") if c.strip()]
    unknown = [c for c in cases if c not in _CASES]
    if unknown:
        parser.exit(2, f"construction_time: unknown case(s) {unknown}; known: {list(_CASES)}\n")
    if args.rounds < 1:
        parser.exit(2, "construction_time: --rounds must be >= 1\n")
    origin = provenance()
    print(describe(origin), flush=True)

    runs: dict[str, dict[str, list[dict]]] = {c: {"cold": [], "warm": []} for c in cases}
    for _ in range(args.rounds):
        for case in cases:
            folder = Path(tempfile.mkdtemp(prefix="ccmpc-construction-"))
            try:
                runs[case]["cold"].append(run_case(case, folder))
                runs[case]["warm"].append(run_case(case, folder))
            finally:
                shutil.rmtree(folder, ignore_errors=True)

    keys = ("construction_s", "first_update_ms", "second_update_ms", "import_s")
    rows = []
    print(
        f"{'case':<10} {'cache':<5} {'construction [s]':>17} {'first update [ms]':>18} "
        f"{'second update [ms]':>19} {'import [s]':>11}"
    )
    for case in cases:
        for state in ("cold", "warm"):
            median = {k: statistics.median(r[k] for r in runs[case][state]) for k in keys}
            rows.append({"case": case, "cache": state, **median, "runs": runs[case][state]})
            print(
                f"{case:<10} {state:<5} {median['construction_s']:17.2f} "
                f"{median['first_update_ms']:18.2f} {median['second_update_ms']:19.3f} "
                f"{median['import_s']:11.2f}"
            )
    atomic_write_json(
        args.out,
        {
            "benchmark": "construction_time",
            "provenance": origin,
            "rounds": args.rounds,
            "units": {
                "construction_s": "s, construction plus initialize (formation: controller_for)",
                "first_update_ms": "ms, the first update after initialize (formation: the "
                "first command, with the solver's initialize and refinement)",
                "second_update_ms": "ms, the next update",
                "import_s": "s, import ccmpc in the fresh process",
            },
            "rows": rows,
        },
    )
    print(f"wrote {shown(args.out)}")


if __name__ == "__main__":
    main()
