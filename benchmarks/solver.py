"""C/GMRES solver benchmark: time per update, cold compile and cached start.

Usage::

    python benchmarks/solver.py [--out benchmarks/results/solver.json] [--quick]

For each problem (cart-pole N=100 kmax=10, hexacopter N=50 kmax=5, the
11-state 4-input UAV tracking problem N=100 kmax=10) two fresh processes run
with an empty, private code cache:

1. *cold*: generate the code with SymPy, compile it with numba, reach the
   first update (seconds from interpreter start);
2. *cached*: a second process that finds the generated module and numba's
   machine code on disk; the time from interpreter start to the first update,
   then a closed-loop run (RK4 plant) timing every ``CGMRES.update`` call.

A second table runs the kmax study: the same closed loop for several kmax,
reporting whether the continuation survived and its largest residual. It
shows that kmax is a tuning value, not "larger is better".

Targets: cart-pole <= 0.22 ms, hexacopter <= 0.19 ms, UAV-sized <= 0.5 ms
median per update (the first two about twice what AutoGenU's g++ -O3 code
takes for these problems with multiple shooting; ``benchmarks/vs_autogenu.py``
times both side by side), and a cached start reaching its first update in
< 2 s. The report records the commit, the CPU model, the cores and the command
line (:mod:`provenance`; imported only by the parent process, so that the
children's start-up times are the package's own).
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

START = time.perf_counter()

TARGET_MS = {"cartpole": 0.22, "hexacopter": 0.19, "uav_tracking": 0.5}


def _problem(name: str):
    """(compiled-problem factory, settings, x0, params, u_guess, duration)."""
    import numpy as np

    from ccmpc.examples import cartpole, hexacopter, uav_tracking

    if name == "cartpole":
        s = cartpole.SETTINGS
        return cartpole.problem, s, np.zeros(4), (), [s.u_guess], s.duration
    if name == "hexacopter":
        s = hexacopter.SETTINGS
        hover = hexacopter.HexacopterParameters().hover_thrust
        return hexacopter.problem, s, np.zeros(12), (), [hover] * 6, s.duration
    if name == "uav_tracking":
        s = uav_tracking.SETTINGS
        return uav_tracking.problem, s, np.zeros(11), [1.0, -1.0, 0.5], None, 30.0
    raise SystemExit(f"unknown problem {name}")


def _solver(name: str, kmax: int | None = None, alpha: float | None = None):
    from ccmpc.ocp import CGMRES

    factory, s, x0, params, guess, duration = _problem(name)
    solver = CGMRES(
        factory(),
        horizon=s.horizon,
        steps=s.steps,
        sampling_time=s.sampling_time,
        zeta=s.zeta,
        kmax=kmax if kmax is not None else s.kmax,
        alpha=alpha if alpha is not None else s.alpha,
    )
    return solver, x0, params, guess, duration


def child(name: str, mode: str) -> dict:
    """Run inside a fresh interpreter; returns the measurements as a dict."""
    import numpy as np

    solver, x0, params, guess, duration = _solver(name)
    solver.initialize(0.0, x0, params, u_guess=guess)
    solver.update(0.0, x0, params)
    first_update_s = time.perf_counter() - START
    out = {
        "problem": name,
        "mode": mode,
        "first_update_s": first_update_s,
        "generated": solver.compiled.generated,
    }
    if mode == "cached":
        from ccmpc.ocp.closed_loop import simulate

        result = simulate(solver, x0, duration, params=params, u_guess=guess)
        ms = result.update_time * 1e3
        out.update(
            updates=int(ms.size),
            median_ms=float(np.median(ms)),
            p99_ms=float(np.percentile(ms, 99)),
            max_residual=float(result.residual.max()),
            steps=solver.steps,
            kmax=solver.kmax,
        )
    return out


def kmax_study(name: str, kmaxes: list[int], alpha: float | None) -> list[dict]:
    import numpy as np

    from ccmpc.errors import SolverError
    from ccmpc.ocp.closed_loop import simulate

    rows = []
    for k in kmaxes:
        solver, x0, params, guess, duration = _solver(name, kmax=k, alpha=alpha)
        try:
            r = simulate(solver, x0, duration, params=params, u_guess=guess)
            rows.append(
                {
                    "problem": name,
                    "alpha": solver.alpha,
                    "kmax": k,
                    "survived": True,
                    "max_residual": float(np.max(r.residual)),
                    "failed_at_s": None,
                }
            )
        except SolverError as exc:
            text = str(exc)
            t_fail = float(text.split("t = ")[1].split(" s")[0])
            rows.append(
                {
                    "problem": name,
                    "alpha": solver.alpha,
                    "kmax": k,
                    "survived": False,
                    "max_residual": None,
                    "failed_at_s": t_fail,
                }
            )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--out", type=Path, default=None, help="default: benchmarks/results/solver.json"
    )
    parser.add_argument("--quick", action="store_true", help="skip the kmax study")
    parser.add_argument("--child", nargs=2, metavar=("PROBLEM", "MODE"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(child(*args.child)))
        return
    from provenance import default_out, describe, provenance, shown

    origin = provenance()
    print(describe(origin), flush=True)

    rows = []
    for name in ("cartpole", "hexacopter", "uav_tracking"):
        with tempfile.TemporaryDirectory(prefix="ccmpc-bench-") as cache:
            env = dict(os.environ, CCMPC_CACHE_DIR=cache)
            res = {}
            for mode in ("cold", "cached"):
                proc = subprocess.run(
                    [sys.executable, __file__, "--child", name, mode],
                    env=env,
                    capture_output=True,
                    text=True,
                    check=True,
                )
                res[mode] = json.loads(proc.stdout.strip().splitlines()[-1])
            cached = res["cached"]
            rows.append(
                {
                    "problem": name,
                    "N": cached["steps"],
                    "kmax": cached["kmax"],
                    "updates": cached["updates"],
                    "median_ms": cached["median_ms"],
                    "p99_ms": cached["p99_ms"],
                    "target_ms": TARGET_MS[name],
                    "meets_target": cached["median_ms"] <= TARGET_MS[name],
                    "cold_start_s": res["cold"]["first_update_s"],
                    "cached_start_s": cached["first_update_s"],
                    "cached_start_meets_2s": cached["first_update_s"] < 2.0,
                    "max_residual": cached["max_residual"],
                    "cold_generated": res["cold"]["generated"],
                    "cached_generated": cached["generated"],
                }
            )

    header = (
        f"{'problem':<13}{'N':>5}{'kmax':>5}{'median ms':>11}{'p99 ms':>9}"
        f"{'target':>8}{'cold s':>8}{'cached s':>10}{'max ||F||':>11}"
    )
    print(header)
    print("-" * len(header))
    for r in rows:
        print(
            f"{r['problem']:<13}{r['N']:>5}{r['kmax']:>5}{r['median_ms']:>11.3f}"
            f"{r['p99_ms']:>9.3f}{r['target_ms']:>8.2f}{r['cold_start_s']:>8.2f}"
            f"{r['cached_start_s']:>10.2f}{r['max_residual']:>11.3g}"
        )

    study = []
    if not args.quick:
        study += kmax_study("cartpole", [5, 10, 20, 40], alpha=1.0)
        study += kmax_study("cartpole", [5, 10, 20, 40], alpha=0.0)
        study += kmax_study("uav_tracking", [5, 10, 20, 40], alpha=1.0)
        print("\nkmax study (closed loop, same settings otherwise)")
        print(f"{'problem':<13}{'alpha':>6}{'kmax':>6}  outcome")
        for r in study:
            outcome = (
                f"survived, max ||F|| = {r['max_residual']:.3g}"
                if r["survived"]
                else f"SolverError at t = {r['failed_at_s']:.2f} s"
            )
            print(f"{r['problem']:<13}{r['alpha']:>6.1f}{r['kmax']:>6}  {outcome}")

    import numba
    import numpy as np

    report = {
        "benchmark": "solver",
        "provenance": origin,
        "machine": {
            "python": platform.python_version(),
            "platform": platform.platform(),
            "cpus": os.cpu_count(),
            "numba": numba.__version__,
            "numpy": np.__version__,
        },
        "results": rows,
        "kmax_study": study,
    }
    out = args.out or default_out("solver")
    from ccmpc.files import atomic_write_json

    atomic_write_json(out, report)
    print(f"\nwrote {shown(out)}")


if __name__ == "__main__":
    main()
