"""The horizon's grid study: coarser grids over the same horizon, paired on the seeds.

The experiment ``grid`` of ``benchmarks/experiments.py``: the CCMPC controller on
four scenarios (the 20-UAV swarm, the 20-UAV random transitions, the paper's
dynamic obstacles and the circle swap), each swept over ``controller.steps``
= 100, 50, 25 and 20 stages of the same 1 s horizon, on the same seeds. Only the
stage count changes:

* ``zeta`` stays 100 1/s: it is the rate of dF/dt = -zeta F in the control
  time, discretised with the control period (zeta * sampling_time <= 1), not
  with the stage; a coarser stage leaves its meaning unchanged;
* ``kmax`` stays 5: the GMRES unknowns shrink with the stages (300 at 100 stages,
  60 at 20, three inputs a stage), so the same iterations span a larger share of
  the Krylov space.

Each scenario is its own resumable sweep in ``OUT/grid/SCENARIO/`` (two seeds
for every scenario, then five, then the rest, so that a stopped study holds every
grid point), summarised by ``ccmpc summarize``. The page (``grid.md``) pairs
each grid against 100 stages on the seeds both ran (RMS, convergence, clearance,
recoveries, brakes), lists collisions per encounter, and gives the solve time
per UAV-step; its figure ``grid_frontier.png`` draws cost against quality.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from ccmpc.analysis.metrics import RunMetrics
from ccmpc.analysis.paired import METRICS, metric_value, paired_difference, run_state

#: the scenarios of the study, in the order they are swept (the swarms first: their
#: grid is the choice the study informs)
SCENARIOS = ("swarm-20", "random-transitions-20", "paper-dynamic-obstacles", "circle-swap-6")
#: the stage counts over the 1 s horizon; the first is the reference
STEPS = (100, 50, 25, 20)
#: seeds per scenario of the first passes (then up to --runs)
FIRST_PASS = (2, 5)
#: the stage count of the swarm scenarios' TOMLs (swarm-20, random-transitions-20, the 100s)
SWARM_DEFAULT = 25
#: the scenarios that fly SWARM_DEFAULT
SWARMS = ("swarm-20", "random-transitions-20")
#: the paired metrics: (key, column title)
PAIRED = (
    ("rms_m", "RMS (m)"),
    ("convergence_time_s", "convergence (s)"),
    ("min_clearance_m", "min clearance (m)"),
    ("recoveries", "recoveries per run"),
    ("fallbacks", "brakes per run"),
)


def sweep_sets() -> list[str]:
    """The study's ``--set`` arguments."""
    return ["controller.steps=" + ",".join(str(s) for s in STEPS)]


def run_study(sweep: Callable[[str, int, Path], dict], summarize: Callable[[Path], None],
              runs: int, folder: Path) -> None:  # fmt: skip
    """Every scenario's sweep into ``folder/SCENARIO`` (``sweep(scenario, runs,
    folder)``, resumable), in passes of FIRST_PASS seeds (each for every scenario)
    before the rest, each sweep summarised at once (a study stopped part-way keeps
    the summaries of what ran)."""
    for seeds in sorted({*(min(seeds, runs) for seeds in FIRST_PASS), runs}):
        for scenario in SCENARIOS:
            sweep(scenario, seeds, folder / scenario)
            summarize(folder / scenario)


def _runs(folder: Path) -> dict[int, dict[int, RunMetrics]]:
    """steps -> seed -> the run's metrics, from ``folder/runs.jsonl``."""
    out: dict[int, dict[int, RunMetrics]] = {}
    path = folder / "runs.jsonl"
    for line in path.read_text().splitlines() if path.exists() else ():
        if line:
            r = json.loads(line)
            steps = int(r["params"]["controller.steps"])
            out.setdefault(steps, {})[r["seed"]] = RunMetrics.from_dict(r["metrics"])
    return out


