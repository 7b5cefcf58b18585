"""The statistics of a finished sweep as files: paired.json, encounters.json,
calibration.json, calibration.png and their markdown.

``ccmpc summarize SWEEP_DIR`` writes them (and statistics.md) for any sweep
folder; ``ccmpc compare`` writes them beside table.json and adds the paired
and per-encounter sections to table.md. Definitions:
:mod:`ccmpc.analysis.paired`, :mod:`ccmpc.analysis.rates`,
:mod:`ccmpc.analysis.calibration`; grouping: :mod:`ccmpc.analysis.groups`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ccmpc.analysis.calibration import calibration_report
from ccmpc.analysis.groups import Run, check_reference, params_label
from ccmpc.analysis.paired import paired_report
from ccmpc.analysis.rates import encounter_report
from ccmpc.errors import UsageError

__all__ = [
    "Statistics",
    "calibration_markdown",
    "choose_reference",
    "encounters_markdown",
    "paired_markdown",
    "statistics",
    "statistics_markdown",
    "write_statistics",
]

DEFAULT_REFERENCE = "ccmpc"


@dataclass(frozen=True)
class Statistics:
    """paired.json, encounters.json and calibration.json contents of one sweep."""

    paired: dict[str, Any]
    encounters: dict[str, Any]
    calibration: dict[str, Any]


def choose_reference(runs: Sequence[Run], reference: str | None) -> str:
    """The reference method: the one given (UsageError if no run used it), else
    ``ccmpc``; with ``ccmpc`` absent, the only method (nothing to pair) or a
    UsageError asking for ``--reference``."""
    if reference is not None:
        check_reference(runs, reference)
        return reference
    methods = sorted({r.method for r in runs})
    if DEFAULT_REFERENCE in methods:
        return DEFAULT_REFERENCE
    if len(methods) == 1:
        return methods[0]
    raise UsageError(
        f"--reference: no run of {DEFAULT_REFERENCE} (the default); "
        f"name one of {', '.join(methods)}"
    )


def statistics(
    runs: Sequence[Run],
    reference: str,
    by: Sequence[str],
    *,
    interval: str = "t",
    include_braked: bool = False,
    default_delta: float | None = None,
) -> Statistics:
    """Paired differences against ``reference``, per-encounter rates and the
    calibration curve, per group of ``by`` values."""
    return Statistics(
        paired=paired_report(runs, reference, by, interval=interval, include_braked=include_braked),
        encounters=encounter_report(runs, by, include_braked=include_braked),
        calibration=calibration_report(runs, by, default_delta=default_delta),
    )


def write_statistics(stats: Statistics, out: Path) -> list[Path]:
    """paired.json, encounters.json, calibration.json and calibration.png in ``out``
    (each written atomically); returns their paths."""
    from ccmpc.analysis.plots import plot_calibration
    from ccmpc.files import atomic_write_json

    out = Path(out)
    written = []
    for name, content in (
        ("paired.json", stats.paired),
        ("encounters.json", stats.encounters),
        ("calibration.json", stats.calibration),
    ):
        atomic_write_json(out / name, content)
        written.append(out / name)
    written.append(plot_calibration(stats.calibration, out / "calibration.png"))
    return written


# --- markdown --------------------------------------------------------------------------------


def _g(value: float | None, digits: int = 3) -> str:
    return "-" if value is None else f"{value:.{digits}g}"


def _excluded(c: dict[str, Any]) -> str:
    reasons = [f"{k.replace('_', ' ')} {v}" for k, v in c["excluded"].items() if v]
    unpaired = c["reference_only"] + c["method_only"]
    text = f"{c['pairs']} pairs, {c['used_pairs']} used"
    if reasons:
        text += " (left out: " + ", ".join(reasons) + ")"
    if unpaired:
        text += f"; {unpaired} runs without a partner"
    return text


def _difference_row(d: dict[str, Any], ref: str, method: str) -> str:
    verdict = {"reference": ref, "method": method, "neither": "no difference shown"}
    lo, hi = d["ci95"]
    pairs = str(d["n"])
    if d["only_reference"] or d["only_method"]:
        pairs += f" (value in {ref} only {d['only_reference']}, {method} only {d['only_method']})"
    return (
        f"| {d['metric']} [{d['unit']}] | {d['uav']} | {d['better']} | {pairs} | "
        f"{_g(d['mean'])} [{_g(lo)}, {_g(hi)}] | {d['favours_reference']} / "
        f"{d['favours_method']} / {d['ties']} | {verdict.get(d['verdict'], '-')} |"
    )


def paired_markdown(paired: dict[str, Any]) -> str:
    """The paired differences as markdown (one table per group and method)."""
    ref = paired["reference"]
    lines = [
        f"## Paired differences: method - {ref} (same seeds)",
        "",
        f"Per pair of runs of the same seed: method - {ref}, in the metric's unit; "
        f"mean with its 95 % {'Student-t' if paired['interval'] == 't' else 'bootstrap'} "
        "interval. `better` says which direction is better; `verdict` names the better "
        "method where the interval excludes 0. Pairs in which either run had a "
        "numerical failure or braked are left out of the performance metrics"
        + (" (braked runs kept: --include-braked)" if paired["include_braked"] else "")
        + "; brakes and recoveries are paired over every pair without a numerical failure.",
        "",
    ]
    if not any(g["comparisons"] for g in paired["groups"]):
        return "\n".join([*lines, f"Only {ref} ran: nothing to pair.", ""])
    for g in paired["groups"]:
        for c in g["comparisons"]:
            where = params_label(g["params"])
            lines += [
                f"### {c['method']} - {ref}" + ("" if where == "-" else f", {where}"),
                "",
                _excluded(c),
                "",
                f"| metric | UAV | better | pairs | mean difference [95 %] | "
                f"favours {ref} / {c['method']} / tie | verdict |",
                "|---|---|---|---|---|---|---|",
            ]
            lines += [_difference_row(d, ref, c["method"]) for d in c["differences"]]
            lines.append("")
    return "\n".join(lines)


def _rate(r: dict[str, Any]) -> str:
    if r["collisions_per_encounter"] is None:
        return "- (no encounter)"
    lo, hi = r["wilson95"]
    return (
        f"{r['encounters_with_collision']}/{r['encounters']} = "
        f"{r['collisions_per_encounter']:.3g} [{lo:.2g}, {hi:.2g}]"
    )


def _success(r: dict[str, Any]) -> str:
    if not r["runs"]:
        return "-"
    lo, hi = r["success_wilson95"]
    return (
        f"{r['runs_without_collision']}/{r['runs']} = {r['success_rate']:.0%} [{lo:.0%}, {hi:.0%}]"
    )


def encounters_markdown(enc: dict[str, Any]) -> str:
    """Per-encounter collision rates as markdown."""
    lines = [
        "## Collisions per encounter (Wilson 95 %)",
        "",
        "An encounter: a (UAV, body) pair within 1 m of clearance. The method's rate is "
        "over the runs whose solver did not fail (no numerical failure, no brake, no "
        "contact during recovery or brake); the runs where it failed are reported "
        "apart. Contact UAV-steps are over all runs, by what commanded the UAV.",
        "",
        "| method | params | runs (solver ok / failed) | runs without collision, all runs "
        "[Wilson 95 %] | collided / encounters, solver ok "
        "[Wilson 95 %] | solver failed: collided / encounters | contact UAV-steps "
        "nominal / recovery / brake |",
        "|---|---|---|---|---|---|---|",
    ]
    for g in enc["groups"]:
        for m in g["methods"]:
            ok, bad, during = m["solver_ok"], m["solver_failed"], m["collision_uav_steps_during"]
            missing = m["runs_without_encounter_records"]
            runs = f"{m['runs']} ({ok['runs']} / {bad['runs']})"
            if missing:
                runs += f", {missing} without records"
            lines.append(
                f"| {m['method']} | {params_label(g['params'])} | {runs} | "
                f"{_success(m['all_runs'])} | {_rate(ok)} | "
                f"{bad['encounters_with_collision']}/{bad['encounters']} | "
                f"{during['nominal']} / {during['recovery']} / {during['brake']} |"
            )
    return "\n".join(lines) + "\n"


def calibration_markdown(cal: dict[str, Any]) -> str:
    """The calibration curve as markdown (non-empty bins only)."""
    lines = [
        "## Calibration of the stage-0 violation probability",
        "",
        "Per bin of predicted probability (UAV-body-steps of all runs): the mean "
        "predicted probability against the frequency with which the true relative "
        "position lay in the predicted violating half-space, with the Wilson 95 % "
        "interval (samples taken as independent) and the bootstrap over whole runs "
        "(the one to read: a run's samples are consecutive steps of one encounter). "
        "Empty bins are left out. Figure: calibration.png.",
        "",
        "| method | params | bin | samples (runs) | mean predicted | empirical "
        "| Wilson 95 % | run bootstrap 95 % |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for g in cal["groups"]:
        for m in g["methods"]:
            for b in m["bins"]:
                if not b["samples"]:
                    continue
                lo, hi = b["wilson95"]
                blo, bhi = b.get("run_bootstrap95", [None, None])
                boot = "-" if blo is None or not b["violations"] else f"[{blo:.2g}, {bhi:.2g}]"
                lines.append(
                    f"| {m['method']} | {params_label(g['params'])} | "
                    f"[{b['bin'][0]:g}, {b['bin'][1]:g}) | {b['samples']} "
                    f"({b.get('runs_with_samples', '-')}) | "
                    f"{_g(b['mean_predicted'])} | {b['empirical_frequency']:.3g} "
                    f"| [{lo:.2g}, {hi:.2g}] | {boot} |"
                )
    return "\n".join(lines) + "\n"


def statistics_markdown(stats: Statistics, title: str) -> str:
    """statistics.md: the three sections under one title."""
    return "\n".join(
        [
            f"# {title}",
            "",
            paired_markdown(stats.paired),
            encounters_markdown(stats.encounters),
            calibration_markdown(stats.calibration),
        ]
    )
