"""Where uncertainty matters: risk-performance frontiers, the speed-aware method on fast
obstacles, and the risk relaxation on the raw-reading cells.

The experiment ``risk`` of ``benchmarks/experiments.py``, three parts, each a set of
resumable ``ccmpc sweep`` folders under ``OUT/risk/``:

* ``frontier/SCENARIO/METHOD/``: each method swept over the one setting that trades
  risk for performance, on the same seeds: CCMPC over delta, deterministic MPC over
  d_safe, ``deterministic-matched`` over delta (its margin is CCMPC's constraint on
  fixed covariances, so delta scales it: by kappa(delta) / kappa(0.003) against the
  default), and on ``fast-obstacles`` the speed-aware method over delta. Scenarios:
  the paper's, ``heterogeneous-obstacles``, ``fast-obstacles`` and ``circle-swap-6``;
* the default points of ``fast-obstacles`` (CCMPC and the speed-aware method at
  delta = 0.003, deterministic MPC at d_safe = 0.3 m) run to FAST_SEEDS seeds: the
  speed-aware target;
* ``graceful/METHOD/``: CCMPC and the speed-aware method on ``fast-obstacles`` with
  the risk relaxation and the softer barrier knee (GRACEFUL), FAST_SEEDS seeds, paired
  against the default points;
* ``raw/PART/``: the claim grid's raw-reading cells (the paper scenario, 28 s,
  formation offsets scaled by 1.0, 0.6 and 0.4, measurement noise 0.2, the raw
  readings as the estimate) on RAW_SEEDS seeds, CCMPC with the risk relaxation
  (``controller.delta_ceiling`` = RAW_CEILING) with the barrier's knee
  ``controller.barrier_g_min`` at 0.1 (the default) and at 0.3, CCMPC without the
  relaxation at the knee 0.3, and deterministic MPC at its defaults.

Per point the page gives collisions per encounter over the runs whose solver did not
fail (Wilson 95 %), the runs whose solver failed apart (braked, or a contact while
recovering or braking), and the team's RMS, path length and convergence, paired on
the seeds against the scenario's CCMPC default (mean [95 % t]). The frontier figure
draws RMS against collisions per encounter. The verdict per scenario is computed by
one rule (:func:`dominated_points`), so that it says no more than the intervals do.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from ccmpc.analysis.metrics import RunMetrics
from ccmpc.analysis.paired import METRICS, metric_value, paired_difference
from ccmpc.analysis.rates import solver_failed
from ccmpc.analysis.stats import wilson_interval

#: scenario -> the --duration of its runs (None: the scenario's own)
SCENARIOS = {
    "paper-dynamic-obstacles": "28",  # the claim grid's: both encounters and convergence
    "heterogeneous-obstacles": None,
    "fast-obstacles": None,
    "circle-swap-6": None,
}
#: method -> (the swept key, its values, the default value)
FRONTIER = {
    "ccmpc": ("controller.delta", (0.0001, 0.001, 0.003, 0.01, 0.1), 0.003),
    "deterministic": ("controller.d_safe", (0.05, 0.15, 0.3, 0.5), 0.3),
    "deterministic-matched": ("controller.delta", (0.0001, 0.003, 0.1), 0.003),
}
SPEED_AWARE = {"ccmpc-speed-aware": ("controller.delta", (0.0001, 0.003, 0.1), 0.003)}
#: seeds per frontier point, in passes (a stopped study keeps every point)
FRONTIER_PASSES = (5, 10)
FAST_SEEDS = 50
RAW_SEEDS = 40
RAW_CEILING = 0.25
RAW_SETS = (
    "formation.offset_scale=1.0,0.6,0.4",
    "noise.position_std+noise.velocity_std=0.2",
    "sensing.estimate=raw",
)
#: the barrier's knee on the raw cells: the default, and a softer one (its quadratic
#: continuation below g_min has a 81 times smaller curvature at 0.3 than at 0.1)
RAW_KNEES = (0.1, 0.3)
_KNEES = "controller.barrier_g_min=" + ",".join(f"{g:g}" for g in RAW_KNEES)
#: the raw cells' sweeps: (folder, method, settings); ``ccmpc-unrelaxed`` separates the
#: softer knee's effect from the relaxation's
RAW_PARTS = (
    ("ccmpc", "ccmpc", (f"controller.delta_ceiling={RAW_CEILING}", _KNEES)),
    ("ccmpc-unrelaxed", "ccmpc", ("controller.barrier_g_min=0.3",)),
    ("deterministic", "deterministic", ("controller.barrier_g_min=0.1",)),
)
#: the graceful settings (the relaxation and the softer knee) on the fast obstacles at
#: the default delta, FAST_SEEDS seeds; deterministic MPC gets the softer knee too (the
#: relaxation applies to chance constraints only), so that the knee is compared fairly
GRACEFUL = (f"controller.delta_ceiling={RAW_CEILING}", "controller.barrier_g_min=0.3")
GRACEFUL_METHODS = ("ccmpc", "ccmpc-speed-aware", "deterministic")
_SPECS = {s.name: s for s in METRICS}


def methods_of(scenario: str) -> dict[str, tuple[str, tuple[float, ...], float]]:
    """The frontier's methods on ``scenario`` (the speed-aware one on fast obstacles)."""
    return {**FRONTIER, **(SPEED_AWARE if scenario == "fast-obstacles" else {})}


