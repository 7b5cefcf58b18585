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
  dynamic-obstacle scenario, shortened to 18 s (it holds both encounters,
  which end by about 15.4 s; the convergence time, at about 23 s, is
  therefore not measured), with the formation's offsets scaled by 1.0, 0.6
  and 0.4 (UAV spacing 1.24, 0.74 and 0.50 m), measurement noise 0.03 and 0.2
  (position and velocity std), the Kalman estimate and the raw readings
  (``sensing.estimate = raw``), CCMPC against deterministic MPC on 20 paired
  seeds per cell. Writes ``docs/experiments/claim.md`` and
  ``docs/figures/claim_paired.png``: per cell, the paired difference
  deterministic - CCMPC of the team's min clearance, RMS error and input
  total variation with 95 % t intervals, and each method's collision-free
  rate.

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
        "methods": "ccmpc,deterministic",
        "sets": [
            "formation.offset_scale=1.0,0.6,0.4",
            f"{NOISE}=0.03,0.2",
            "sensing.estimate=kalman,raw",
        ],
        "duration": "18",  # both encounters end by 15.4 s (seed 1); convergence is at ~23 s
        "runs": 20,
    },
    "delta": {
        "scenario": "delta-calibration",
        "methods": "ccmpc",
        "sets": ["delta=0.001,0.003,0.01,0.03,0.1"],
        "duration": None,
        "runs": 200,
    },
    "delta-unmatched": {  # the obstacles twice as unpredictable as the tracker assumes
        "scenario": "delta-calibration",
        "methods": "ccmpc",
        "sets": ["delta=0.001,0.003,0.01,0.03,0.1", "obstacles.acceleration_std_scale=2"],
        "duration": None,
        "runs": 100,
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


def run_experiment(name: str, runs: int, workers: int, out: Path) -> tuple[Path, dict]:
    """The sweep and its summary; returns (sweep folder, timing)."""
    spec = EXPERIMENTS[name]
    folder = out / name
    args = ["sweep", spec["scenario"], "--runs", str(runs), "--methods", spec["methods"]]
    for s in spec["sets"]:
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
CLAIM_METRICS = (
    ("min_clearance_m", "min clearance (m)"),
    ("rms_m", "RMS error (m)"),
    ("input_total_variation_per_s", "input total variation (1/s)"),
)


def _cell_label(params: dict) -> str:
    return (
        f"x{params['formation.offset_scale']:g} / {params['noise.position_std']:g} / "
        f"{params['sensing.estimate']}"
    )


def claim_report(folder: Path, timing: dict) -> None:
    paired = json.loads((DOCS / "experiments" / "claim" / "paired.json").read_text())
    enc = json.loads((DOCS / "experiments" / "claim" / "encounters.json").read_text())
    success = {}
    for g in enc["groups"]:
        for m in g["methods"]:
            success[(_cell_label(g["params"]), m["method"])] = m
    cells, table = [], []
    for g in paired["groups"]:
        label = _cell_label(g["params"])
        for comp in g["comparisons"]:
            diffs = {(d["metric"], d["uav"]): d for d in comp["differences"]}
            row = {"label": label}
            for metric, _ in CLAIM_METRICS:
                row[metric] = diffs.get((metric, "team"))
            cells.append(row)
            parts = []
            for metric, _ in CLAIM_METRICS:
                d = row[metric]
                if d is None or d["mean"] is None:
                    parts.append("-")
                else:
                    lo, hi = d["ci95"]
                    parts.append(f"{d['mean']:+.3g} [{lo:+.2g}, {hi:+.2g}] ({_winner(d)})")
            sc = success.get((label, "ccmpc"))
            sd = success.get((label, "deterministic"))
            table.append(
                f"| {label} | {comp['used_pairs']}/{comp['pairs']} | "
                + " | ".join(parts)
                + f" | {_rate(sc)} | {_rate(sd)} |"
            )
    _paired_figure(cells, DOCS / "figures" / "claim_paired.png")
    lines = [
        "# The paper's claim where it can appear (generated by `benchmarks/experiments.py claim`)",
        "",
        f"Command: `{timing['command']}`, then `ccmpc summarize` into",
        "`docs/experiments/claim/` (every metric per UAV and team, per-encounter rates).",
        _timing_line(timing),
        "",
        "Cell: offset scale / measurement noise std / estimate. Paired difference",
        "deterministic - CCMPC on the same seeds (team values; pairs in which either run",
        "braked or failed numerically left out, `used/pairs`), mean [95 % t], and the",
        "verdict (`ccmpc`, `deterministic` or `no difference shown`). Higher clearance is",
        "better, lower RMS and input variation are better. Collision-free runs per method,",
        "Wilson 95 %.",
        "",
        "| cell | used/pairs | min clearance | RMS | input TV | CCMPC collision-free "
        "| deterministic collision-free |",
        "|---|---|---|---|---|---|---|",
        *table,
        "",
        "![paired differences](../figures/claim_paired.png)",
        "",
    ]
    atomic_write_bytes(DOCS / "experiments" / "claim.md", "\n".join(lines).encode())


def _winner(d: dict) -> str:
    """The better method of a paired row (reference = ccmpc, method = deterministic)."""
    return {"reference": "ccmpc", "method": "deterministic"}.get(
        d.get("verdict"), "no difference shown"
    )


def _rate(m: dict | None) -> str:
    if m is None:
        return "-"
    a = m["all_runs"]
    lo, hi = a["success_wilson95"]
    braked = m["solver_failed"]["braked"]
    return f"{a['runs_without_collision']}/{a['runs']} [{lo:.0%}, {hi:.0%}], {braked} braked"


def _paired_figure(cells: list[dict], path: Path) -> None:
    fig, axes = plt.subplots(1, len(CLAIM_METRICS), figsize=(11, 0.45 * len(cells) + 1.6),
                             sharey=True)  # fmt: skip
    ys = list(range(len(cells)))
    for ax, (metric, title) in zip(axes, CLAIM_METRICS, strict=True):
        for y, cell in zip(ys, cells, strict=True):
            d = cell[metric]
            if d is None or d["mean"] is None:
                continue
            lo, hi = d["ci95"]
            colour = {"ccmpc": "tab:blue", "deterministic": "tab:red"}.get(_winner(d), "grey")
            ax.errorbar(d["mean"], y, xerr=[[d["mean"] - lo], [hi - d["mean"]]], fmt="o",
                        color=colour, capsize=3)  # fmt: skip
        ax.axvline(0.0, color="black", lw=0.8)
        ax.set_title(f"{title}\ndeterministic - CCMPC", fontsize=9)
        ax.grid(alpha=0.3)
    axes[0].set_yticks(ys)
    axes[0].set_yticklabels([c["label"] for c in cells], fontsize=8)
    axes[0].set_ylabel("offset scale / noise std / estimate")
    fig.suptitle("Paired differences, 95 % t (blue: CCMPC better, red: deterministic better)",
                 fontsize=10)  # fmt: skip
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _timing_line(timing: dict) -> str:
    if "runs_per_minute" in timing:
        return (
            f"Sweep: {timing['grid']} runs, {timing['ran']} run in this invocation in "
            f"{timing['sweep_s']:.0f} s ({timing['runs_per_minute']:.1f} runs/min on "
            "this 2-core machine)."
        )
    return f"Sweep: {timing.get('grid', '?')} runs, all already done (resumed)."


def _first_full(timings: list[dict]) -> dict:
    """The invocation that ran the runs (the first with runs per minute), else the last."""
    return next((t for t in timings if "runs_per_minute" in t), timings[-1])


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
    ns = parser.parse_args(argv)
    runs = ns.runs or EXPERIMENTS[ns.experiment]["runs"]
    timing_path = DOCS / "experiments" / ns.experiment / "timing.json"
    previous = json.loads(timing_path.read_text()) if timing_path.exists() else []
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
        folder, timing = run_experiment(ns.experiment, runs, ns.workers, Path(ns.out))
        atomic_write_bytes(timing_path, json.dumps([*previous, timing], indent=1).encode())
    {"table2": table2_report, "claim": claim_report}[ns.experiment](folder, timing)
    print(f"wrote docs/experiments/{ns.experiment}.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
