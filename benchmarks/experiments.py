"""The experiments of docs/experiments.md, each one command (issue 8).

Usage::

    python benchmarks/experiments.py table2 [--runs 50] [--workers 2] [--out runs/experiments]
    python benchmarks/experiments.py claim  [--runs 20] [--workers 2] [--out runs/experiments]

Each experiment is one ``ccmpc sweep`` (Dask, resumable: rerunning the same
command skips the runs already in ``OUT/<name>/runs.jsonl``) followed by
``ccmpc summarize`` (paired differences, collisions per encounter, calibration),
whose files are copied to ``docs/experiments/<name>/``; this script then writes
the experiment's own table and figure:

* ``table2``: Zhu & Alonso-Mora's Table II in kind. Two UAVs swap positions
  head-on (``swap-2``, 15 s, the swap from 1 s to 9 s), 50 seeds at each of
  three measurement-noise levels (position and velocity std together: 0.03,
  0.09 (the paper's), 0.2), five methods. Success = a run without collision;
  rate per run with its Wilson 95 % interval, and the runs whose solver
  braked or whose contact happened while it was recovering or braking apart.
  Writes ``docs/experiments/table2.md`` and ``docs/figures/table2_success.png``.
* ``claim``: the paper's claim where it can appear. The paper's
  dynamic-obstacle scenario, shortened to 28 s (it holds both encounters,
  which end by about 15.4 s, and the formation's convergence at 22-24 s with
  the 3 s it must hold), with the formation's offsets scaled by 1.0, 0.6 and
  0.4 (UAV spacing 1.24, 0.74 and 0.50 m), measurement noise 0.03 and 0.2
  (position and velocity std), the Kalman estimate and the raw readings
  (``sensing.estimate = raw``); CCMPC, deterministic MPC, ORCA and the
  potential field on 20 paired seeds per cell. Writes
  ``docs/experiments/claim.md`` and ``docs/figures/claim_paired.png``: per
  cell, the paired difference method - CCMPC of the team's Table 1 metrics
  and oscillation measures with 95 % t intervals, and each method's
  collision-free rate.
* ``claim-baselines``: the claim's deciding cells with the baselines that
  isolate it (deterministic-matched, deterministic-squared).
* ``communication``: shared plans against shared estimates ([communication]
  neighbours, docs/communication.md) at the three spacings, CCMPC and
  deterministic MPC; besides the method - CCMPC table, the paired difference
  plan - estimate per method and spacing.
* ``communication-lossy``: shared plans at spacing 0.6 with message delays of
  0, 0.1 and 0.3 s and losses of 0 and 50 %; each setting against the
  lossless, undelayed one, paired per method.

The sweep's wall time and runs per minute go into the experiment's markdown.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import time
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from ccmpc.analysis.metrics import RunMetrics
from ccmpc.analysis.paired import METRICS, metric_value, paired_difference, run_state
from ccmpc.sim.result import atomic_write_bytes

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
NOISE = "noise.position_std+noise.velocity_std"

EXPERIMENTS = {
    "table2": {
        "scenario": "swap-2",
        "methods": "ccmpc,deterministic,deterministic-matched,orca,potential-field",
        "sets": [f"{NOISE}=0.03,0.09,0.2"],
        "duration": "15",
        "runs": 50,
    },
    "claim": {
        "scenario": "paper-dynamic-obstacles",
        "methods": "ccmpc,deterministic,orca,potential-field",
        "sets": [
            "formation.offset_scale=1.0,0.6,0.4",
            f"{NOISE}=0.03,0.2",
            "sensing.estimate=kalman,raw",
        ],
        # both encounters end by 15.4 s (seed 1); the formation converges at 22-24 s and
        # convergence needs 3 s held inside 0.2 m, so 28 s measures it (session 7)
        "duration": "28",
        "runs": 20,
        # more seeds where differences sat inside their intervals at 20 (session 8):
        # first the Kalman cells of the two MPC methods, then the whole grid, seeds 21-40
        "extend": (
            {
                "runs": 40,
                "methods": "ccmpc,deterministic",
                "sets": [
                    "formation.offset_scale=1.0,0.6,0.4",
                    f"{NOISE}=0.03,0.2",
                    "sensing.estimate=kalman",
                ],
            },
            {
                "runs": 40,
                "methods": "ccmpc,deterministic,orca,potential-field",
                "sets": [
                    "formation.offset_scale=1.0,0.6,0.4",
                    f"{NOISE}=0.03,0.2",
                    "sensing.estimate=kalman,raw",
                ],
            },
        ),
    },
    "claim-baselines": {  # the claim's deciding cells with the baselines that isolate it
        "scenario": "paper-dynamic-obstacles",
        "methods": "ccmpc,deterministic,deterministic-matched,deterministic-squared,"
        "potential-field",
        "sets": [
            "formation.offset_scale=1.0,0.6",
            f"{NOISE}=0.2",
            "sensing.estimate=kalman",
        ],
        "duration": "18",
        "runs": 20,
    },
    "communication": {  # issue 9's shared plans where the claim's solver gave up
        "scenario": "paper-dynamic-obstacles",
        "methods": "ccmpc,deterministic",
        "sets": [
            "communication.neighbours=estimate,plan",
            "formation.offset_scale=1.0,0.6,0.4",
            f"{NOISE}=0.2",
            "sensing.estimate=kalman",
        ],
        "duration": "28",
        "runs": 20,
        "variants": (("communication.neighbours",), ("estimate",)),
    },
    "communication-lossy": {
        "scenario": "paper-dynamic-obstacles",
        "methods": "ccmpc,deterministic",
        "sets": [
            "communication.neighbours=plan",
            "formation.offset_scale=0.6",
            "communication.delay=0,0.1,0.3",
            "communication.loss=0,0.5",
            f"{NOISE}=0.2",
            "sensing.estimate=kalman",
        ],
        "duration": "28",
        "runs": 20,
        "variants": (("communication.delay", "communication.loss"), (0.0, 0.0)),
    },
    "delta": {
        "scenario": "delta-calibration",
        "methods": "ccmpc",
        "sets": ["delta=0.001,0.003,0.01,0.03,0.1"],
        "duration": None,
        "runs": 200,
    },
    "delta-soft": {  # the barrier relaxed below g_min = 0.1 (the default): too soft
        "scenario": "delta-calibration",
        "methods": "ccmpc",
        "sets": ["delta=0.001,0.003,0.01,0.03,0.1", "controller.barrier_g_min=0.1"],
        "duration": None,
        "runs": 200,
    },
    "delta-unmatched": {  # the obstacles twice as unpredictable as the tracker assumes
        "scenario": "delta-calibration",
        "methods": "ccmpc",
        "sets": ["delta=0.001,0.003,0.01,0.03,0.1", "obstacles.acceleration_std_scale=2"],
        "duration": None,
        # as many seeds as the matched study, so that the two are compared at equal
        # intervals (60 until session 7)
        "runs": 200,
    },
    "rotorpy-paper": {
        "scenario": "paper-dynamic-obstacles",
        "methods": "ccmpc,deterministic",
        "sets": ["wind.std=0,0.5"],
        "duration": None,
        "runs": 10,
        "plant": "rotorpy",
    },
    "rotorpy-swap": {
        "scenario": "circle-swap-6",
        "methods": "ccmpc,deterministic",
        "sets": ["wind.std=0,0.5"],
        "duration": None,
        "runs": 10,
        "plant": "rotorpy",
    },
}


def _ccmpc(*args: str) -> str:
    """Run the ccmpc command line (this interpreter's), echo and return its stdout."""
    cmd = [sys.executable, "-m", "ccmpc.cli", *args]
    print("$ ccmpc " + " ".join(args), flush=True)
    done = subprocess.run(cmd, check=False, capture_output=True, text=True)
    sys.stdout.write(done.stdout)
    if done.returncode != 0:
        sys.stderr.write(done.stderr)
        raise SystemExit(f"ccmpc {args[0]} failed with exit status {done.returncode}")
    return done.stdout


def _sweep(spec: dict, runs: int, methods: str, sets: list[str], workers: int,
           folder: Path) -> dict:  # fmt: skip
    """One ``ccmpc sweep`` into ``folder`` (resumable); returns its timing."""
    args = ["sweep", spec["scenario"], "--runs", str(runs), "--methods", methods]
    for s in sets:
        args += ["--set", s]
    if spec["duration"]:
        args += ["--duration", spec["duration"]]
    if spec.get("plant"):
        args += ["--plant", spec["plant"]]
    args += ["--workers", str(workers), "--out", str(folder)]
    start = time.perf_counter()
    text = _ccmpc(*args)
    wall = time.perf_counter() - start
    match = re.search(
        r"(\d+) runs in the grid: (\d+) already done, (\d+) run now in ([\d.]+) s", text
    )
    timing = {"command": "ccmpc " + " ".join(args), "wall_s": wall}
    if match:
        total, done, ran, seconds = match.groups()
        timing.update(grid=int(total), already_done=int(done), ran=int(ran), sweep_s=float(seconds))
        if int(ran):
            timing["runs_per_minute"] = 60.0 * int(ran) / float(seconds)
    return timing


def run_experiment(
    name: str, runs: int, workers: int, out: Path, extend: bool = True
) -> tuple[Path, dict]:
    """The sweep (then, with ``extend``, the spec's ``extend`` sweeps: more seeds for
    part of the grid, into the same store) and the summary; returns (sweep folder,
    timing)."""
    spec = EXPERIMENTS[name]
    folder = out / name
    timing = _sweep(spec, runs, spec["methods"], spec["sets"], workers, folder)
    extensions = [
        _sweep(spec, more["runs"], more["methods"], more["sets"], workers, folder)
        for more in (spec.get("extend", ()) if extend else ())
    ]
    if extensions:
        timing["extensions"] = extensions
    target = DOCS / "experiments" / name
    _ccmpc("summarize", str(folder), "--out", str(target))
    return folder, timing


def _records(folder: Path) -> list[dict]:
    return [json.loads(line) for line in (folder / "runs.jsonl").read_text().splitlines() if line]


def _noise_of(params: dict) -> float:
    return float(params["noise.position_std"])


# ------------------------------------------------------------------ table2
def table2_report(folder: Path, timing: dict) -> None:
    enc = json.loads((DOCS / "experiments" / "table2" / "encounters.json").read_text())
    separations = _separations(folder)
    rows, series = [], {}
    for g in enc["groups"]:
        noise = _noise_of(g["params"])
        for m in g["methods"]:
            a = m["all_runs"]
            ok = m["solver_ok"]
            failed = m["solver_failed"]
            lo, hi = a["success_wilson95"]
            series.setdefault(m["method"], []).append((noise, a["success_rate"], lo, hi))
            during = m["collision_uav_steps_during"]
            seps = np.array(separations[(noise, m["method"])])
            rows.append(
                f"| {noise:g} | {m['method']} | {a['runs']} | "
                f"{a['runs_without_collision']}/{a['runs']} = {a['success_rate']:.0%} "
                f"[{lo:.0%}, {hi:.0%}] | {seps.min():.3f} / {np.median(seps):.3f} | "
                f"{failed['runs']} ({failed['braked']} braked) | "
                f"{ok['encounters_with_collision']}/{ok['encounters']} | "
                f"{during['nominal']} / {during['recovery']} / {during['brake']} |"
            )
    _success_figure(series, separations, DOCS / "figures" / "table2_success.png")
    lines = [
        "# Table II in kind: two UAVs swapping (generated by `benchmarks/experiments.py table2`)",
        "",
        f"Command: `{timing['command']}`, then `ccmpc summarize` into",
        "`docs/experiments/table2/` (paired differences, per-encounter rates).",
        _timing_line(timing),
        "",
        "Success = no collision in the run (per run, Wilson 95 %). Separation: the",
        "smallest centre distance of the two UAVs in a run (m; they touch at 0.2 m, the",
        "sum of the radii), smallest and median over the runs. 'Solver failed' counts",
        "runs that braked, failed numerically, or touched while recovering or braking;",
        "contact UAV-steps are split by what commanded the UAV.",
        "",
        "| noise std (m, m/s) | method | runs | success [Wilson 95 %] | separation min / median "
        "| solver failed (braked) | collided / encounters, solver ok "
        "| contact UAV-steps nominal / recovery / brake |",
        "|---|---|---|---|---|---|---|---|",
        *rows,
        "",
        "![success rate and separation](../figures/table2_success.png)",
        "",
    ]
    atomic_write_bytes(DOCS / "experiments" / "table2.md", "\n".join(lines).encode())


def _separations(folder: Path) -> dict:
    """(noise, method) -> the runs' smallest UAV-UAV centre distances (m)."""
    out: dict = {}
    for r in _records(folder):
        out.setdefault((_noise_of(r["params"]), r["method"]), []).append(
            r["metrics"]["min_separation_m"]
        )
    return out


def _success_figure(series: dict, separations: dict, path: Path) -> None:
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.0))
    methods = sorted(series)
    levels = sorted({p[0] for pts in series.values() for p in pts})
    for j, method in enumerate(methods):
        pts = sorted(series[method])
        offset = 0.12 * (j - (len(methods) - 1) / 2)
        x = [levels.index(p[0]) + offset for p in pts]
        y = [p[1] for p in pts]
        err = [[p[1] - p[2] for p in pts], [p[3] - p[1] for p in pts]]
        ax.errorbar(x, y, yerr=err, fmt="o", capsize=3, label=method)
        seps = [separations[(level, method)] for level in levels]
        parts = bx.violinplot(seps, positions=[i + offset for i in range(len(levels))],
                              widths=0.11, showextrema=True)  # fmt: skip
        for body in parts["bodies"]:
            body.set_facecolor(f"C{j}")
            body.set_alpha(0.6)
    for a in (ax, bx):
        a.set_xticks(range(len(levels)))
        a.set_xticklabels([f"{v:g}" for v in levels])
        a.set_xlabel("measurement noise std (position m, velocity m/s)")
        a.grid(alpha=0.3)
    ax.set_ylabel("runs without collision")
    ax.set_ylim(-0.02, 1.05)
    ax.set_title("success rate per run (Wilson 95 %)")
    ax.legend(fontsize=8, loc="lower left")
    bx.axhline(0.2, color="black", lw=0.8, ls="--")
    bx.text(-0.45, 0.205, "contact (radii sum 0.2 m)", fontsize=8, va="bottom")
    bx.set_ylabel("smallest UAV-UAV distance in a run (m)")
    bx.set_title("separation per run (colours as left)")
    fig.suptitle("swap-2, 50 seeds per noise level and method", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


# ------------------------------------------------------------------- claim
CLAIM_METRICS = (  # Table 1's metrics and the two oscillation measures
    ("min_clearance_m", "min clearance (m)"),
    ("rms_m", "RMS error (m)"),
    ("orbital_length_m", "path length (m)"),
    ("convergence_time_s", "convergence (s)"),
    ("tracking_power_above_0p5hz_m2", "power > 0.5 Hz (m^2)"),
    ("input_total_variation_per_s", "input total variation (1/s)"),
)


#: how a cell's setting is written in its label (key -> format), in label order
_LABEL_PARTS = (
    ("formation.offset_scale", "x{:g}"),
    ("noise.position_std", "{:g}"),
    ("sensing.estimate", "{}"),
    ("communication.neighbours", "{}"),
    ("communication.delay", "delay {:g} s"),
    ("communication.loss", "loss {:.0%}"),
)


def _cell_label(params: dict) -> str:
    """A cell's settings, e.g. ``x0.6 / 0.2 / kalman / plan / delay 0.1 s / loss 50%``."""
    return " / ".join(f.format(params[k]) for k, f in _LABEL_PARTS if k in params)


def _cell_legend(params: dict) -> str:
    names = {
        "formation.offset_scale": "offset scale",
        "noise.position_std": "measurement noise std",
        "sensing.estimate": "estimate",
        "communication.neighbours": "neighbours from",
        "communication.delay": "message delay",
        "communication.loss": "message loss",
    }
    return " / ".join(names[k] for k, _ in _LABEL_PARTS if k in params)


TITLES = {
    "claim": "The paper's claim where it can appear",
    "claim-baselines": "The claim's deciding cells with the baselines",
    "communication": "Shared plans against shared estimates",
    "communication-lossy": "Shared plans with message delay and loss",
}


def claim_report(folder: Path, timing: dict, name: str = "claim", extra: tuple = ()) -> None:
    """docs/experiments/<name>.md and its figure: every method against CCMPC, paired
    (then the ``extra`` lines)."""
    paired = json.loads((DOCS / "experiments" / name / "paired.json").read_text())
    enc = json.loads((DOCS / "experiments" / name / "encounters.json").read_text())
    success = {}
    for g in enc["groups"]:
        for m in g["methods"]:
            success[(_cell_label(g["params"]), m["method"])] = m
    cells, table = [], []
    for g in paired["groups"]:
        label = _cell_label(g["params"])
        for comp in g["comparisons"]:
            diffs = {(d["metric"], d["uav"]): d for d in comp["differences"]}
            method = comp["method"]
            row = {"label": label, "method": method}
            for metric, _ in CLAIM_METRICS:
                row[metric] = diffs.get((metric, "team"))
            cells.append(row)
            parts = []
            for metric, _ in CLAIM_METRICS:
                d = row[metric]
                if d is None or d["mean"] is None:
                    parts.append("-")
                elif d["ci95"][0] is None:  # one usable pair: no interval
                    parts.append(f"{d['mean']:+.3g} (one pair, no interval)")
                else:
                    lo, hi = d["ci95"]
                    parts.append(f"{d['mean']:+.3g} [{lo:+.2g}, {hi:+.2g}] ({_winner(d, method)})")
            sc = success.get((label, "ccmpc"))
            sd = success.get((label, method))
            table.append(
                f"| {label} | {method} | {comp['used_pairs']}/{comp['pairs']} | "
                + " | ".join(parts)
                + f" | {_rate(sc)} | {_rate(sd)} |"
            )
    # one figure per method: each on its own scale (a reactive method's 20 s of
    # convergence would flatten the MPC methods' centimetres)
    legend = _cell_legend(paired["groups"][0]["params"])
    methods = list(dict.fromkeys(c["method"] for c in cells))
    figures = []
    for method in methods:
        figure = f"{name}_paired.png" if method == methods[0] else f"{name}_paired_{method}.png"
        mine = [c for c in cells if c["method"] == method]
        _paired_figure(mine, DOCS / "figures" / figure, legend, method)
        figures.append(f"![{method} - CCMPC](../figures/{figure})")
    lines = [
        f"# {TITLES[name]} (generated by `benchmarks/experiments.py {name}`)",
        "",
        f"Command: `{timing['command']}`, then `ccmpc summarize` into",
        f"`docs/experiments/{name}/` (every metric per UAV and team, per-encounter rates).",
        _timing_line(timing),
        "",
        f"Cell: {_cell_legend(paired['groups'][0]['params'])}. Paired difference",
        "method - CCMPC on the same seeds (team values; pairs in which either run",
        "braked or failed numerically left out, `used/pairs`), mean [95 % t], and the",
        "verdict (`ccmpc`, the method, or `no difference shown`). Higher clearance is",
        "better; lower RMS, path length, convergence time, power above 0.5 Hz and input",
        "variation are better. Convergence pairs only runs in which both formations",
        "converged. Collision-free runs per method, Wilson 95 %, each over the method's",
        "own runs (cells extended to more seeds for some methods count those seeds).",
        "",
        "| cell | method | used/pairs | min clearance | RMS | path length | convergence "
        "| power > 0.5 Hz | input TV | CCMPC collision-free | method collision-free |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
        *table,
        "",
        *figures,
        "",
        *extra,
    ]
    atomic_write_bytes(DOCS / "experiments" / f"{name}.md", "\n".join(lines).encode())


# ------------------------------------------------------- variants of a setting
#: the metrics of the variant tables (metric spec name, column title)
VARIANT_METRICS = (
    ("fallbacks", "brakes per run"),
    ("recoveries", "recoveries per run"),
    ("min_clearance_m", "min clearance (m)"),
    ("rms_m", "RMS error (m)"),
    ("convergence_time_s", "convergence (s)"),
)


def variant_lines(folder: Path, name: str) -> list[str]:
    """Markdown: each setting of the experiment's variant axes against the reference
    setting, paired on the seed within a method and the other settings."""
    axes, reference = EXPERIMENTS[name]["variants"]
    specs = {s.name: s for s in METRICS}
    cells: dict[tuple, dict[tuple, dict[int, RunMetrics]]] = {}
    for r in _records(folder):
        rest = tuple((k, v) for k, v in sorted(r["params"].items()) if k not in axes)
        variant = tuple(r["params"][k] for k in axes)
        cell = cells.setdefault((r["method"], rest), {})
        cell.setdefault(variant, {})[r["seed"]] = RunMetrics.from_dict(r["metrics"])
    rows = []
    for (method, rest), by_variant in cells.items():
        base = by_variant.get(tuple(reference), {})
        for variant, runs in sorted(by_variant.items()):
            if variant == tuple(reference):
                continue
            seeds = sorted(set(runs) & set(base))
            label = _cell_label({**dict(rest), **dict(zip(axes, variant, strict=True))})
            parts = []
            for metric, _ in VARIANT_METRICS:
                spec = specs[metric]
                include_braked = spec.solver_count
                ok = [
                    s for s in seeds
                    if run_state(runs[s], include_braked) == "ok"
                    and run_state(base[s], include_braked) == "ok"
                ]  # fmt: skip
                d = paired_difference(
                    [metric_value(runs[s], spec, "team") for s in ok],
                    [metric_value(base[s], spec, "team") for s in ok],
                    better=spec.better,
                )
                if d.mean is None:
                    parts.append("-")
                elif d.ci95[0] is None:
                    parts.append(f"{d.mean:+.3g} (one pair)")
                else:
                    verdict = {"method": "variant", "reference": "reference"}.get(
                        d.verdict, "no difference shown"
                    )
                    parts.append(f"{d.mean:+.3g} [{d.ci95[0]:+.2g}, {d.ci95[1]:+.2g}] ({verdict})")
            collided = sum(runs[s].collisions > 0 for s in seeds)
            collided_base = sum(base[s].collisions > 0 for s in seeds)
            rows.append(
                f"| {label} | {method} | {len(seeds)} | " + " | ".join(parts)
                + f" | {collided} / {collided_base} |"
            )  # fmt: skip
    reference_label = ", ".join(f"{k} = {v}" for k, v in zip(axes, reference, strict=True))
    return [
        f"## Each setting against {reference_label}, paired per method",
        "",
        "Paired difference variant - reference on the same seeds, within one method and",
        "the other settings, mean [95 % t] and the verdict (the variant, the reference,",
        "or no difference shown). Brakes and recoveries pair every run; the performance",
        "metrics pair only runs in which neither braked. Collided: runs with a contact,",
        "variant / reference.",
        "",
        "| cell | method | pairs | " + " | ".join(t for _, t in VARIANT_METRICS)
        + " | collided |",
        "|---|---|---|" + "---|" * len(VARIANT_METRICS) + "---|",
        *rows,
        "",
    ]  # fmt: skip


def variant_report(folder: Path, timing: dict, name: str) -> None:
    claim_report(folder, timing, name, extra=tuple(variant_lines(folder, name)))


def _winner(d: dict, method: str) -> str:
    """The better method of a paired row (reference = ccmpc, method = ``method``)."""
    return {"reference": "ccmpc", "method": method}.get(d.get("verdict"), "no difference shown")


def _rate(m: dict | None) -> str:
    if m is None:
        return "-"
    a = m["all_runs"]
    lo, hi = a["success_wilson95"]
    braked = m["solver_failed"]["braked"]
    return f"{a['runs_without_collision']}/{a['runs']} [{lo:.0%}, {hi:.0%}], {braked} braked"


def _paired_figure(cells: list[dict], path: Path, legend: str, method: str) -> None:
    size = (3.2 * len(CLAIM_METRICS), 0.45 * len(cells) + 1.6)
    fig, axes = plt.subplots(1, len(CLAIM_METRICS), figsize=size, sharey=True)
    ys = list(range(len(cells)))
    for ax, (metric, title) in zip(axes, CLAIM_METRICS, strict=True):
        for y, cell in zip(ys, cells, strict=True):
            d = cell[metric]
            if d is None or d["mean"] is None:
                continue
            lo, hi = d["ci95"]
            if lo is None:  # one usable pair: the point without a bar
                lo = hi = d["mean"]
            winner = d.get("verdict")
            colour = {"reference": "tab:blue", "method": "tab:red"}.get(winner, "grey")
            ax.errorbar(d["mean"], y, xerr=[[d["mean"] - lo], [hi - d["mean"]]], fmt="o",
                        color=colour, capsize=3)  # fmt: skip
        ax.axvline(0.0, color="black", lw=0.8)
        ax.ticklabel_format(axis="x", style="sci", scilimits=(-3, 4))  # no crowded 1e-5 ticks
        ax.set_title(f"{title}\n{method} - CCMPC", fontsize=9)
        ax.grid(alpha=0.3)
    axes[0].set_yticks(ys)
    axes[0].set_yticklabels([c["label"] for c in cells], fontsize=8)
    # the rows' legend in the title: as a y label it is cut off on short figures
    fig.suptitle(f"Paired differences, 95 % t (blue: CCMPC better, red: {method} better); "
                 f"rows: {legend}", fontsize=10)  # fmt: skip
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


# ----------------------------------------------------------------- rotorpy
def rotorpy_report(folder: Path, timing: dict) -> Path:
    """docs/experiments/rotorpy.md from the rotorpy-paper and rotorpy-swap sweeps."""
    out = folder.parent
    sections = []
    for name in ("rotorpy-paper", "rotorpy-swap"):
        if not (out / name / "runs.jsonl").exists():
            continue
        timings = DOCS / "experiments" / name / "timing.json"
        t = _first_full(json.loads(timings.read_text())) if timings.exists() else {}
        cells: dict = {}
        for r in _records(out / name):
            key = (float(r["params"]["wind.std"]), r["method"])
            cells.setdefault(key, []).append(r["metrics"])
        rows = []
        for (wind, method), ms in sorted(cells.items()):
            uav = [u for m in ms for u in m["uavs"]]
            conv = [u["convergence_time_s"] for u in uav if u["convergence_time_s"] is not None]
            status: dict = {}
            for m in ms:
                for k, v in m["solver_status"].items():
                    status[k] = status.get(k, 0) + v
            steps = sum(status.values())
            not_ok = ", ".join(f"{k} {v}" for k, v in sorted(status.items()) if k != "OK")
            not_ok = f" ({not_ok})" if not_ok else ""
            clearances = [u["min_clearance_m"] for u in uav if u["min_clearance_m"] is not None]
            bad_share = (steps - status.get("OK", 0)) / steps
            rows.append(
                f"| {wind:g} | {method} | {len(ms)} | "
                f"{sum(m['collisions'] > 0 for m in ms)} | "
                f"{sum(m['fallbacks'] for m in ms)} ({sum(m['fallbacks'] > 0 for m in ms)}) | "
                f"{sum(m['recoveries'] for m in ms) / len(ms):.2f} | "
                f"{np.mean(conv) if conv else float('nan'):.2f} ({len(conv)}/{len(uav)}) | "
                f"{np.mean([u['orbital_length_m'] for u in uav]):.2f} | "
                f"{np.mean([u['rms_m'] for u in uav]):.3f} | "
                f"{min(clearances):.3f} | "
                f"{min(m['min_separation_m'] for m in ms):.3f} | "
                f"{np.median([m['solve_time_ms']['mean'] for m in ms]):.2f} | "
                f"{bad_share:.2%}{not_ok} |"
            )
        sections.append((name, t, rows))
    lines = [
        "# The rigid-body plant: RotorPy (generated by `benchmarks/experiments.py rotorpy-paper`"
        " and `rotorpy-swap`)",
        "",
        "The true vehicle is RotorPy's multirotor, commanded through its attitude and thrust",
        "interface; the controller keeps the paper's eq. 1 as its model (docs/world.md).",
        "Wind: Ornstein-Uhlenbeck gusts of the given std per axis (m/s), time constant 2 s,",
        "mean 0, acting through RotorPy's own drag. Per cell: collisions (runs with a",
        "contact), brakes (runs), recoveries per run, mean convergence time over the UAVs",
        "that converged, mean orbital length and RMS error per UAV, the smallest",
        "obstacle clearance and UAV separation, the median of the runs' mean solve time",
        "per UAV-step, and the share of solver steps that were not OK.",
        "",
        "<!-- readings -->",
        "",
    ]
    for name, t, rows in sections:
        lines += [
            f"## {name}",
            "",
            f"Command: `{t.get('command', 'benchmarks/experiments.py ' + name)}`; paired",
            f"differences and per-encounter rates in `docs/experiments/{name}/`.",
            _timing_line(t) if t else "",
            "",
            "| wind std (m/s) | method | runs | collisions (runs) | brakes (runs) "
            "| recoveries/run | convergence s (converged) | length m | RMS m "
            "| min clearance m | min separation m | solve ms | steps not OK |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
            *rows,
            "",
        ]
    path = DOCS / "experiments" / "rotorpy.md"
    text = "\n".join(lines)
    if path.exists():
        old = path.read_text()
        start, end = old.find("<!-- readings -->"), old.find("\n## ")
        if start >= 0 and end > start:  # keep the hand-written readings
            text = text.replace("<!-- readings -->\n", old[start:end].rstrip() + "\n")
    atomic_write_bytes(path, text.encode())
    return path


# ------------------------------------------------------------------- delta
DELTA_PARTS = (
    ("delta", "matched (the tracker's own model)"),
    ("delta-unmatched", "twice as unpredictable as assumed"),
    ("delta-soft", "matched, soft barrier (g_min 0.1)"),
)
SHORT = {"delta": "matched", "delta-unmatched": "2x unpredictable", "delta-soft": "soft barrier"}


def _delta_runs(name: str, out: Path) -> list[dict] | None:
    path = out / name / "runs.jsonl"
    return _records(out / name) if path.exists() else None


def _delta_rows(records: list[dict]) -> dict[float, dict]:
    """Per delta: run counts, per-encounter rates and the stage-0 probabilities."""
    from ccmpc.analysis.encounters import CALIBRATION_BINS
    from ccmpc.analysis.stats import wilson_interval

    edges = np.asarray(CALIBRATION_BINS)
    out: dict[float, dict] = {}
    for r in records:
        d = float(r["params"]["controller.delta"])
        m = r["metrics"]
        row = out.setdefault(
            d,
            {
                "runs": 0,
                "braked": 0,
                "recoveries": 0,
                "encounters": 0,
                "collided": 0,
                "collided_nominal": 0,
                "failed_encounters": 0,
                "failed_collided": 0,
                "entered": 0,
                "samples": 0,
                "above_delta": 0,
                "violations": 0,
                "predicted": 0.0,
                "calibration": [],
            },
        )
        cal = np.asarray(m["calibration"], dtype=float)
        row["runs"] += 1
        row["braked"] += int(m["fallbacks"] > 0)
        row["recoveries"] += int(m["recoveries"])
        if m["fallbacks"] > 0 or m["status"] == "numerical_failure":  # the solver failed:
            row["failed_encounters"] += int(m["encounters"])  # reported apart, not in the rate
            row["failed_collided"] += int(m["encounters_with_collision"])
        else:
            row["encounters"] += int(m["encounters"])
            row["collided"] += int(m["encounters_with_collision"])
        during = m["collision_steps_during"]
        row["collided_nominal"] += int(during["nominal"] > 0)
        row["entered"] += int(cal[:, 1].sum() > 0)  # the truth entered the half-space
        row["samples"] += int(cal[:, 0].sum())
        row["above_delta"] += int(cal[edges[:-1] >= d - 1e-15, 0].sum())
        row["violations"] += int(cal[:, 1].sum())
        row["predicted"] += float(cal[:, 2].sum())
        row["calibration"].append(m["calibration"])
    for row in out.values():
        row["collided_wilson"] = wilson_interval(row["collided"], row["encounters"])
        row["entered_wilson"] = wilson_interval(row["entered"], row["runs"])
    return out


def delta_report(folder: Path, timing: dict) -> None:
    """docs/validation.md from the matched and (if run) unmatched delta sweeps."""
    from ccmpc.analysis.calibration import calibration_curve

    out = folder.parent
    parts = []
    for name, label in DELTA_PARTS:
        records = _delta_runs(name, out)
        if records:
            timings = DOCS / "experiments" / name / "timing.json"
            t = _first_full(json.loads(timings.read_text())) if timings.exists() else {}
            parts.append((name, label, _delta_rows(records), t))
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 7.2))
    tables = []
    for name, label, rows, t in parts:
        j = [n for n, _ in DELTA_PARTS].index(name)  # fixed colour and offset per part
        colour = ("tab:blue", "tab:red", "tab:grey")[j]
        pooled = calibration_curve([c for r in rows.values() for c in r["calibration"]])
        x, y, lo, hi, zx, zy = [], [], [], [], [], []
        cal_lines = []
        for b in pooled:
            if not b["samples"]:
                continue
            xm = max(b["mean_predicted"], 1e-8)
            # with no violation every resample gives 0: the Wilson bound is the upper bound
            boot = b["run_bootstrap95"][0] is not None and b["violations"] > 0
            blo, bhi = b["run_bootstrap95"] if boot else b["wilson95"]
            cal_lines.append(
                f"| {label} | [{b['bin'][0]:g}, {b['bin'][1]:g}) | {b['samples']} "
                f"({b['runs_with_samples']}) | {b['mean_predicted']:.3g} | "
                f"{b['violations']} | {b['empirical_frequency']:.3g} | [{blo:.2g}, {bhi:.2g}] |"
            )
            if b["violations"]:
                f = b["empirical_frequency"]
                x.append(xm * (0.94, 1.0, 1.06)[j])
                y.append(f)
                lo.append(f - max(blo, f * 1e-3))
                hi.append(bhi - f)
            else:
                zx.append(xm * (0.94, 1.0, 1.06)[j])
                zy.append(bhi)
        ax.errorbar(
            x,
            y,
            yerr=[lo, hi],
            fmt="o",
            color=colour,
            capsize=3,
            label=f"{SHORT[name]}: frequency, run-bootstrap 95 %",
        )
        if zx:
            ax.scatter(
                zx,
                zy,
                marker="v",
                facecolors="none",
                edgecolors=colour,
                label=f"{SHORT[name]}: no violation, Wilson upper 95 %",
            )
        deltas = sorted(rows)
        for k, (key, what, marker) in enumerate(
            (
                ("collided", "collided (per encounter)", "o"),
                ("entered", "entered the half-space", "s"),
            )
        ):
            num = [rows[d][key] for d in deltas]
            den = [rows[d]["encounters" if key == "collided" else "runs"] for d in deltas]
            rate = [a / b if b else np.nan for a, b in zip(num, den, strict=True)]
            w = [rows[d][f"{key}_wilson"] for d in deltas]
            xs = [d * (1 + 0.06 * (2 * j + k - 2.5)) for d in deltas]
            shown = [max(r, 1e-4) for r in rate]
            below = [v - max(a, 1e-4) for v, (a, _) in zip(shown, w, strict=True)]
            above = [b - v for v, (_, b) in zip(shown, w, strict=True)]
            bx.errorbar(
                xs,
                shown,
                yerr=[below, above],
                fmt=marker,
                color=colour,
                mfc="white" if k else colour,
                capsize=3,
                label=f"{SHORT[name]}: {what}",
            )
        table = []
        for d in deltas:
            r = rows[d]
            clo, chi = r["collided_wilson"]
            elo, ehi = r["entered_wilson"]
            table.append(
                f"| {label} | {d:g} | {r['runs']} | {r['braked']} | {r['recoveries']} | "
                f"{r['collided']}/{r['encounters']} [{clo:.2g}, {chi:.2g}] "
                f"({r['collided_nominal']} nominal) | "
                f"{r['failed_collided']}/{r['failed_encounters']} | "
                f"{r['entered']}/{r['runs']} [{elo:.2g}, {ehi:.2g}] | "
                f"{r['above_delta'] / r['samples']:.2%} | "
                f"{r['violations']} / {r['predicted']:.0f} |"
            )
        tables.append((name, label, table, cal_lines, t))
    ax.plot([1e-8, 1], [1e-8, 1], "k--", lw=1, label="y = x")
    ax.set(
        xscale="log",
        yscale="log",
        xlim=(5e-9, 1.5),
        ylim=(1e-6, 1.5),
        xlabel="predicted stage-0 violation probability (bin mean, all deltas pooled)",
        ylabel="frequency of the true position in the violating half-space",
        title="calibration of the stage-0 probability",
    )
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=2)
    bx.plot([1e-3, 0.1], [1e-3, 0.1], "k:", lw=1, label="rate = delta")
    bx.set(
        xscale="log",
        yscale="log",
        ylim=(1e-4, 1.5),
        xlabel="delta",
        ylabel="rate (Wilson 95 %; 0 drawn at 1e-4)",
        title="per encounter (one per run) against delta",
    )
    bx.grid(alpha=0.3, which="both")
    bx.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=2)
    fig.tight_layout()
    figure = DOCS / "figures" / "delta_calibration.png"
    fig.savefig(figure, dpi=120)
    plt.close(fig)
    return _validation_markdown(tables)