Sweep = Callable[[str, str, int, list[str], str | None, Path], dict]


def run_study(sweep: Sweep, folder: Path, frontier_seeds: int | None = None) -> None:
    """Every sweep of the study into ``folder`` (``sweep(scenario, method, seeds, sets,
    duration, out)``, resumable): the targets' default points first, then the graceful
    settings on fast obstacles, the raw cells, and the frontiers in passes of
    FRONTIER_PASSES seeds."""
    fast = folder / "frontier" / "fast-obstacles"
    for method, (key, _, default) in methods_of("fast-obstacles").items():
        sweep("fast-obstacles", method, FAST_SEEDS, [f"{key}={default}"], None, fast / method)
    for method in GRACEFUL_METHODS:
        sweep("fast-obstacles", method, FAST_SEEDS, ["controller.delta=0.003", *GRACEFUL], None,
              folder / "graceful" / method)  # fmt: skip
    for part, method, sets in RAW_PARTS:
        sweep("paper-dynamic-obstacles", method, RAW_SEEDS, [*RAW_SETS, *sets], "28",
              folder / "raw" / part)  # fmt: skip
    passes = FRONTIER_PASSES if frontier_seeds is None else (frontier_seeds,)
    for seeds in passes:
        for scenario, duration in SCENARIOS.items():
            for method, (key, values, _) in methods_of(scenario).items():
                sets = [f"{key}=" + ",".join(f"{v:g}" for v in values)]
                sweep(scenario, method, seeds, sets, duration,
                      folder / "frontier" / scenario / method)  # fmt: skip


@dataclass(frozen=True)
class Run:
    seed: int
    params: dict
    metrics: RunMetrics


def load_runs(folder: Path) -> list[Run]:
    """The runs of one sweep folder (none if it has not run)."""
    path = folder / "runs.jsonl"
    runs = []
    for line in path.read_text().splitlines() if path.exists() else ():
        if line:
            r = json.loads(line)
            runs.append(Run(r["seed"], r["params"], RunMetrics.from_dict(r["metrics"])))
    return runs


