"""AutoGenU's notebook cart-pole against its targets: bound, hold, residual.

Usage::

    python benchmarks/cartpole_notebook.py [--out benchmarks/results/cartpole_notebook.json]

The problem is AutoGenU's cart-pole as its notebook generates it (the
``l * theta**2`` term in the dynamics; ``vs_autogenu.autogenu_cartpole``),
flown from rest at theta = 0 with the settings of the target: T = 2 s, N = 100,
alpha = 0, zeta = 1000, Ts = 1 ms, 10 s, the plant a Runge-Kutta-Gill step of
the same dynamics with the input held over Ts. Rows: single shooting with
kmax = 10 and multiple shooting with kmax = 5, each with the input projection
on (the default) and off (``project_inputs=False``, the construction as
AutoGenU has it). Then single shooting, kmax = 10, with the bound imposed by two
Fischer-Burmeister rows instead of the dummy input (``bound_method="fb"``) at
fb_eps 0.01 (AutoGenU's value), 0.001 and 0.1, projection on (an input outside
its bound is clipped onto it) and off.

Reports per row: the largest |u| over the run against the 15 N bound (in %),
the largest |theta - pi| over 5-10 s (rad), ||F|| over 5-10 s (median and
largest), the smallest dummy input and bound multiplier, and where a step was
refused. Targets: |u| within 0.1 % of the bound and the pole within 0.05 rad
over 5-10 s (single shooting); ||F|| after the swing-up <= 1e-2 (multiple
shooting). Writes JSON with the commit, the CPU model, the cores and the
command line (:mod:`provenance`).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from ccmpc.errors import SolverError
from ccmpc.files import atomic_write_json
from ccmpc.ocp import CGMRES
from provenance import default_out, describe, provenance, shown
from vs_autogenu import autogenu_cartpole, rk_gill_step

#: the target: |u| within 0.1 % of the 15 N bound, the pole within 0.05 rad over 5-10 s
BOUND_TOLERANCE = 0.001
POLE_TOLERANCE = 0.05
FB_EPSILONS = (0.01, 0.001, 0.1)


def run(
    shooting: str,
    kmax: int,
    project_inputs: bool,
    duration: float = 10.0,
    bound_method: str = "dummy",
    fb_epsilon: float = 0.01,
) -> dict:
    ocp, _, init = autogenu_cartpole(bound_method, fb_epsilon)
    ts = 1e-3
    solver = CGMRES(ocp, horizon=2.0, steps=100, sampling_time=ts, zeta=1000.0, kmax=kmax,
                    alpha=0.0, shooting=shooting, project_inputs=project_inputs)  # fmt: skip
    comp = solver.compiled
    x = np.zeros(4)
    solver.initialize(0.0, x, tol=1e-6, max_iter=50, **init)
    u = np.array(solver.inputs[0])
    steps = math.floor(duration / ts + 1e-9)
    us, thetas, residuals, min_v, min_mu = [], [], [], [], []
    refused = None
    for k in range(steps):
        t = k * ts
        try:
            u = solver.update(t, x)
        except SolverError as exc:
            refused = {"t_s": t, "message": str(exc)}
            break
        info = solver.last_step
        us.append(float(u[0]))
        thetas.append(float(x[1]))
        residuals.append(info.residual)
        min_v.append(info.min_dummy)
        min_mu.append(info.min_multiplier)
        held = u.copy()
        x = rk_gill_step(lambda s, y, held=held: comp.dynamics(s, y, held, ()), t, x, ts)
    t = np.arange(len(us)) * ts
    late = t >= 5.0
    theta = np.array(thetas)
    res = np.array(residuals)
    return {
        "shooting": shooting,
        "kmax": kmax,
        "bounds": "dummy" if bound_method == "dummy" else f"fb eps {fb_epsilon:g}",
        "project_inputs": project_inputs,
        "steps_run": len(us),
        "refused": refused,
        "max_abs_u": float(np.max(np.abs(us))),
        "bound_excess_percent": float(max(0.0, np.max(np.abs(us)) / 15.0 - 1.0) * 100),
        "max_pole_error_5_10_s": float(np.max(np.abs(theta[late] - np.pi)))
        if late.any()
        else math.nan,
        "residual_5_10_s_median": float(np.median(res[late])) if late.any() else math.nan,
        "residual_5_10_s_max": float(np.max(res[late])) if late.any() else math.nan,
        "min_dummy": float(np.min(min_v)) if bound_method == "dummy" else None,
        "min_multiplier": float(np.min(min_mu)) if bound_method == "dummy" else None,
        "held": bool(
            late.any()
            and np.max(np.abs(theta[late] - np.pi)) <= POLE_TOLERANCE
            and max(0.0, np.max(np.abs(us)) / 15.0 - 1.0) <= BOUND_TOLERANCE
        ),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=default_out("cartpole_notebook"))
    args = parser.parse_args()
    origin = provenance()
    print(describe(origin), flush=True)
    rows = [
        run(shooting, kmax, project)
        for shooting, kmax in (("single", 10), ("multiple", 5))
        for project in (True, False)
    ]
    # the bound as two FB rows (bound_method="fb"), AutoGenU's fb_eps 0.01 first, then
    # a decade either side: the swing-up is path-sensitive, so one setting proves little
    rows += [
        run("single", 10, project, bound_method="fb", fb_epsilon=eps)
        for eps in FB_EPSILONS
        for project in (True, False)
    ]
    print(
        f"{'shooting':<10}{'kmax':>5}{'bounds':>14}{'project':>9}{'max |u| N':>11}{'over %':>8}"
        f"{'|th-pi| 5-10s':>15}{'||F|| med':>11}{'||F|| max':>11}{'min v':>10}{'min mu':>10}"
        f"{'both met':>10}  refused"
    )
    for r in rows:
        refused = "-" if r["refused"] is None else f"at {r['refused']['t_s']:.3f} s"
        dummy = "".join(
            f"{'-':>10}" if r[k] is None else f"{r[k]:>10.2e}"
            for k in ("min_dummy", "min_multiplier")
        )
        print(
            f"{r['shooting']:<10}{r['kmax']:>5}{r['bounds']:>14}{r['project_inputs']!s:>9}"
            f"{r['max_abs_u']:>11.3f}{r['bound_excess_percent']:>8.3f}"
            f"{r['max_pole_error_5_10_s']:>15.4f}{r['residual_5_10_s_median']:>11.2e}"
            f"{r['residual_5_10_s_max']:>11.2e}{dummy}{'yes' if r['held'] else 'no':>10}  {refused}"
        )
    atomic_write_json(
        args.out, {"benchmark": "cartpole_notebook", "provenance": origin, "rows": rows}
    )
    print(f"wrote {shown(args.out)}")


if __name__ == "__main__":
    main()
