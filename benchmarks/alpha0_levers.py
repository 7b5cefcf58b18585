"""Single shooting on AutoGenU's fixed-horizon cart-pole: settings and run-time levers.

Usage::

    python benchmarks/alpha0_levers.py [--levers KEY,KEY] [--guesses 8] [--duration 10]
        [--out benchmarks/results/alpha0_levers.json] [--append] [--show [--markdown]]

The problem is ``vs_autogenu``'s single-shooting cart-pole with AutoGenU's main.cpp
settings: T_f = 2 s, alpha = 0 (fixed horizon), N = 100, kmax = 10, zeta = 1000,
T_s = 1 ms, 10 s from rest. Each lever changes one thing (a CGMRES keyword, the
horizon's grid, or what the loop does between updates) on top of CGMRES's defaults
(bound safeguards on) and is flown from the initial input guesses
u = 0.01 + k 1e-9 N, k = 0 .. guesses - 1, in both of ``vs_autogenu``'s plants
(Euler with the previous update's input, as main.cpp; Runge-Kutta-Gill with this
update's input, as the notebook). A run holds when the pole stays within 0.05 rad
of upright over 5-10 s and |u| within 0.5 % of the 15 N bound, no step refused.

Run-time levers (between updates, in this script's loop):

* ``init_refine``: Newton-GMRES (:meth:`CGMRES.refine`) on the full horizon right
  after the zero-horizon initialisation, ``iterations`` at ``kmax``, tol 1e-10.
* ``trigger``: when ||F|| at an update exceeds ``factor`` times the median ||F|| of
  the last 50 updates, ``refine`` at that instant (``iterations`` at ``kmax``)
  before the input is applied.
* ``grow_kmax``: when ||F|| at an update exceeds ``threshold``, the next update
  runs GMRES with ``kmax`` iterations instead of 10 (a larger Krylov space only
  while the residual is large).

Reports per lever and plant: the runs held, the largest bound excess over all
runs (%), the largest |theta - pi| over 5-10 s of each run, and the time of the
controller per sampling period (update plus any refinement; median and largest
over all runs, ms). Writes JSON, each lever's result with the commit, the CPU model,
the cores and the command line that measured it (:mod:`provenance`); ``--append``
re-measures the levers named and keeps the others' results.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from ccmpc.errors import SolverError
from ccmpc.files import atomic_write_json
from ccmpc.ocp import CGMRES
from provenance import default_out, describe, provenance, shown
from vs_autogenu import autogenu_cartpole, rk_gill_step

#: a run holds: |theta - pi| over 5-10 s (rad) and |u| over the 15 N bound (fraction)
POLE_TOLERANCE = 0.05
BOUND_TOLERANCE = 0.005
U_MAX = 15.0
#: the guesses: u = GUESS + k GUESS_STEP (N)
GUESS = 0.01
GUESS_STEP = 1e-9
#: updates whose median ||F|| the run-time triggers compare with
MEDIAN_WINDOW = 50
PLANT_NAMES = ("euler", "rk-gill")


@dataclass(frozen=True)
class Lever:
    """One configuration: CGMRES keywords on top of AutoGenU's main.cpp settings and
    the defaults, the horizon's grid, and what the loop does between updates."""

    key: str
    label: str
    solver: Mapping[str, object] = field(default_factory=dict)
    steps: int = 100
    init_refine: tuple[int, int] | None = None  # (iterations, kmax) after initialize
    trigger: tuple[float, int, int] | None = None  # (factor, iterations, kmax): refine
    grow_kmax: tuple[float, int] | None = None  # (threshold, kmax) of the next update
    bounds: str = "dummy"  # the input bound: AutoGenU's dummy input, or "fb" rows
    fb_epsilon: float = 0.01  # the FB rows' smoothing (bounds "fb")