@dataclass(frozen=True)
class Point:
    """One method at one value of its swept setting, over its seeds."""

    method: str
    key: str
    value: float
    runs: dict[int, RunMetrics]

    @property
    def label(self) -> str:
        return f"{self.method} {self.key.removeprefix('controller.')}={self.value:g}"

    def rate(self) -> tuple[int, int, float | None, tuple[float, float]]:
        """(encounters, collided, collisions per encounter, Wilson 95 %) over the runs
        whose solver did not fail."""
        ok = [m for m in self.runs.values() if not solver_failed(m) and m.encounters is not None]
        total = sum(m.encounters for m in ok)
        hit = sum(m.encounters_with_collision for m in ok)
        return total, hit, (hit / total if total else None), wilson_interval(hit, total)

    def failed(self) -> int:
        return sum(solver_failed(m) for m in self.runs.values())

    def failed_rate_text(self) -> str:
        """Collisions per encounter over the runs whose solver failed (reported apart)."""
        bad = [m for m in self.runs.values() if solver_failed(m) and m.encounters is not None]
        total = sum(m.encounters for m in bad)
        hit = sum(m.encounters_with_collision for m in bad)
        if not total:
            return "-"
        lo, hi = wilson_interval(hit, total)
        return f"{hit}/{total} = {hit / total:.3g} [{lo:.2g}, {hi:.2g}]"

    def mean(self, metric: str) -> float:
        values = [metric_value(m, _SPECS[metric], "team") for m in self.runs.values()
                  if not solver_failed(m)]  # fmt: skip
        values = [v for v in values if v is not None]
        return float(np.mean(values)) if values else math.nan


def points_of(folder: Path, method: str, key: str) -> list[Point]:
    """The frontier points of one method's sweep folder, by the swept value."""
    by_value: dict[float, dict[int, RunMetrics]] = {}
    for r in load_runs(folder):
        by_value.setdefault(float(r.params[key]), {})[r.seed] = r.metrics
    return [Point(method, key, v, runs) for v, runs in sorted(by_value.items())]


def paired(point: Point, reference: Point, metric: str, relative: bool = False):
    """point - reference of a team metric on the seeds where neither solver failed
    (relative: as a fraction of the reference's mean on those seeds)."""
    seeds = [
        s
        for s in sorted(set(point.runs) & set(reference.runs))
        if not solver_failed(point.runs[s]) and not solver_failed(reference.runs[s])
    ]
    spec = _SPECS[metric]
    mine = [metric_value(point.runs[s], spec, "team") for s in seeds]
    base = [metric_value(reference.runs[s], spec, "team") for s in seeds]
    if relative:
        scale = np.mean([b for b in base if b is not None]) if base else math.nan
        mine = [None if m is None else m / scale for m in mine]
        base = [None if b is None else b / scale for b in base]
    return paired_difference(mine, base, better=spec.better)


def _interval(d, percent: bool = False) -> str:
    if d.mean is None:
        return "-"
    f = 100.0 if percent else 1.0
    unit = " %" if percent else ""
    if d.ci95[0] is None:
        return f"{f * d.mean:+.3g}{unit} (one pair)"
    return f"{f * d.mean:+.3g} [{f * d.ci95[0]:+.2g}, {f * d.ci95[1]:+.2g}]{unit} (n={d.n})"


def _rate_text(point: Point) -> str:
    total, hit, rate, (lo, hi) = point.rate()
    if not total:
        return "no encounter"
    return f"{hit}/{total} = {rate:.3g} [{lo:.2g}, {hi:.2g}]"


# --- the verdict -------------------------------------------------------------------------


def dominates(a: Point, b: Point) -> bool:
    """``a`` dominates ``b``: no more solver failures, and either as safe (collisions per
    encounter no higher and, paired on the seeds, a smallest clearance not lower by an
    interval that excludes 0) with an RMS lower by a paired interval that excludes 0,
    or safer by Wilson intervals that do not overlap with an RMS not worse by its
    paired interval (its lower end at most 0). Where neither collided, the clearance is
    what tells their safety apart."""
    if a.failed() > b.failed():
        return False
    (_, _, rate_a, (_, hi_a)), (_, _, rate_b, (lo_b, _)) = a.rate(), b.rate()
    if rate_a is None or rate_b is None:
        return False
    d = paired(a, b, "rms_m")
    if d.mean is None or d.ci95[0] is None:
        return False
    clearance = paired(a, b, "min_clearance_m")
    less_clear = clearance.ci95[1] is not None and clearance.ci95[1] < 0
    if rate_a <= rate_b and not less_clear and d.ci95[1] < 0:
        return True
    return hi_a < lo_b and d.ci95[0] <= 0