def _paired_cell(runs: dict[int, RunMetrics], base: dict[int, RunMetrics], metric: str) -> str:
    """``mean [95 % t]`` of grid - reference for one metric on the shared seeds (the
    performance metrics on the seeds where neither braked)."""
    spec = next(s for s in METRICS if s.name == metric)
    seeds = [s for s in sorted(set(runs) & set(base))
             if run_state(runs[s], spec.solver_count) == "ok"
             and run_state(base[s], spec.solver_count) == "ok"]  # fmt: skip
    d = paired_difference([metric_value(runs[s], spec, "team") for s in seeds],
                          [metric_value(base[s], spec, "team") for s in seeds],
                          better=spec.better)  # fmt: skip
    if d.mean is None:
        return "-"
    if d.ci95[0] is None:
        return f"{d.mean:+.3g} (one pair)"
    return f"{d.mean:+.3g} [{d.ci95[0]:+.2g}, {d.ci95[1]:+.2g}]"


def _absolute(runs: dict[int, RunMetrics]) -> dict[str, float]:
    """Means over the runs of one grid point, and its sums of events."""
    spec = {s.name: s for s in METRICS}
    ms = list(runs.values())

    def mean(metric: str) -> float:
        values = [metric_value(m, spec[metric], "team") for m in ms]
        values = [v for v in values if v is not None]
        return float(np.mean(values)) if values else float("nan")

    converged = [metric_value(m, spec["convergence_time_s"], "team") for m in ms]
    clearances = [m.min_clearance_m for m in ms if m.min_clearance_m is not None]
    return {
        "runs": len(ms),
        "rms_m": mean("rms_m"),
        "converged": sum(c is not None for c in converged),
        "min_clearance_m": min(clearances, default=float("nan")),
        "encounters": sum(m.encounters or 0 for m in ms),
        "encounters_with_collision": sum(m.encounters_with_collision or 0 for m in ms),
        "collided": sum(m.collisions > 0 for m in ms),
        "recoveries": sum(m.recoveries or 0 for m in ms),
        "brakes": sum(m.fallbacks for m in ms),
        "solve_ms": float(np.mean([m.solve_time_mean_ms for m in ms])),
        "solve_p99_ms": float(np.mean([m.solve_time_p99_ms for m in ms])),
    }


def scenario_lines(scenario: str, folder: Path) -> tuple[list[str], dict[int, dict]]:
    """Markdown of one scenario's two tables, and its grid points' absolute values."""
    by_steps = _runs(folder)
    base = by_steps.get(STEPS[0], {})
    absolute = {steps: _absolute(by_steps[steps]) for steps in STEPS if steps in by_steps}
    rows, pairs = [], []
    for steps, a in absolute.items():
        rows.append(
            f"| {steps} | {1.0 / steps:.3g} | {a['runs']} | {a['rms_m']:.3f} | "
            f"{a['converged']}/{a['runs']} | {a['min_clearance_m']:.3f} | "
            f"{a['encounters_with_collision']}/{a['encounters']} | {a['collided']} | "
            f"{a['recoveries']} | {a['brakes']} | {a['solve_ms']:.3f} ({a['solve_p99_ms']:.2f}) |"
        )
        if steps != STEPS[0]:
            runs = by_steps[steps]
            seeds = len(set(runs) & set(base))
            cells = [_paired_cell(runs, base, metric) for metric, _ in PAIRED]
            pairs.append(f"| {steps} | {seeds} | " + " | ".join(cells) + " |")
    lines = [
        f"## {scenario}",
        "",
        "| steps | stage (s) | runs | mean RMS (m) | converged | min clearance (m) | "
        "collided / encounters | runs with a collision | recoveries | brakes | "
        "solve per UAV-step, ms: mean (p99) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
        *rows,
        "",
        f"Paired on the seeds, each grid - {STEPS[0]} stages, mean [95 % t]:",
        "",
        "| steps | pairs | " + " | ".join(t for _, t in PAIRED) + " |",
        "|---|---|" + "---|" * len(PAIRED),
        *pairs,
        "",
    ]
    return lines, absolute