def _levers() -> list[Lever]:
    faithful = {
        "min_dummy": 0.0, "fraction_to_boundary": 0.0, "project_inputs": False,
        "refuse_wrong_branch": False,
    }  # fmt: skip
    out = [Lever("default", "defaults (kmax 10, zeta 1000, N 100)")]
    out += [Lever("faithful", "AutoGenU's update rule (AUTOGENU_SINGLE_SHOOTING)", faithful)]
    out += [Lever(f"kmax{k}", f"kmax {k}", {"kmax": k}) for k in (20, 40)]
    out += [Lever(f"zeta{z:g}", f"zeta {z:g}", {"zeta": z}) for z in (100.0, 250.0, 500.0)]
    out += [Lever(f"N{n}", f"N {n} over 2 s", steps=n) for n in (50, 200)]
    out += [Lever("fd1e-6", "fd_epsilon 1e-6", {"fd_epsilon": 1e-6})]
    out += [Lever("condensed", "condense_bounds on", {"condense_bounds": True})]
    out += [Lever(f"min_dummy{m:g}", f"min_dummy {m:g}", {"min_dummy": m}) for m in (1e-2, 1e-1)]
    out += [Lever("ftb0.9", "fraction_to_boundary 0.9", {"fraction_to_boundary": 0.9})]
    out += [Lever("isl1", "input_step_limit 1 N", {"input_step_limit": 1.0})]
    out += [Lever(f"reg{r:g}", f"regularization {r:g}", {"regularization": r}) for r in (0.1, 1.0)]
    out += [Lever("cold", "warm_start off", {"warm_start": False})]
    out += [Lever("init_refine", "refine after initialize (30 at kmax 50)", init_refine=(30, 50))]
    out += [
        Lever(f"trigger{f:g}", f"refine 3 at kmax 20 when ||F|| > {f:g} x median",
              trigger=(f, 3, 20))
        for f in (10.0, 3.0)
    ]  # fmt: skip
    out += [
        Lever(f"grow{k}_{f:g}", f"kmax {k} after an update with ||F|| > {f:g}", grow_kmax=(f, k))
        for k, f in ((20, 1e-2), (20, 3e-3), (40, 1e-2))
    ]
    out += [Lever("zeta250_kmax15", "zeta 250, kmax 15", {"zeta": 250.0, "kmax": 15})]
    out += [Lever("trigger3_k40", "refine 3 at kmax 40 when ||F|| > 3 x median",
                  trigger=(3.0, 3, 40))]  # fmt: skip
    out += [Lever("trigger2", "refine 3 at kmax 20 when ||F|| > 2 x median",
                  trigger=(2.0, 3, 20))]  # fmt: skip
    out += [Lever("zeta250_trigger3", "zeta 250, refine 3 at kmax 20 when ||F|| > 3 x median",
                  {"zeta": 250.0}, trigger=(3.0, 3, 20))]  # fmt: skip
    out += [
        Lever(f"fb{e:g}", f"bound as two FB rows, fb_epsilon {e:g}", bounds="fb", fb_epsilon=e)
        for e in (0.01, 0.001, 0.1)
    ]
    return out


LEVERS = {lever.key: lever for lever in _levers()}


def build_solver(lever: Lever, cache_dir: str | None) -> CGMRES:
    """AutoGenU's main.cpp settings with the lever's keywords on top."""
    ocp, _, _ = autogenu_cartpole(lever.bounds, lever.fb_epsilon)
    keywords: dict = {"zeta": 1000.0, "kmax": 10, **lever.solver}
    return CGMRES(ocp, horizon=2.0, steps=lever.steps, sampling_time=1e-3, alpha=0.0,
                  shooting="single", cache_dir=cache_dir, **keywords)  # fmt: skip


class _Controller:
    """The solver with the lever's run-time rule: ``control(t, x)`` is the input."""

    def __init__(self, solver: CGMRES, lever: Lever) -> None:
        self.solver = solver
        self.lever = lever
        self.recent: deque[float] = deque(maxlen=MEDIAN_WINDOW)
        self.interventions = 0
        self._next_kmax: int | None = None

    def start(self, x: np.ndarray, guess: float) -> np.ndarray:
        s = self.solver
        s.initialize(0.0, x, tol=1e-6, max_iter=50, u_guess=[guess])
        if self.lever.init_refine is not None:
            iterations, kmax = self.lever.init_refine
            s.refine(0.0, x, iterations=iterations, kmax=kmax, tol=1e-10)
        return np.array(s.inputs[0])

    def _grown(self, residual: float, factor: float) -> bool:
        return len(self.recent) >= 10 and residual > factor * statistics.median(self.recent)

    def control(self, t: float, x: np.ndarray) -> np.ndarray:
        s, lever = self.solver, self.lever
        if self._next_kmax is not None:
            u = _update_with_kmax(s, t, x, self._next_kmax)
            self._next_kmax = None
        else:
            u = s.update(t, x)
        residual = s.residual_norm
        if lever.trigger is not None and self._grown(residual, lever.trigger[0]):
            _, iterations, kmax = lever.trigger
            s.refine(t, x, iterations=iterations, kmax=kmax, tol=1e-10)
            u = np.array(s.inputs[0])
            self.interventions += 1
        if lever.grow_kmax is not None and residual > lever.grow_kmax[0]:
            self._next_kmax = lever.grow_kmax[1]
            self.interventions += 1
        self.recent.append(residual)
        return u