def dominated_points(points: list[Point]) -> dict[str, list[str]]:
    """For every point dominated by a point of another method, the labels of those."""
    out: dict[str, list[str]] = {}
    for b in points:
        by = [a.label for a in points if a.method != b.method and dominates(a, b)]
        if by:
            out[b.label] = by
    return out


def verdict_lines(points: list[Point]) -> list[str]:
    """The rule's verdict for one scenario, in words."""
    dominated = dominated_points(points)
    methods = sorted({p.method for p in points}, key=list(methods_of("fast-obstacles")).index)
    lines = []
    for m in methods:
        mine = [p for p in points if p.method == m]
        beaten = [p.label for p in mine if p.label in dominated]
        lines.append(
            f"* `{m}`: {len(beaten)} of its {len(mine)} points dominated"
            + ("" if not beaten else " (" + "; ".join(
                f"{label} by {', '.join(dominated[label])}" for label in beaten) + ")")
            + "."
        )  # fmt: skip
    failing = [p.label for p in points if p.runs and p.failed() == len(p.runs)]
    if failing:
        lines.append("* Every run's solver failed (so no rate and no pairs) at: "
                     + ", ".join(failing) + ".")  # fmt: skip
    chance = [p for p in points if p.method.startswith("ccmpc")]
    wins = [b for b in points if not b.method.startswith("ccmpc")
            and any(dominates(a, b) for a in chance)]  # fmt: skip
    if not wins:
        lines.append("* No CCMPC point dominates any point of the deterministic methods here.")
    else:
        lines.append("* CCMPC points dominate: " + ", ".join(b.label for b in wins) + ".")
    return lines


# --- tables and figures --------------------------------------------------------------------


_HEADER = (
    "| point | runs | collisions per encounter [Wilson 95 %] | solver failed | "
    "RMS (m) | RMS - reference (m) | path length - reference | convergence (s) | "
    "convergence - reference (s) |"
)


def point_row(p: Point, reference: Point | None) -> str:
    rms, length, convergence = "-", "-", "-"
    if reference is not None and p is not reference:
        rms = _interval(paired(p, reference, "rms_m"))
        length = _interval(paired(p, reference, "orbital_length_m", relative=True), True)
        convergence = _interval(paired(p, reference, "convergence_time_s"))
    return (
        f"| {p.label} | {len(p.runs)} | {_rate_text(p)} | {p.failed()} | "
        f"{p.mean('rms_m'):.3f} | {rms} | {length} | {p.mean('convergence_time_s'):.1f} | "
        f"{convergence} |"
    )


def scenario_points(folder: Path, scenario: str) -> list[Point]:
    out = []
    for method, (key, _, _) in methods_of(scenario).items():
        out += points_of(folder / "frontier" / scenario / method, method, key)
    return out


def reference_of(points: list[Point]) -> Point | None:
    """The scenario's CCMPC default point (delta = 0.003)."""
    return next((p for p in points if p.method == "ccmpc" and p.value == 0.003), None)


