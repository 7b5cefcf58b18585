"""The named experiments: each one resumable sweep, its statistics, a page and figures.

Usage::

    python benchmarks/experiments.py NAME [--runs K] [--workers 2] [--out runs/experiments]
    python benchmarks/experiments.py NAME --report-only [--out DIR]
    python benchmarks/experiments.py NAME --update-docs
    python benchmarks/experiments.py claim --refresh-braked [--where KEY=VALUE]

Each experiment is one ``ccmpc sweep`` (Dask, resumable: rerunning the same
command skips the runs already in ``OUT/NAME/runs.jsonl``) followed by
``ccmpc summarize`` (paired differences, collisions per encounter, calibration)
into the same folder; this script then writes the experiment's page (markdown
tables) and its figures.

Where the files go:

* by default everything stays under ``--out`` (``runs/experiments``):
  ``OUT/NAME/`` holds ``runs.jsonl``, the summaries (``paired.json``,
  ``encounters.json``, ``calibration.json``, ``statistics.md``,
  ``calibration.png``) and ``timing.json`` (the sweep command, its wall time,
  the commit, CPU model and cores); ``OUT/PAGE.md`` is the page and
  ``OUT/figures/`` its figures. Nothing under ``docs/`` or ``data/`` is touched;
* with ``--update-docs`` the same, and then the committed copies are
  refreshed: the summaries' JSON and ``timing.json`` go to
  ``data/experiments/NAME/``, the page to ``docs/results/experiments/PAGE.md``
  and the figures to ``docs/figures/``.

PAGE is the experiment's name, except that ``delta``, ``delta-unmatched`` and
``delta-soft`` share ``delta.md`` and ``rotorpy-paper`` and ``rotorpy-swap``
share ``rotorpy.md`` (each page reads every part whose sweep is under OUT).

The experiments:

* ``table2``: Zhu & Alonso-Mora's Table II in kind. Two UAVs swap positions
  head-on (``swap-2``, 15 s, the swap from 1 s to 9 s), 50 seeds at each of
  three measurement-noise levels (position and velocity std together: 0.03,
  0.09 (the paper's), 0.2), five methods. Success = a run without collision;
  rate per run with its Wilson 95 % interval, and the runs whose solver
  braked or whose contact happened while it was recovering or braking apart.
  Figure ``table2_success.png``.
* ``claim``: the paper's claim where it can appear. The paper's
  dynamic-obstacle scenario, shortened to 28 s (it holds both encounters,
  which end by about 15.4 s, and the formation's convergence at 22-24 s with
  the 3 s it must hold), with the formation's offsets scaled by 1.0, 0.6 and
  0.4 (UAV spacing 1.24, 0.74 and 0.50 m), measurement noise 0.03 and 0.2
  (position and velocity std), the Kalman estimate and the raw readings
  (``sensing.estimate = raw``); CCMPC, deterministic MPC, ORCA and the
  potential field on 20 paired seeds per cell, extended to 40. Per cell, the
  paired difference method - CCMPC of the team's Table 1 metrics and
  oscillation measures with 95 % t intervals, and each method's
  collision-free rate; figures ``claim_paired*.png``.
* ``claim-baselines``: the claim's deciding cells with the baselines that
  isolate it (deterministic-matched, deterministic-squared).
* ``communication``: shared plans against shared estimates (the
  ``[communication]`` table's ``neighbours``) at the three spacings, CCMPC
  and deterministic MPC; besides the method - CCMPC table, the paired
  difference plan - estimate per method and spacing.
* ``communication-lossy``: shared plans at spacing 0.6 with message delays of
  0, 0.1 and 0.3 s and losses of 0 and 50 %; each setting against the
  lossless, undelayed one, paired per method.
* ``delta``, ``delta-unmatched``, ``delta-soft``: the chance constraint's
  calibration on ``delta-calibration`` (the tracker's own obstacle model, the
  obstacles twice as unpredictable as it assumes, and the barrier relaxed
  below g = 0.1); figure ``delta_calibration.png``.
* ``rotorpy-paper``, ``rotorpy-swap``: the paper scenario and the circle swap
  with RotorPy's rigid body as the plant, with and without gusts.
* ``risk``: where uncertainty matters (see ``benchmarks/risk_study.py``): the
  risk-performance frontiers of CCMPC (delta), deterministic MPC (d_safe) and
  deterministic-matched on four scenarios, the speed-aware method on
  ``fast-obstacles`` (50 paired seeds at the defaults) and the risk relaxation on the
  claim grid's raw-reading cells (40 seeds); the page ``risk.md`` and the figure
  ``risk_frontier_SCENARIO.png``. ``--runs`` sets the frontiers' seeds (default: 5, then 10).
* ``grid``: the horizon's grid (``controller.steps`` = 100, 50, 25, 20 over the
  same 1 s horizon) on four scenarios, paired on the seeds; one sweep per
  scenario in ``OUT/grid/SCENARIO/`` (see ``benchmarks/grid_study.py``), the
  page ``grid.md`` and the figure ``grid_frontier.png``.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt

import grid_study
import risk_study
from ccmpc.analysis.metrics import RunMetrics
from ccmpc.analysis.paired import METRICS, metric_value, paired_difference, run_state
from ccmpc.files import atomic_write_bytes
from provenance import provenance, recorded_path, shown

ROOT = Path(__file__).resolve().parents[1]
NOISE = "noise.position_std+noise.velocity_std"
#: the files of ``ccmpc summarize`` (and this script's timing record) that
#: --update-docs copies to data/experiments/NAME/
SUMMARY_FILES = (
    "paired.json",
    "encounters.json",
    "calibration.json",
    "timing.json",
    "refreshed.json",
    "risk.json",
)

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
        # convergence needs 3 s held inside 0.2 m, so 28 s measures it
        "duration": "28",
        "runs": 20,
        # more seeds where differences sat inside their intervals at 20: first the
        # Kalman cells of the two MPC methods, then the whole grid, seeds 21-40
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
    "communication": {  # shared plans at the spacings where the claim's margins interfere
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
        # intervals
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
    "risk": {  # several sweeps, each its own folder (risk_study.run_study)
        "scenario": None,
        "methods": None,
        "sets": [],
        "duration": None,
        "runs": 10,
    },
    "grid": {  # one sweep per scenario of grid_study.SCENARIOS, each its own folder
        "scenario": None,
        "methods": "ccmpc",
        "sets": grid_study.sweep_sets(),
        "duration": None,
        "runs": 20,
    },
}


#: the page an experiment's report writes (several experiments share one)
PAGES = {
    **{name: name for name in EXPERIMENTS},
    "delta-unmatched": "delta",
    "delta-soft": "delta",
    "rotorpy-paper": "rotorpy",
    "rotorpy-swap": "rotorpy",
}


@dataclass(frozen=True)
class Outputs:
    """Where one invocation writes its sweeps, pages, figures and committed copies.

    Attributes:
        sweeps: the folder of the sweep folders (``--out``); ``sweeps/NAME/`` holds
            ``runs.jsonl``, the summaries and ``timing.json``.
        pages: the folder of the experiments' pages (``PAGE.md``).
        figures: the folder of the figures.
        data: the folder of the committed summaries (``data/experiments``), or
            None when the committed copies are left alone.
        docs: whether the pages are the documentation site's (their links then
            point at the site's pages).
    """

    sweeps: Path
    pages: Path
    figures: Path
    data: Path | None
    docs: bool

    def figure_link(self, figure: str) -> str:
        """The link from a page to ``figure`` (a file name in ``figures``)."""
        return f"../../figures/{figure}" if self.docs else f"figures/{figure}"

    def summaries_of(self, name: str) -> str:
        """Where a page says the summaries of experiment ``name`` are."""
        if self.data is not None:
            return f"data/experiments/{name}/"
        return f"{shown(self.sweeps / name)}/"

    def site_page(self, title: str, page: str) -> str:
        """A reference to a page of the documentation (``page`` relative to docs/):
        a relative link on the site's pages, else the file's path."""
        return f"[{title}](../../{page})" if self.docs else f"{title} (docs/{page})"


def outputs(out: Path, update_docs: bool) -> Outputs:
    """The destinations for ``--out`` (the sweep folders) and ``--update-docs``."""
    if update_docs:
        return Outputs(
            sweeps=out,
            pages=ROOT / "docs" / "results" / "experiments",
            figures=ROOT / "docs" / "figures",
            data=ROOT / "data" / "experiments",
            docs=True,
        )
    return Outputs(sweeps=out, pages=out, figures=out / "figures", data=None, docs=False)


def committed_folders() -> tuple[Path, Path]:
    """The folders only --update-docs may write: docs/ and data/ of this repository."""
    return ROOT / "docs", ROOT / "data"


def writes_committed_files(out: Path) -> bool:
    """Whether a sweep folder under ``out`` would lie inside docs/ or data/."""
    resolved = out.resolve()
    return any(resolved.is_relative_to(folder.resolve()) for folder in committed_folders())


def copy_summaries(name: str, dest: Outputs) -> list[Path]:
    """With --update-docs: the sweep's summaries and timing record into
    ``data/experiments/NAME/``; returns the files written."""
    if dest.data is None:
        return []
    source, target = dest.sweeps / name, dest.data / name
    written = []
    parts = [Path(s) for s in grid_study.SCENARIOS] if name == "grid" else []
    for part in [Path(), *parts]:
        for file in SUMMARY_FILES:
            if (source / part / file).exists():
                (target / part).mkdir(parents=True, exist_ok=True)
                shutil.copyfile(source / part / file, target / part / file)
                written.append(target / part / file)
    return written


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
    shown = [*args[:-1], recorded_path(folder, "--out")]  # no machine's folders recorded
    timing = {"command": "ccmpc " + " ".join(shown), "wall_s": wall, "machine": machine()}
    if match:
        total, done, ran, seconds = match.groups()
        timing.update(grid=int(total), already_done=int(done), ran=int(ran), sweep_s=float(seconds))
        if int(ran):
            timing["runs_per_minute"] = 60.0 * int(ran) / float(seconds)
    return timing


def machine() -> dict:
    """The commit, CPU model and cores a sweep ran on (for its timing record)."""
    record = provenance()
    return {key: record[key] for key in ("commit", "dirty", "cpu_model", "cores")}


def run_experiment(
    name: str, runs: int, workers: int, out: Path, extend: bool = True
) -> tuple[Path, dict]:
    """The sweep (then, with ``extend``, the spec's ``extend`` sweeps: more seeds for
    part of the grid, into the same store) and its summary in the sweep folder;
    returns (sweep folder, timing)."""
    spec = EXPERIMENTS[name]
    folder = out / name
    timing = _sweep(spec, runs, spec["methods"], spec["sets"], workers, folder)
    extensions = [
        _sweep(spec, more["runs"], more["methods"], more["sets"], workers, folder)
        for more in (spec.get("extend", ()) if extend else ())
    ]
    if extensions:
        timing["extensions"] = extensions
    summarize(folder)
    return folder, timing


def run_grid(runs: int, workers: int, out: Path) -> tuple[Path, dict]:
    """The grid study's sweeps (one per scenario, into ``OUT/grid/SCENARIO``) and
    their summaries; returns (``OUT/grid``, timing)."""
    spec = EXPERIMENTS["grid"]
    folder = out / "grid"
    path = folder / "timing.json"
    previous = json.loads(path.read_text()) if path.exists() else []
    timing: dict = {"parts": {}}

    def sweep(scenario: str, seeds: int, part: Path) -> dict:
        done = _sweep({**spec, "scenario": scenario}, seeds, spec["methods"], spec["sets"],
                      workers, part)  # fmt: skip
        # recorded after every sweep: a study stopped part-way still has its page
        timing["parts"].setdefault(scenario, []).append(done)
        atomic_write_bytes(path, json.dumps([*previous, timing], indent=1).encode())
        return done

    grid_study.run_study(sweep, summarize, runs, folder)
    return folder, timing


def run_risk(runs: int | None, workers: int, out: Path) -> tuple[Path, dict]:
    """The risk study's sweeps (``OUT/risk/...``, see risk_study.run_study); returns
    (``OUT/risk``, timing)."""
    folder = out / "risk"
    path = folder / "timing.json"
    previous = json.loads(path.read_text()) if path.exists() else []
    timing: dict = {"parts": {}}

    def sweep(scenario: str, method: str, seeds: int, sets: list[str], duration: str | None,
              part: Path) -> dict:  # fmt: skip
        done = _sweep({"scenario": scenario, "duration": duration}, seeds, method, sets,
                      workers, part)  # fmt: skip
        timing["parts"].setdefault(str(part.relative_to(folder)), []).append(done)
        atomic_write_bytes(path, json.dumps([*previous, timing], indent=1).encode())
        return done

    risk_study.run_study(sweep, folder, runs)
    return folder, timing


def _in_history_order(commits: set[str]) -> list[str]:
    """The commits oldest first (as this repository's history orders them)."""
    done = subprocess.run(["git", "rev-list", "--reverse", "HEAD"], cwd=ROOT, check=False,
                          capture_output=True, text=True)  # fmt: skip
    order = {c: i for i, c in enumerate(done.stdout.split())}
    return sorted(commits, key=lambda c: order.get(c, len(order)))


def _source_difference(commits: list[str]) -> str:
    """Which files of src/ differ between the first and the last of ``commits``."""
    if len(commits) < 2:
        return ""
    done = subprocess.run(["git", "diff", "--name-only", commits[0], commits[-1], "--", "src"],
                          cwd=ROOT, check=False, capture_output=True, text=True)  # fmt: skip
    if done.returncode != 0:
        return ""
    files = done.stdout.split()
    if not files:
        return " (the same src/ at all of them)"
    return " (src/ differs between the first and the last only in " + ", ".join(files) + ")"


def _recorded_parts(folder: Path, timing: dict) -> dict[str, list[dict]]:
    """Per part of a study of several sweeps, the timing of every recorded invocation
    (``folder/timing.json``, else this invocation's ``timing``)."""
    recorded = folder / "timing.json"
    parts: dict[str, list[dict]] = {}
    for record in json.loads(recorded.read_text()) if recorded.exists() else [timing]:
        for part, invocations in record.get("parts", {}).items():
            parts.setdefault(part, []).extend(invocations)
    return parts


def risk_report(folder: Path, timing: dict, dest: Outputs) -> Path:
    """The page risk.md, its figure and risk.json from the sweeps under ``folder``."""
    made = "python benchmarks/experiments.py risk" + (" --update-docs" if dest.docs else "")
    parts = _recorded_parts(folder, timing)
    ran = [t for ts in parts.values() for t in ts if t.get("ran")]
    machine = next((t["machine"] for ts in parts.values() for t in ts), None)
    commits = _in_history_order({t["machine"]["commit"] for t in ran if t.get("machine")})
    seconds = sum(t["sweep_s"] for t in ran)
    atomic_write_bytes(folder / "risk.json",
                       json.dumps(risk_study.summary(folder), indent=1).encode())  # fmt: skip
    lines = [
        "# Where uncertainty matters: frontiers, fast obstacles, raw readings",
        "",
        f"Generated by `{made}` from {len(parts)} resumable sweeps (`ccmpc sweep`, one per",
        f"scenario and method, under `{shown(dest.sweeps / 'risk')}/`); every point's numbers are",
        f"in `{dest.summaries_of('risk')}risk.json` and every sweep's command in the `timing.json`",
        "beside it. "
        f"{sum(t['ran'] for t in ran)} runs in {seconds / 60:.0f} min of sweeps recorded, "
        f"at commits {', '.join(c[:7] for c in commits) or '(not recorded)'}"
        f"{_source_difference(commits)}.",
        _machine_text(machine),
        "",
        *risk_study.page_lines(folder, dest.figure_link, dest.figures),
    ]
    return _write_page("risk", lines, dest)


def grid_report(folder: Path, timing: dict, dest: Outputs) -> Path:
    """The page grid.md and its figure from the sweeps under ``folder``."""
    made = "python benchmarks/experiments.py grid" + (" --update-docs" if dest.docs else "")
    invocations_of = _recorded_parts(folder, timing)
    parts = []
    for invocations in invocations_of.values():
        ran = [t for t in invocations if t.get("ran")]
        rate = "; ".join(f"{t['ran']} runs in {t['sweep_s']:.0f} s ({t['runs_per_minute']:.2f}"
                         " runs/min)" for t in ran)  # fmt: skip
        store = folder / Path(invocations[-1]["command"].split("--out ")[-1]).name / "runs.jsonl"
        stored = len(store.read_text().splitlines()) if store.exists() else 0
        earlier = stored - sum(t["ran"] for t in ran)
        if earlier > 0:  # runs of invocations that recorded no timing (earlier, or unfinished)
            rate += (f"; {earlier} more runs of the same sweep, timing not recorded (earlier "
                     "or unfinished invocations)")  # fmt: skip
        parts.append(f"* `{invocations[-1]['command']}`: {rate or 'all already done'}")
    machine = next((t["machine"] for ts in invocations_of.values() for t in ts), None)
    lines = [
        "# The horizon's grid: coarser stages over the same horizon",
        "",
        f"Generated by `{made}`, from one resumable sweep per scenario (its last",
        "invocation, and the runs each invocation ran), then `ccmpc summarize`",
        f"into `{dest.summaries_of('grid')}SCENARIO/`. {_machine_text(machine)}",
        "",
        *parts,
        "",
        *grid_study.page_lines(folder, dest.figure_link, dest.figures),
    ]
    return _write_page("grid", lines, dest)


def summarize(folder: Path) -> None:
    """``ccmpc summarize`` of a sweep folder, into that folder."""
    _ccmpc("summarize", str(folder), "--out", str(folder))


def _records(folder: Path) -> list[dict]:
    return [json.loads(line) for line in (folder / "runs.jsonl").read_text().splitlines() if line]


def _noise_of(params: dict) -> float:
    return float(params["noise.position_std"])


# ------------------------------------------------------------------ table2
def table2_report(folder: Path, timing: dict, dest: Outputs) -> Path:
    """The table2 page and its figure from the sweep folder; returns the page."""
    enc = json.loads((folder / "encounters.json").read_text())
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
    _success_figure(series, separations, dest.figures / "table2_success.png")
    lines = [
        "# Table II in kind: two UAVs swapping",
        "",
        *_header("table2", timing, dest, "paired differences, per-encounter rates"),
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
        f"![success rate and separation]({dest.figure_link('table2_success.png')})",
        "",
    ]
    return _write_page("table2", lines, dest)


def _header(name: str, timing: dict, dest: Outputs, contents: str) -> list[str]:
    """A page's opening lines: how it was made, the sweep, where its summaries are."""
    made = f"python benchmarks/experiments.py {name}" + (" --update-docs" if dest.docs else "")
    return [
        f"Generated by `{made}`. Sweep: `{timing.get('command', '(not recorded)')}`, then",
        f"`ccmpc summarize` into `{dest.summaries_of(name)}` ({contents}).",
        _timing_line(timing),
        "",
    ]


def _write_page(page: str, lines: list[str], dest: Outputs) -> Path:
    """Write ``PAGE.md`` into the pages folder; returns its path."""
    path = dest.pages / f"{page}.md"
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(path, "\n".join(lines).encode())
    return path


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


def claim_report(
    folder: Path, timing: dict, dest: Outputs, name: str = "claim", extra: tuple = ()
) -> Path:
    """The page ``NAME.md`` and its figures: every method against CCMPC, paired (then
    the ``extra`` lines); returns the page."""
    paired = json.loads((folder / "paired.json").read_text())
    enc = json.loads((folder / "encounters.json").read_text())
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
        _paired_figure(mine, dest.figures / figure, legend, method)
        figures.append(f"![{method} - CCMPC]({dest.figure_link(figure)})")
    lines = [
        f"# {TITLES[name]}",
        "",
        *_header(name, timing, dest, "every metric per UAV and team, per-encounter rates"),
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
    return _write_page(PAGES[name], lines, dest)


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


def variant_report(folder: Path, timing: dict, dest: Outputs, name: str) -> Path:
    """The claim page of ``name`` followed by its variants against the reference."""
    return claim_report(folder, timing, dest, name, extra=tuple(variant_lines(folder, name)))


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
def rotorpy_report(folder: Path, timing: dict, dest: Outputs) -> Path:
    """The page rotorpy.md from the rotorpy-paper and rotorpy-swap sweeps (those of
    the two that are under ``--out``); returns the page."""
    out = folder.parent
    sections = []
    for name in ("rotorpy-paper", "rotorpy-swap"):
        if not (out / name / "runs.jsonl").exists():
            continue
        t = _recorded_timing(out / name)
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
    world = dest.site_page("The uncertain world", "explanation/uncertain-world.md")
    made = "python benchmarks/experiments.py rotorpy-paper" + (
        " --update-docs" if dest.docs else ""
    )
    lines = [
        "# The rigid-body plant: RotorPy",
        "",
        f"Generated by `{made}` and the same for `rotorpy-swap`.",
        "The true vehicle is RotorPy's multirotor, commanded through its attitude and thrust",
        f"interface; the controller keeps the paper's eq. 1 as its model ({world}).",
        "Wind: Ornstein-Uhlenbeck gusts of the given std per axis (m/s), time constant 2 s,",
        "mean 0, acting through RotorPy's own drag. Per cell: collisions (runs with a",
        "contact), brakes (runs), recoveries per run, mean convergence time over the UAVs",
        "that converged, mean orbital length and RMS error per UAV, the smallest",
        "obstacle clearance and UAV separation, the median of the runs' mean solve time",
        "per UAV-step, and the share of solver steps that were not OK.",
        "",
    ]
    for name, t, rows in sections:
        lines += [
            f"## {name}",
            "",
            f"Sweep: `{t.get('command', 'python benchmarks/experiments.py ' + name)}`; paired",
            f"differences and per-encounter rates in `{dest.summaries_of(name)}`.",
            _timing_line(t) if t else "Timing not recorded.",
            "",
            "| wind std (m/s) | method | runs | collisions (runs) | brakes (runs) "
            "| recoveries/run | convergence s (converged) | length m | RMS m "
            "| min clearance m | min separation m | solve ms | steps not OK |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
            *rows,
            "",
        ]
    return _write_page("rotorpy", lines, dest)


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


def delta_report(folder: Path, timing: dict, dest: Outputs) -> Path:
    """The page delta.md and its figure from the delta sweeps under ``--out`` (the
    matched one, and the unmatched and soft-barrier ones where they ran); returns
    the page."""
    from ccmpc.analysis.calibration import calibration_curve

    out = folder.parent
    parts = []
    for name, label in DELTA_PARTS:
        records = _delta_runs(name, out)
        if records:
            parts.append((name, label, _delta_rows(records), _recorded_timing(out / name)))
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
    dest.figures.mkdir(parents=True, exist_ok=True)
    fig.savefig(dest.figures / "delta_calibration.png", dpi=120)
    plt.close(fig)
    return _delta_markdown(tables, dest)


def _delta_markdown(tables: list, dest: Outputs) -> Path:
    header = (
        "| obstacles | delta | runs | runs braked | recoveries | collided encounters, "
        "solver ok [Wilson 95 %] | collided encounters, braked runs "
        "| runs whose truth entered the half-space [Wilson 95 %] "
        "| stage-0 samples with p >= delta | violations / predicted |"
    )
    made = "python benchmarks/experiments.py delta" + (" --update-docs" if dest.docs else "")
    statistics = dest.site_page("Statistics", "explanation/statistics.md")
    lines = [
        "# Delta calibration: the tables",
        "",
        f"Generated by `{made}` (and the same for `delta-unmatched` and `delta-soft`);",
        "the paired and per-encounter summaries of each part are in "
        + ", ".join(f"`{dest.summaries_of(name)}`" for name, *_ in tables)
        + ".",
        "",
        "## Commands",
        "",
    ]
    for name, label, _, _, t in tables:
        lines += [
            f"* {label}: `{t.get('command', 'python benchmarks/experiments.py ' + name)}`",
            f"  ({_timing_line(t) if t else 'timing not recorded'})",
        ]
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
        f"![calibration and per-encounter rates]({dest.figure_link('delta_calibration.png')})",
        "",
        "## Calibration bins (all deltas pooled)",
        "",
        "Samples are UAV-obstacle steps (in parentheses: runs contributing). The interval",
        "is the bootstrap over whole runs (a run's samples are consecutive steps of one",
        f"encounter; see {statistics}).",
        "",
        "| obstacles | bin | samples (runs) | mean predicted | violations | frequency "
        "| run bootstrap 95 % |",
        "|---|---|---|---|---|---|---|",
    ]
    for _, _, _, cal, _ in tables:
        lines += cal
    lines.append("")
    return _write_page("delta", lines, dest)


def _extension_text(timing: dict) -> str:
    """The extension sweeps that ran runs (more seeds for part of the grid)."""
    return "".join(
        f" More seeds: `{more['command']}`, {more['ran']} runs in {more['sweep_s']:.0f} s "
        f"({more['runs_per_minute']:.1f} runs/min)."
        for more in timing.get("extensions", ())
        if "runs_per_minute" in more
    )


def _timing_line(timing: dict) -> str:
    """The sweep's size, wall time and rate, and the commit and machine it ran on."""
    if "runs_per_minute" in timing:
        line = (
            f"{timing['grid']} runs; {timing['ran']} of them ran in this invocation in "
            f"{timing['sweep_s']:.0f} s ({timing['runs_per_minute']:.1f} runs/min)."
        )
    else:
        line = f"{timing.get('grid', '?')} runs, all already done (resumed)."
    # "note": a hand-written line in timing.json saying where runs that this
    # invocation did not make come from (a store assembled from two sweeps)
    extra = f" {timing['note']}" if timing.get("note") else ""
    return f"{line}{_extension_text(timing)} {_machine_text(timing.get('machine'))}{extra}"


def _machine_text(machine: dict | None) -> str:
    """``Commit C; CPU; K cores.`` from a timing record's ``machine`` (see machine())."""
    if not machine:
        return "Commit and machine not recorded."
    commit = (machine.get("commit") or "")[:7]
    if commit and machine.get("dirty"):
        commit += " with uncommitted changes"
    if not commit:
        where = machine.get("recorded_in")
        commit = f"not recorded (the store was committed in {where})" if where else "not recorded"
    cpu = machine.get("cpu_model") or "CPU model not recorded"
    cores = machine.get("cores")
    return f"Commit {commit}; {cpu}; {cores if cores else 'cores not recorded'} cores."


def _recorded_timing(folder: Path) -> dict:
    """The timing record of the sweep in ``folder`` (see _first_full), or {}."""
    path = folder / "timing.json"
    return _first_full(json.loads(path.read_text())) if path.exists() else {}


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
    (for example how the first Newton iterations after t = 0 are guarded), a run that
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


class _Parser(argparse.ArgumentParser):
    """argparse with its errors on one line (no usage block), exit status 2."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="python benchmarks/experiments.py",
        description=__doc__.split("\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="examples:\n"
        "  python benchmarks/experiments.py delta --runs 2 --workers 1\n"
        "      a small sweep into runs/experiments/delta/, its page runs/experiments/delta.md\n"
        "  python benchmarks/experiments.py claim --update-docs\n"
        "      the whole claim study, then data/experiments/claim/ and\n"
        "      docs/results/experiments/claim.md refreshed from it\n"
        "  python benchmarks/experiments.py claim --report-only --out /scratch/exp\n"
        "      the page again from a finished sweep in /scratch/exp/claim/",
    )
    parser.add_argument("experiment", choices=sorted(EXPERIMENTS), help="the experiment")
    parser.add_argument(
        "--runs", type=int, default=None, help="seeds per grid point (default: the experiment's)"
    )
    parser.add_argument("--workers", type=int, default=2, help="Dask worker processes")
    parser.add_argument(
        "--noise",
        default=None,
        help="the noise levels (std, comma-separated) instead of the experiment's own",
    )
    parser.add_argument(
        "--out",
        default="runs/experiments",
        help="folder of the sweep folders: OUT/NAME/ holds the runs, summaries and timing, "
        "OUT/PAGE.md and OUT/figures/ the page and figures (default: runs/experiments)",
    )
    parser.add_argument(
        "--update-docs",
        action="store_true",
        help="also write the summaries to data/experiments/NAME/, the page to "
        "docs/results/experiments/PAGE.md and the figures to docs/figures/ (the "
        "committed copies; without this flag nothing there is touched)",
    )
    parser.add_argument(
        "--report-only",
        action="store_true",
        help="rewrite the page and the figures from the finished sweep under --out",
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
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    ns = parser.parse_args(argv)
    out = Path(ns.out)
    if ns.runs is not None and ns.runs < 1:
        parser.error(f"--runs {ns.runs}: must be at least 1")
    if ns.workers < 1:
        parser.error(f"--workers {ns.workers}: must be at least 1")
    if writes_committed_files(out):
        parser.error(
            f"--out {ns.out}: sweeps may not go inside docs/ or data/ "
            "(--update-docs copies there what belongs there)"
        )
    bad = [w for w in ns.where if "=" not in w]
    if bad:
        parser.error(f"--where {bad[0]}: expected KEY=VALUE")
    if ns.where and not ns.refresh_braked:
        parser.error("--where: only with --refresh-braked")
    dest = outputs(out, ns.update_docs)
    runs = ns.runs or EXPERIMENTS[ns.experiment]["runs"]
    folder = out / ns.experiment
    timing_path = folder / "timing.json"
    previous = json.loads(timing_path.read_text()) if timing_path.exists() else []
    if (ns.report_only or ns.refresh_braked) and not previous:
        parser.error(f"{timing_path}: no finished sweep of {ns.experiment} under --out {ns.out}")
    if ns.refresh_braked:
        where = dict(w.split("=", 1) for w in ns.where)
        done = refresh_braked(ns.experiment, out, ns.workers, where)
        done["command"] = "python benchmarks/experiments.py " + " ".join(argv or sys.argv[1:])
        done["machine"] = machine()
        print(f"refreshed {done['refreshed']} braked runs in {done['seconds']:.0f} s, "
              f"{done['still_braked']} still brake")  # fmt: skip
        refreshes = folder / "refreshed.json"
        old = json.loads(refreshes.read_text()) if refreshes.exists() else []
        atomic_write_bytes(refreshes, json.dumps([*old, done], indent=1).encode())
        summarize(folder)
        ns.report_only = True
    if ns.report_only:
        timing = _first_full(previous)
    else:
        if ns.noise:
            spec = EXPERIMENTS[ns.experiment]
            spec["sets"] = [
                f"{NOISE}={ns.noise}" if s.startswith(NOISE) else s for s in spec["sets"]
            ]
        # the extensions belong to the experiment's own seeds and noise levels: a run
        # with --runs or --noise (a smoke test, another study) leaves them out
        extend = ns.runs is None and not ns.noise
        if ns.experiment == "grid":
            folder, timing = run_grid(runs, ns.workers, out)
        elif ns.experiment == "risk":
            folder, timing = run_risk(ns.runs, ns.workers, out)
        else:
            folder, timing = run_experiment(ns.experiment, runs, ns.workers, out, extend)
        atomic_write_bytes(timing_path, json.dumps([*previous, timing], indent=1).encode())
    reports = {
        "table2": table2_report,
        "claim": claim_report,
        "claim-baselines": lambda folder, timing, dest: claim_report(
            folder, timing, dest, "claim-baselines"
        ),
        "communication": lambda folder, timing, dest: variant_report(
            folder, timing, dest, "communication"
        ),
        "communication-lossy": lambda folder, timing, dest: variant_report(
            folder, timing, dest, "communication-lossy"
        ),
        "delta": delta_report,
        "delta-unmatched": delta_report,
        "delta-soft": delta_report,
        "rotorpy-paper": rotorpy_report,
        "rotorpy-swap": rotorpy_report,
        "grid": grid_report,
        "risk": risk_report,
    }
    page = reports[ns.experiment](folder, timing, dest)
    copied = copy_summaries(ns.experiment, dest)
    print(f"wrote {shown(page)} and its figures in {shown(dest.figures)}")
    if copied:
        print("updated " + ", ".join(shown(p) for p in copied))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