def _update_with_kmax(solver: CGMRES, t: float, x: np.ndarray, kmax: int) -> np.ndarray:
    """One :meth:`CGMRES.update` whose GMRES runs ``kmax`` iterations (the kernel's
    per-step override, reached through the solver's step internals)."""
    t, x, p = solver._step_arguments("update", t, x, ())
    k = solver._core._kmax_for(kmax)
    status = solver._advance(t, x, p, solver.sampling_time, solver.zeta, False, k)
    solver._record(t, status)
    return solver._u0.copy()


def fly(controller: _Controller, plant: str, guess: float, duration: float) -> dict:
    """One closed loop from rest; the pole error over 5-10 s, the bound excess, the
    controller's time per sampling period."""
    comp = controller.solver.compiled
    x = np.zeros(4)
    u = controller.start(x, guess)
    steps = math.floor(duration / 1e-3 + 1e-9)
    ms = np.empty(steps)
    largest_u, late, refused, done = 0.0, 0.0, None, 0
    for k in range(steps):
        t = k * 1e-3
        if plant == "euler":  # main.cpp: the previous update's input drives the step
            largest_u = max(largest_u, abs(u[0]))
            x1 = x + 1e-3 * comp.dynamics(t, x, u, ())
        start = time.perf_counter()
        try:
            u = controller.control(t, x)
        except SolverError as exc:
            refused = f"{t:.3f} s: {exc.info.status.name if exc.info else exc}"
            break
        ms[k] = (time.perf_counter() - start) * 1e3
        if plant != "euler":  # the notebook: this update's input, held over one step
            largest_u = max(largest_u, abs(u[0]))
            held = u.copy()
            x1 = rk_gill_step(lambda s, y, held=held: comp.dynamics(s, y, held, ()), t, x, 1e-3)
        x = x1
        done = k + 1
        if t >= 5.0:
            late = max(late, abs(x[1] - math.pi))
    excess = max(0.0, largest_u / U_MAX - 1.0)
    return {
        "guess_N": guess,
        "pole_error_5_10_s": late if refused is None else math.inf,
        "bound_excess": excess,
        "refused": refused,
        "interventions": controller.interventions,
        "update_ms": ms[:done],
        "final_state": x.tolist(),
    }


def measure(lever: Lever, guesses: int, duration: float, cache_dir: str | None) -> dict:
    """The lever over every guess in both plants (one solver, re-initialised per run)."""
    solver = build_solver(lever, cache_dir)
    fly(_Controller(solver, lever), "euler", GUESS, 0.05)  # warm-up (JIT, caches)
    out = {"lever": lever.key, "label": lever.label, "solver": dict(lever.solver),
           "steps": lever.steps, "init_refine": lever.init_refine, "trigger": lever.trigger,
           "grow_kmax": lever.grow_kmax, "bounds": lever.bounds, "fb_epsilon": lever.fb_epsilon,
           "plants": {}}  # fmt: skip
    for plant in PLANT_NAMES:
        runs = [
            fly(_Controller(solver, lever), plant, GUESS + k * GUESS_STEP, duration)
            for k in range(guesses)
        ]
        ms = np.concatenate([r.pop("update_ms") for r in runs])
        held = [
            r["refused"] is None
            and r["pole_error_5_10_s"] <= POLE_TOLERANCE
            and r["bound_excess"] <= BOUND_TOLERANCE
            for r in runs
        ]
        out["plants"][plant] = {
            "held": int(sum(held)),
            "runs": guesses,
            "worst_bound_excess_percent": 100.0 * max(r["bound_excess"] for r in runs),
            "median_ms": float(np.median(ms)) if ms.size else math.nan,
            "mean_ms": float(np.mean(ms)) if ms.size else math.nan,
            "max_ms": float(np.max(ms)) if ms.size else math.nan,
            "interventions_per_run": statistics.mean(r["interventions"] for r in runs),
            "runs_detail": runs,
        }
    return out


def _print_header() -> None:
    print(f"{'lever':<17}{'plant':<8}{'held':<6}{'over %':>7}{'med ms':>9}{'max ms':>9}"
          f"{'extra':>8}  |theta - pi| over 5-10 s per guess (rad)")  # fmt: skip


def _pole_errors(plant_result: dict) -> list[float]:
    """|theta - pi| over 5-10 s per guess (rad; inf where a step was refused)."""
    return plant_result.get("pole_error_5_10_s_per_guess") or [
        d["pole_error_5_10_s"] for d in plant_result["runs_detail"]
    ]