def frontier_figure(scenario: str, points: list[Point], path: Path) -> None:
    """Two panels for one scenario, one line per method: RMS against collisions per
    encounter (the frontier), and RMS against the mean smallest clearance (what tells
    the points apart where nothing collided)."""
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.4), sharey=True)
    floor = 1e-4
    for method in methods_of(scenario):
        mine = [p for p in points if p.method == method]
        if not mine:
            continue
        rates = [p.rate() for p in mine]
        x = [max(r[2] or 0.0, floor) for r in rates]
        lo = [max(r[3][0], floor) for r in rates]
        hi = [max(r[3][1], floor) for r in rates]
        y = [p.mean("rms_m") for p in mine]
        err = [[xi - li for xi, li in zip(x, lo, strict=True)],
               [hi_ - xi for xi, hi_ in zip(x, hi, strict=True)]]  # fmt: skip
        line = left.errorbar(x, y, xerr=err, marker="o", capsize=2, label=method)
        clear = [p.mean("min_clearance_m") for p in mine]
        right.plot(clear, y, marker="o", color=line[0].get_color(), label=method)
        for p, xi, ci, yi in zip(mine, x, clear, y, strict=True):
            for ax, xv in ((left, xi), (right, ci)):
                ax.annotate(f"{p.value:g}", (xv, yi), textcoords="offset points",
                            xytext=(3, 3), fontsize=7)  # fmt: skip
    left.set_xscale("log")
    left.set_xlabel(f"collisions per encounter, solver ok (Wilson 95 %; 0 drawn at {floor:g})")
    left.set_ylabel("team RMS (m), runs without solver failure")
    right.set_xlabel("mean smallest clearance (m), runs without solver failure")
    for ax in (left, right):
        ax.grid(True, which="both", alpha=0.3)
    right.legend(fontsize=8)
    fig.suptitle(f"{scenario}: risk against tracking (labels: delta, or d_safe in m)",
                 fontsize=10)  # fmt: skip
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def frontier_lines(folder: Path, figure: Callable[[str], str], figures: Path) -> list[str]:
    lines = ["## Risk-performance frontiers", ""]
    for scenario in SCENARIOS:
        points = scenario_points(folder, scenario)
        if not points:
            continue
        name = f"risk_frontier_{scenario}.png"
        frontier_figure(scenario, points, figures / name)
        reference = reference_of(points)
        lines += [f"### `{scenario}`", "", f"![{scenario}: RMS against collisions per "
                  f"encounter]({figure(name)})", "", _HEADER, "|" + " --- |" * 9]  # fmt: skip
        lines += [point_row(p, reference) for p in points]
        lines += ["", "Verdict (the rule of the page's opening):", "", *verdict_lines(points), ""]
    return lines


# --- the targets ---------------------------------------------------------------------------


def fast_points(folder: Path) -> dict[str, Point]:
    """The default points of ``fast-obstacles`` (all their seeds), then the graceful
    variants (``NAME + graceful``)."""
    base = folder / "frontier" / "fast-obstacles"
    points = {}
    for method, (key, _, default) in methods_of("fast-obstacles").items():
        found = [p for p in points_of(base / method, method, key) if p.value == default]
        if found:
            points[method] = found[0]
    for method in GRACEFUL_METHODS:
        found = points_of(folder / "graceful" / method, method, "controller.delta")
        if found:
            points[f"{method} + graceful"] = found[0]
    return points


def fast_lines(folder: Path) -> list[str]:
    """The speed-aware target: the default points of ``fast-obstacles`` on all their seeds."""
    points = fast_points(folder)
    if "ccmpc" not in points:
        return []
    reference = points["ccmpc"]
    lines = ["## Fast obstacles: the speed-aware method", "",
             "`fast-obstacles`, the default point of each method (delta = 0.003, d_safe = "
             "0.3 m), paired on the seeds against CCMPC; `+ graceful`: with the risk "
             f"relaxation (`controller.delta_ceiling = {RAW_CEILING}`) and the softer "
             "barrier knee (`controller.barrier_g_min = 0.3`).", "",
             "| method | runs | encounters, solver ok "
             "| collisions per encounter, solver ok [Wilson 95 %] "
             "| solver failed (braked) | collisions per encounter, solver failed (apart) "
             "| runs without collision | path length - CCMPC | RMS - CCMPC (m) |",
             "|" + " --- |" * 9]  # fmt: skip
    for method, p in points.items():
        total, _, _, _ = p.rate()
        braked = sum(m.fallbacks > 0 for m in p.runs.values())
        clean = sum(m.collisions == 0 for m in p.runs.values())
        vs = p is not reference
        length = _interval(paired(p, reference, "orbital_length_m", True), True) if vs else "-"
        rms = _interval(paired(p, reference, "rms_m")) if vs else "-"
        lines.append(f"| `{method}` | {len(p.runs)} | {total} | {_rate_text(p)} | "
                     f"{p.failed()} ({braked}) | {p.failed_rate_text()} | {clean} | {length} "
                     f"| {rms} |")  # fmt: skip
    lines += ["", *_fast_target(points), ""]
    return lines