def default_lines(points: dict[str, dict[int, dict]]) -> list[str]:
    """The swarm scenarios' grid and what it measured against 100 stages here."""
    lines = [
        "## The swarm scenarios' grid",
        "",
        f"`swarm-20`, `random-transitions-20`, `swarm-100` and `random-transitions-100` fly "
        f"{SWARM_DEFAULT}",
        f"stages of {1.0 / SWARM_DEFAULT:g} s over the 1 s horizon; the paper's scenarios keep "
        f"{STEPS[0]}. A stage",
        "of 0.04 s is 0.4 of the model's fastest time constant (the 0.1 s velocity-sensor",
        "lag; a scenario refuses a stage longer than that: fewer than 10 stages over 1 s), so",
        "the Euler prediction still resolves every response of the model, with margin to",
        "the 20-stage grid. Measured on this page:",
        "",
    ]
    for scenario in SWARMS:
        absolute = points.get(scenario, {})
        if SWARM_DEFAULT not in absolute or STEPS[0] not in absolute:
            lines.append(f"* {scenario}: not both grids measured yet.")
            continue
        a, b = absolute[SWARM_DEFAULT], absolute[STEPS[0]]
        lines.append(
            f"* {scenario}: solve per UAV-step {a['solve_ms']:.3f} ms against "
            f"{b['solve_ms']:.3f} ms (under the loads each ran under); mean RMS "
            f"{a['rms_m']:.3f} m against {b['rms_m']:.3f} m; smallest clearance "
            f"{a['min_clearance_m']:.3f} m against {b['min_clearance_m']:.3f} m; runs with a "
            f"collision {a['collided']}/{a['runs']} against {b['collided']}/{b['runs']}; "
            f"brakes {a['brakes']} against {b['brakes']} (over {a['runs']} and {b['runs']} "
            "runs; the paired table below compares the same seeds)."
        )
    return [*lines, ""]


def frontier_figure(points: dict[str, dict[int, dict]], path: Path) -> None:
    """Cost (solve per UAV-step) against quality (mean RMS and smallest clearance),
    one line per scenario through its grid points."""
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.2))
    for j, (scenario, absolute) in enumerate(points.items()):
        steps = [s for s in STEPS if s in absolute]
        cost = [absolute[s]["solve_ms"] for s in steps]
        for axis, key in ((ax, "rms_m"), (bx, "min_clearance_m")):
            value = [absolute[s][key] for s in steps]
            axis.plot(cost, value, "o-", color=f"C{j}", label=scenario)
            for c, v, s in zip(cost, value, steps, strict=True):
                axis.annotate(str(s), (c, v), textcoords="offset points", xytext=(4, 3),
                              fontsize=7)  # fmt: skip
    ax.set_ylabel("mean RMS tracking error over the runs (m)")
    bx.set_ylabel("smallest clearance over the runs (m)")
    for axis in (ax, bx):
        axis.set_xlabel("solve time per UAV-step, mean (ms)")
        axis.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.suptitle("The horizon's grid: cost against quality (labels: stages over 1 s)",
                 fontsize=10)  # fmt: skip
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def page_lines(folder: Path, figure: Callable[[str], str], figures: Path) -> list[str]:
    """The page's body: the grid's choices, each scenario's tables, the figure."""
    body, points = [], {}
    for scenario in SCENARIOS:
        if (folder / scenario / "runs.jsonl").exists():
            lines, points[scenario] = scenario_lines(scenario, folder / scenario)
            body += lines
    frontier_figure(points, figures / "grid_frontier.png")
    return [
        "Only `controller.steps` changes; the horizon stays 1 s, `zeta` 100 1/s (the",
        "rate of dF/dt = -zeta F in the control time, discretised by the 0.01 s control",
        "period, not by the stage) and `kmax` 5 (the GMRES unknowns shrink with the",
        "stages: the same iterations span more of them). CCMPC only. Encounters:",
        "(UAV, body) pairs within 1 m of clearance; collided: those with contact;",
        "converged: runs whose every UAV converged within the run. Solve times are",
        "wall-clock, each run's mean over its UAV-steps, on a 2-core machine shared with",
        "other work whose load changed while the study ran (a grid point measured under",
        "a heavier load shows a longer solve): compare the cost of two grid points only",
        "where they ran under the same load, and the tracking and safety metrics",
        "everywhere.",
        "",
        f"![cost against quality]({figure('grid_frontier.png')})",
        "",
        *default_lines(points),
        *body,
    ]
