"""Reproduce the paper: Table 1 and Figs. 4-7 from the public API.

The tutorial ``docs/tutorials/reproduce-the-paper.md`` walks through this file.

Table 1 (section 4.2): three UAVs in formation avoid a moving sphere and a tilted
moving ellipsoid (the built-in scenario ``paper-dynamic-obstacles``), flown by
CCMPC and by deterministic MPC on the same noise seeds; per UAV the convergence
time, the orbital length and the RMS distance to the target, mean and standard
deviation over the seeds, beside the paper's values. Figs. 4 and 5 are the first
seed's trajectories of each method.

Figs. 6 and 7 (section 4.3): five UAVs change from a V-shape to a pentagon while the
formation moves (``paper-formation-change``), with each method.

Usage::

    python examples/reproduce_paper.py                  # 5 seeds, 30 s runs
    python examples/reproduce_paper.py --runs 20        # more seeds
    python examples/reproduce_paper.py --quick          # 1 seed, 3 s runs (a smoke test)

Writes into ``--out`` (default ``runs/reproduce-paper``): ``table1.md``,
``table1.json``, and one run folder per figure (``fig4-ccmpc/``,
``fig5-deterministic/``, ``fig6-ccmpc/``, ``fig7-deterministic/``, each with
``trajectory.png``, ``trajectory.npz`` and ``metrics.json``).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import ccmpc

METHODS = ("ccmpc", "deterministic")
#: the paper's Table 1: method -> per UAV (convergence time s, orbital length m, RMS m)
PAPER_TABLE1 = {
    "ccmpc": ((20.2, 9.62, 1.54), (22.4, 11.9, 2.16), (20.5, 10.2, 1.82)),
    "deterministic": ((20.4, 11.2, 1.67), (25.4, 13.2, 2.63), (26.5, 12.1, 2.06)),
}
FIGURES = {
    ("paper-dynamic-obstacles", "ccmpc"): "fig4-ccmpc",
    ("paper-dynamic-obstacles", "deterministic"): "fig5-deterministic",
    ("paper-formation-change", "ccmpc"): "fig6-ccmpc",
    ("paper-formation-change", "deterministic"): "fig7-deterministic",
}


def mean_std(values: list[float]) -> str:
    """'mean ± std' of the values ('-' if none)."""
    if not values:
        return "-"
    spread = statistics.stdev(values) if len(values) > 1 else 0.0
    return f"{statistics.fmean(values):.2f} ± {spread:.2f}"


def table1(metrics: dict[str, list[ccmpc.RunMetrics]]) -> tuple[str, dict]:
    """Table 1 as Markdown and as a JSON object, from the runs of each method."""
    lines = [
        "| method | UAV | convergence [s] (converged) | orbital length [m] | RMS [m] "
        "| paper: conv / length / RMS |",
        "|---|---|---|---|---|---|",
    ]
    data: dict = {}
    for method, runs in metrics.items():
        data[method] = []
        for i in range(len(runs[0].uavs)):
            conv = [r.uavs[i].convergence_time_s for r in runs]
            done = [c for c in conv if c is not None]
            length = [r.uavs[i].orbital_length_m for r in runs]
            rms = [r.uavs[i].rms_m for r in runs]
            paper = PAPER_TABLE1[method][i]
            lines.append(
                f"| {method} | {i + 1} | {mean_std(done)} ({len(done)}/{len(runs)}) "
                f"| {mean_std(length)} | {mean_std(rms)} "
                f"| {paper[0]} / {paper[1]} / {paper[2]} |"
            )
            data[method].append(
                {
                    "uav": i + 1,
                    "convergence_time_s": statistics.fmean(done) if done else None,
                    "converged_runs": len(done),
                    "orbital_length_m": statistics.fmean(length),
                    "rms_m": statistics.fmean(rms),
                    "collisions": sum(r.collisions for r in runs),
                    "paper": dict(
                        zip(("convergence_time_s", "orbital_length_m", "rms_m"), paper, strict=True)
                    ),
                }
            )
    return "\n".join(lines) + "\n", data


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description="Reproduce the paper's Table 1 and Figs. 4-7.")
    p.add_argument("--runs", type=int, default=5, help="seeds per method for Table 1 (default 5)")
    p.add_argument("--duration", type=float, default=None, help="s per run (default: 30)")
    p.add_argument("--quick", action="store_true", help="1 seed, 3 s runs: a smoke test")
    p.add_argument("--out", default="runs/reproduce-paper", help="output folder")
    args = p.parse_args(argv)
    runs = 1 if args.quick else args.runs
    duration = args.duration if args.duration is not None else (3.0 if args.quick else None)
    if runs < 1:
        p.error("--runs must be at least 1")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    try:
        scenario = ccmpc.builtin_scenario("paper-dynamic-obstacles")
        metrics: dict[str, list[ccmpc.RunMetrics]] = {m: [] for m in METHODS}
        for method in METHODS:
            for seed in range(1, runs + 1):
                t0 = time.perf_counter()
                result = ccmpc.simulate(scenario, method=method, seed=seed, duration=duration)
                metrics[method].append(ccmpc.measure(result))
                rms = ", ".join(f"{u.rms_m:.2f}" for u in metrics[method][-1].uavs)
                print(
                    f"{scenario.name}, {method}, seed {seed}: RMS per UAV {rms} m, "
                    f"collisions {metrics[method][-1].collisions} "
                    f"({time.perf_counter() - t0:.1f} s)"
                )
                if seed == 1:
                    folder = out / FIGURES[(scenario.name, method)]
                    ccmpc.write_run(result, folder)
                    print(f"  figure: {folder / 'trajectory.png'}")
        markdown, data = table1(metrics)
        (out / "table1.md").write_text(markdown)
        (out / "table1.json").write_text(json.dumps(data, indent=2) + "\n")
        print(f"\nTable 1 ({runs} seeds, mean ± std):\n{markdown}")

        scenario = ccmpc.builtin_scenario("paper-formation-change")
        for method in METHODS:
            t0 = time.perf_counter()
            result = ccmpc.simulate(scenario, method=method, seed=1, duration=duration)
            folder = out / FIGURES[(scenario.name, method)]
            m = ccmpc.write_run(result, folder)
            rms = ", ".join(f"{u['rms_m']:.2f}" for u in m["uavs"])
            seconds = time.perf_counter() - t0
            print(
                f"{scenario.name}, {method}, seed 1: RMS per UAV {rms} m, collisions "
                f"{m['collisions']} ({seconds:.1f} s) -> {folder / 'trajectory.png'}"
            )
    except ccmpc.CcmpcError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"done in {time.perf_counter() - started:.0f} s: {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