def _fast_target(points: dict[str, Point]) -> list[str]:
    out = []
    for name in ("ccmpc-speed-aware", "ccmpc-speed-aware + graceful"):
        aware = points.get(name)
        if aware is not None:
            out += _target_lines(name, aware, points)
    return out


def _target_lines(name: str, aware: Point, points: dict[str, Point]) -> list[str]:
    rate = aware.rate()[2]
    if rate is None:
        return [
            f"* `{name}`: no run without a solver failure ({aware.failed()} of "
            f"{len(aware.runs)} failed), so no rate of its own to compare: target not met"
        ]
    out = []
    for other in ("ccmpc", "deterministic"):
        theirs = points[other].rate()[2] if other in points else None
        if rate is None or theirs is None:
            continue
        if theirs == 0:
            ratio = "no collision in either" if rate == 0 else "inf"
        else:
            ratio = f"{rate / theirs:.2f}"
        met = rate <= 0.5 * theirs
        out.append(f"* collisions per encounter, `{name}` / `{other}`: {ratio} "
                   f"(target at most 0.5: {'met' if met else 'not met'})")  # fmt: skip
    d = paired(aware, points["ccmpc"], "orbital_length_m", relative=True)
    if d.mean is not None:
        met = d.ci95[0] is not None and max(abs(d.ci95[0]), abs(d.ci95[1])) <= 0.05
        verdict = "met, interval inside" if met else "not shown by the interval"
        out.append(f"* path length of `{name}` against CCMPC: {_interval(d, True)} "
                   f"(target within 5 %: {verdict})")  # fmt: skip
    return out


def raw_lines(folder: Path) -> list[str]:
    """The risk relaxation and the barrier's knee on the claim grid's raw-reading cells."""
    runs = {part: load_runs(folder / "raw" / part) for part, _, _ in RAW_PARTS}
    if not any(runs.values()):
        return []
    lines = ["## Raw readings: the risk relaxation and the barrier's knee", "",
             f"The claim grid's raw-reading cells at noise 0.2, {RAW_SEEDS} seeds. `ccmpc`: "
             f"with the risk relaxation (`controller.delta_ceiling = {RAW_CEILING}`); "
             "`ccmpc-unrelaxed`: without it; g_min: `controller.barrier_g_min`.", "",
             "| offset scale | method | runs | braked runs [Wilson 95 %] | runs with contact "
             "under nominal control | collisions per encounter, solver ok | relaxed "
             "UAV-steps per run | RMS (m) |", "|" + " --- |" * 8]  # fmt: skip
    for scale in (1.0, 0.6, 0.4):
        for part, mine in runs.items():
            for knee in RAW_KNEES:
                cell = {r.seed: r.metrics for r in mine
                        if float(r.params["formation.offset_scale"]) == scale
                        and float(r.params["controller.barrier_g_min"]) == knee}  # fmt: skip
                if cell:
                    lines.append(_raw_row(scale, f"{part}, g_min {knee:g}",
                                          Point(part, "-", scale, cell)))  # fmt: skip
    return [*lines, "", *_raw_target(runs), ""]


def _raw_target(runs: dict[str, list[Run]]) -> list[str]:
    """The target per spacing: CCMPC's braked runs at most deterministic MPC's, and no
    contact under nominal control (CCMPC with the relaxation and each knee)."""

    def cell(part: str, scale: float, knee: float) -> list[RunMetrics]:
        return [r.metrics for r in runs.get(part, ())
                if float(r.params["formation.offset_scale"]) == scale
                and float(r.params["controller.barrier_g_min"]) == knee]  # fmt: skip

    out = []
    for knee in RAW_KNEES:
        for scale in (1.0, 0.6, 0.4):
            mine, theirs = cell("ccmpc", scale, knee), cell("deterministic", scale, 0.1)
            if not mine or not theirs:
                continue
            braked = sum(m.fallbacks > 0 for m in mine)
            their_braked = sum(m.fallbacks > 0 for m in theirs)
            contact = sum((m.collision_steps_during or {}).get("nominal", 0) > 0 for m in mine)
            met = braked <= their_braked and contact == 0
            out.append(f"* offset scale {scale:g}, CCMPC with the relaxation at g_min {knee:g}: "
                       f"{braked} braked runs against deterministic MPC's {their_braked}, "
                       f"{contact} runs with contact under nominal control (target: "
                       f"{'met' if met else 'not met'})")  # fmt: skip
    return out