def markdown_row(result: dict) -> str:
    """One row of the table in docs/explanation/solver.md."""
    e, r = (result["plants"][p] for p in PLANT_NAMES)
    poles = [sum(x <= POLE_TOLERANCE for x in _pole_errors(q)) for q in (e, r)]
    excess = max(e["worst_bound_excess_percent"], r["worst_bound_excess_percent"])
    label = result["label"].replace("|", "\\|")  # a table cell
    return (
        f"| {label} | {e['held']}/{e['runs']} | {r['held']}/{r['runs']} "
        f"| {poles[0]} / {poles[1]} | {excess:.2f} | {e['median_ms']:.3f} / {r['median_ms']:.3f} "
        f"| {_extra(result, e)} / {_extra(result, r)} |"
    )


def _extra(result: dict, plant_result: dict) -> str:
    """Refinements or grown updates per run ("-" for a lever without them)."""
    if result["trigger"] is None and result["grow_kmax"] is None:
        return "-"
    count = plant_result.get("interventions_per_run")
    return "?" if count is None else f"{count:.0f}"


def print_row(result: dict) -> None:
    for plant in PLANT_NAMES:
        r = result["plants"][plant]
        poles = " ".join(f"{p:.2g}" for p in _pole_errors(r))
        print(
            f"{result['lever']:<17}{plant:<8}{r['held']:>2}/{r['runs']:<3}"
            f"{r['worst_bound_excess_percent']:>9.2f}{r['median_ms']:>9.3f}{r['max_ms']:>9.2f}"
            f"{r.get('interventions_per_run', math.nan):>8.0f}"
            f"  {poles}",
            flush=True,
        )


def _kept_results(path: Path, keys: list[str]) -> list[dict]:
    """The results in ``path`` of the levers not in ``keys`` (none if there is no file)."""
    try:
        previous = json.loads(path.read_text())["results"]
    except (OSError, ValueError, KeyError):
        return []
    return [r for r in previous if r["lever"] not in keys]


def _write(path: Path, results: list[dict]) -> None:
    """The results in the order of :data:`LEVERS`, each with its lever's label."""
    order = {key: i for i, key in enumerate(LEVERS)}
    results = sorted(results, key=lambda r: order.get(r["lever"], len(order)))
    legend = {r["lever"]: r["label"] for r in results}
    atomic_write_json(path, {"benchmark": "alpha0_levers", "levers": legend, "results": results})


def _show(results: list[dict], markdown: bool) -> None:
    if not markdown:
        _print_header()
        for result in results:
            print_row(result)
        return
    print("| lever | held, Euler | held, RK-Gill | pole held, bound aside (Euler / RK-Gill) "
          "| worst bound excess [%] | median ms (Euler / RK-Gill) "
          "| interventions per run (Euler / RK-Gill) |")  # fmt: skip
    print("|---|---|---|---|---|---|---|")
    for result in results:
        print(markdown_row(result))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--levers", default=",".join(LEVERS), help="comma-separated keys")
    parser.add_argument("--guesses", type=int, default=8)
    parser.add_argument("--duration", type=float, default=10.0, help="s")
    parser.add_argument("--cache-dir", default=None, help="generated-code cache")
    parser.add_argument("--out", type=Path, default=default_out("alpha0_levers"))
    parser.add_argument(
        "--append", action="store_true",
        help="keep the results of the other levers already in --out (each has its provenance)",
    )  # fmt: skip
    parser.add_argument(
        "--show", action="store_true", help="print the table of --out and measure nothing"
    )
    parser.add_argument("--markdown", action="store_true", help="with --show: as Markdown")
    args = parser.parse_args()
    if args.show:
        _show(json.loads(args.out.read_text())["results"], args.markdown)
        return
    keys = [k for k in args.levers.split(",") if k]
    unknown = [k for k in keys if k not in LEVERS]
    if unknown:
        parser.error(f"unknown levers {unknown}; known: {', '.join(LEVERS)}")
    origin = provenance()
    print(describe(origin), flush=True)
    _print_header()
    kept = _kept_results(args.out, keys) if args.append else []
    results = []
    for key in keys:  # the file is rewritten after every lever (a long run)
        result = measure(LEVERS[key], args.guesses, args.duration, args.cache_dir)
        results.append({**result, "provenance": origin})
        print_row(result)
        _write(args.out, kept + results)
    print(f"wrote {shown(args.out)}")


if __name__ == "__main__":
    main()