def _validation_markdown(tables: list) -> Path:
    header = (
        "| obstacles | delta | runs | runs braked | recoveries | collided encounters, "
        "solver ok [Wilson 95 %] | collided encounters, braked runs "
        "| runs whose truth entered the half-space [Wilson 95 %] "
        "| stage-0 samples with p >= delta | violations / predicted |"
    )
    lines = [
        "# Validation of the chance constraint: delta calibration",
        "",
        "(The tables and the figure are generated by `python benchmarks/experiments.py delta`",
        "and `python benchmarks/experiments.py delta-unmatched`; the text around them is",
        "written by hand from them. The earlier version of this page compared collisions",
        "per UAV-step of the paper scenario with delta, which is not what delta bounds;",
        "it is kept in git history.)",
        "",
        "<!-- readings -->",
        "",
        "## Commands",
        "",
    ]
    for name, label, _, _, t in tables:
        lines += [
            f"* {label}: `{t.get('command', 'benchmarks/experiments.py ' + name)}`",
            f"  ({_timing_line(t) if t else 'timing not recorded'})",
        ]
        if t.get("note"):
            lines.append(f"  Note: {t['note']}.")
    lines += [
        "",
        "## Per delta",
        "",
        "One encounter per run (the obstacle within 1 m of clearance). `collided`: the",
        "clearance reached 0 (the true sphere and the UAV touched), over the runs whose",
        "solver never braked; in parentheses those during nominal control (over all",
        "runs); the braked runs' encounters are counted apart. `entered`: runs in",
        "which the true relative position lay in the predicted violating half-space at",
        "some step. `p >= delta`: the share of",
        "stage-0 samples (steps of the run) whose predicted violation probability was at",
        "least delta, i.e. the executed stage did not keep the chance constraint (the",
        "barrier is soft). Violations / predicted: violating samples against the sum of",
        "the samples' predicted probabilities (what a calibrated prediction expects).",
        "",
        header,
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for _, _, table, _, _ in tables:
        lines += table
    lines += [
        "",
        "![calibration and per-encounter rates](figures/delta_calibration.png)",
        "",
        "## Calibration bins (all deltas pooled)",
        "",
        "Samples are UAV-obstacle steps (in parentheses: runs contributing). The interval",
        "is the bootstrap over whole runs (a run's samples are consecutive steps of one",
        "encounter; see docs/statistics.md).",
        "",
        "| obstacles | bin | samples (runs) | mean predicted | violations | frequency "
        "| run bootstrap 95 % |",
        "|---|---|---|---|---|---|---|",
    ]
    for _, _, _, cal, _ in tables:
        lines += cal
    lines.append("")
    path = DOCS / "validation.md"
    text = "\n".join(lines)
    if path.exists() and "<!-- readings -->" in text:
        old = path.read_text()
        start, end = old.find("<!-- readings -->"), old.find("## Commands")
        if start >= 0 and end > start:  # keep the hand-written readings
            text = text.replace("<!-- readings -->\n", old[start:end].rstrip() + "\n")
    atomic_write_bytes(path, text.encode())
    return path


def _extension_text(timing: dict) -> str:
    """The extension sweeps that ran runs (more seeds for part of the grid)."""
    return "".join(
        f" More seeds: `{more['command']}`, {more['ran']} runs in {more['sweep_s']:.0f} s "
        f"({more['runs_per_minute']:.1f} runs/min)."
        for more in timing.get("extensions", ())
        if "runs_per_minute" in more
    )


def _timing_line(timing: dict) -> str:
    if "runs_per_minute" in timing:
        line = (
            f"Sweep: {timing['grid']} runs, {timing['ran']} run in this invocation in "
            f"{timing['sweep_s']:.0f} s ({timing['runs_per_minute']:.1f} runs/min on "
            "this 2-core machine)."
        )
    else:
        line = f"Sweep: {timing.get('grid', '?')} runs, all already done (resumed)."
    # "provenance": a hand-written line in timing.json saying where runs that this
    # invocation did not make come from (a store assembled from two sweeps)
    extra = f" {timing['provenance']}" if timing.get("provenance") else ""
    return line + _extension_text(timing) + extra


def _first_full(timings: list[dict]) -> dict:
    """The invocation that ran the runs (the first with runs per minute), else the last,
    with the first invocation's timing of each extension sweep that ran runs."""
    first = dict(next((t for t in timings if "runs_per_minute" in t), timings[-1]))
    seen: dict[str, dict] = {}
    for t in timings:
        for more in t.get("extensions", ()):
            if "runs_per_minute" in more:
                seen.setdefault(more["command"], more)
    if seen:
        first["extensions"] = list(seen.values())
    return first


def refresh_braked(name: str, out: Path, workers: int, where: dict[str, str]) -> dict:
    """Re-run, with this checkout's code, the runs of ``OUT/NAME/runs.jsonl`` that braked
    (``fallbacks`` > 0; those of the cells matching ``where`` only), and put their new
    records in place of the old ones (the file rewritten atomically).

    For a fix that changes only what happens once a run has braked or was about to
    (session 7: the first Newton iterations no longer refused at t = 0), a run that
    never braked is the same bit for bit under the new code, so this gives the
    store a full re-run would give, at the cost of the braked runs only.
    """
    from multiprocessing import get_context

    from ccmpc.sweep.runner import execute_run

    path = out / name / "runs.jsonl"
    records = _records(out / name)

    def selected(r: dict) -> bool:
        return r["metrics"]["fallbacks"] > 0 and all(
            str(r["params"].get(k)) == v for k, v in where.items()
        )

    chosen = [i for i, r in enumerate(records) if selected(r)]
    specs = [
        {**{k: records[i][k] for k in ("scenario", "scenario_hash", "method", "seed",
                                          "duration_s")},
         "params": sorted(records[i]["params"].items()), "duration": records[i]["duration_s"]}
        for i in chosen
    ]  # fmt: skip
    start = time.perf_counter()
    with get_context("spawn").Pool(workers) as pool:
        fresh = pool.map(execute_run, specs, chunksize=1)
    for i, record in zip(chosen, fresh, strict=True):
        records[i] = record
    text = "".join(json.dumps(r, sort_keys=True) + "\n" for r in records)
    atomic_write_bytes(path, text.encode())
    still = sum(r["metrics"]["fallbacks"] > 0 for r in fresh)
    return {"refreshed": len(chosen), "still_braked": still, "where": where,
            "seconds": time.perf_counter() - start}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("experiment", choices=sorted(EXPERIMENTS))
    parser.add_argument("--runs", type=int, default=None, help="seeds per grid point")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument(
        "--noise",
        default=None,
        help="the noise levels (std, comma-separated) instead of the experiment's own",
    )
    parser.add_argument("--out", default="runs/experiments")
    parser.add_argument(
        "--report-only",
        action="store_true",
        help="rewrite the markdown and the figure from the finished sweep and summary",
    )
    parser.add_argument(
        "--refresh-braked",
        action="store_true",
        help="re-run with this code the runs that braked (see refresh_braked), then report",
    )
    parser.add_argument(
        "--where",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="with --refresh-braked: only the cells with this setting (repeatable)",
    )
    ns = parser.parse_args(argv)
    runs = ns.runs or EXPERIMENTS[ns.experiment]["runs"]
    timing_path = DOCS / "experiments" / ns.experiment / "timing.json"
    previous = json.loads(timing_path.read_text()) if timing_path.exists() else []
    if ns.refresh_braked:
        where = dict(w.split("=", 1) for w in ns.where)
        done = refresh_braked(ns.experiment, Path(ns.out), ns.workers, where)
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                                text=True, cwd=ROOT).stdout.strip()  # fmt: skip
        done["command"] = "python benchmarks/experiments.py " + " ".join(argv or sys.argv[1:])
        done["code"] = commit
        print(f"refreshed {done['refreshed']} braked runs in {done['seconds']:.0f} s, "
              f"{done['still_braked']} still brake")  # fmt: skip
        refreshes = DOCS / "experiments" / ns.experiment / "refreshed.json"
        old = json.loads(refreshes.read_text()) if refreshes.exists() else []
        atomic_write_bytes(refreshes, json.dumps([*old, done], indent=1).encode())
        _ccmpc("summarize", str(Path(ns.out) / ns.experiment), "--out",
               str(DOCS / "experiments" / ns.experiment))  # fmt: skip
        ns.report_only = True
    if ns.report_only:
        if not previous:
            raise SystemExit(f"{timing_path}: no finished run of {ns.experiment} to report")
        folder, timing = Path(ns.out) / ns.experiment, _first_full(previous)
    else:
        if ns.noise:
            spec = EXPERIMENTS[ns.experiment]
            spec["sets"] = [
                f"{NOISE}={ns.noise}" if s.startswith(NOISE) else s for s in spec["sets"]
            ]
        # the extensions belong to the experiment's own seeds and noise levels: a run
        # with --runs or --noise (a smoke test, another study) leaves them out
        extend = ns.runs is None and not ns.noise
        folder, timing = run_experiment(ns.experiment, runs, ns.workers, Path(ns.out), extend)
        atomic_write_bytes(timing_path, json.dumps([*previous, timing], indent=1).encode())
    reports = {
        "table2": table2_report,
        "claim": claim_report,
        "claim-baselines": lambda folder, timing: claim_report(folder, timing, "claim-baselines"),
        "communication": lambda folder, timing: variant_report(folder, timing, "communication"),
        "communication-lossy": lambda folder, timing: variant_report(
            folder, timing, "communication-lossy"
        ),
        "delta": delta_report,
        "delta-unmatched": delta_report,
        "delta-soft": delta_report,
        "rotorpy-paper": rotorpy_report,
        "rotorpy-swap": rotorpy_report,
    }
    written = reports[ns.experiment](folder, timing)
    print(f"wrote {written or f'docs/experiments/{ns.experiment}.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