def _raw_row(scale: float, method: str, p: Point) -> str:
    ms = list(p.runs.values())
    braked = sum(m.fallbacks > 0 for m in ms)
    lo, hi = wilson_interval(braked, len(ms))
    nominal = sum((m.collision_steps_during or {}).get("nominal", 0) > 0 for m in ms)
    relaxed = [m.relaxed_steps for m in ms if m.relaxed_steps is not None]
    relaxed_text = f"{np.mean(relaxed):.0f}" if relaxed else "-"
    rms = np.mean([metric_value(m, _SPECS["rms_m"], "team") for m in ms])
    return (f"| {scale:g} | `{method}` | {len(ms)} | {braked} [{lo:.2f}, {hi:.2f}] | {nominal} "
            f"| {_rate_text(p)} | {relaxed_text} | {rms:.3f} |")  # fmt: skip


def page_lines(folder: Path, figure: Callable[[str], str], figures: Path) -> list[str]:
    """The page's body: the targets, then the frontiers with their verdicts."""
    return [
        "Encounters: (UAV, body) pairs within 1 m of clearance; collided: those with "
        "contact. Rates per encounter count only the runs whose solver did not fail; the "
        "runs whose solver failed (a brake, or a contact while recovering or braking) are "
        "counted apart. Paired columns: the point minus the scenario's CCMPC default "
        "(delta = 0.003) on the seeds where neither solver failed, mean [95 % t]; path "
        "length as a fraction of the reference's.",
        "",
        "A point dominates another (the verdict's rule): no more solver failures, and "
        "either as safe (collisions per encounter no higher, and a smallest clearance not "
        "lower by a paired interval that excludes 0: where neither point collided, the "
        "clearance tells their safety apart) with an RMS lower by a paired interval that "
        "excludes 0, or collisions per encounter lower by Wilson intervals that do not "
        "overlap with an RMS whose paired interval starts at or below 0.",
        "",
        *fast_lines(folder),
        *raw_lines(folder),
        *frontier_lines(folder, figure, figures),
    ]


def summary(folder: Path) -> dict:
    """Every point's numbers (risk.json): per scenario and method, per swept value."""

    def entry(p: Point, reference: Point | None) -> dict:
        total, hit, rate, (lo, hi) = p.rate()
        out = {
            "value": p.value,
            "runs": len(p.runs),
            "encounters": total,
            "encounters_with_collision": hit,
            "collisions_per_encounter": rate,
            "wilson95": [lo, hi],
            "solver_failed": p.failed(),
            "braked": sum(m.fallbacks > 0 for m in p.runs.values()),
            "rms_m": p.mean("rms_m"),
            "orbital_length_m": p.mean("orbital_length_m"),
        }
        if reference is not None and p is not reference:
            d = paired(p, reference, "rms_m")
            out["rms_minus_reference_m"] = {"mean": d.mean, "ci95": list(d.ci95), "n": d.n}
        return out

    scenarios = {}
    for scenario in SCENARIOS:
        points = scenario_points(folder, scenario)
        reference = reference_of(points)
        by_method: dict[str, list[dict]] = {}
        for p in points:
            by_method.setdefault(p.method, []).append(entry(p, reference))
        scenarios[scenario] = {"swept": {m: k for m, (k, _, _) in methods_of(scenario).items()},
                               "points": by_method,
                               "dominated": dominated_points(points)}  # fmt: skip
    return {"scenarios": scenarios}
