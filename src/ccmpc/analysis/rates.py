"""Collisions per encounter, with Wilson intervals, kept apart from solver failures.

An *encounter* (:mod:`ccmpc.analysis.encounters`) is a stretch of steps in
which a (UAV, body) pair is within 1 m of clearance; it collided if the
clearance reached 0 in it. Collisions per encounter are what a per-pair bound
such as delta can be compared with (unlike rates per UAV-step).

Per method (and group of swept settings), the runs are split by the solver:

* ``solver_ok``: runs that completed without a brake (``fallbacks`` = 0) and
  spent no contact step under recovery or brake: their encounters and
  collisions are the method's, and its per-encounter rate is computed over
  them (Wilson 95 % interval);
* ``solver_failed``: the other runs (``numerical_failure``, braked, or a
  contact while the controller recovered or braked), counted and reported
  separately with their own encounters and collisions, never mixed into the
  method's rate (a collision that happened while the solver had failed is
  reported as such);
* ``collision_uav_steps_during``: over all runs, UAV-steps in contact by what
  commanded the UAV then (nominal control, recovery, brake).

``include_braked=True`` counts a braked run as solver-ok unless it touched
something during recovery or brake (as in :mod:`ccmpc.analysis.paired`).
Runs whose records hold no encounter records are counted
(``runs_without_encounter_records``) and left out of the rates.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ccmpc.analysis.groups import Run, group_runs
from ccmpc.analysis.metrics import RunMetrics
from ccmpc.analysis.stats import wilson_interval

__all__ = ["encounter_rates", "encounter_report", "solver_failed"]

MODES = ("nominal", "recovery", "brake")


def solver_failed(metrics: RunMetrics, include_braked: bool = False) -> bool:
    """True for a run whose encounters must not enter the method's rate (module docs)."""
    if metrics.status == "numerical_failure":
        return True
    if metrics.fallbacks > 0 and not include_braked:
        return True
    during = metrics.collision_steps_during or {}
    return during.get("recovery", 0) + during.get("brake", 0) > 0


def _rate(metrics: Sequence[RunMetrics]) -> dict[str, Any]:
    """Encounters and collided encounters of ``metrics`` (per encounter)."""
    total = sum(m.encounters for m in metrics)
    hit = sum(m.encounters_with_collision for m in metrics)
    lo, hi = wilson_interval(hit, total)
    n = len(metrics)
    ok = sum(1 for m in metrics if m.collisions == 0)
    ok_lo, ok_hi = wilson_interval(ok, n)
    return {
        "runs": n,
        # per run: the success rate of Zhu & Alonso-Mora's Table II (no collision)
        "runs_without_collision": ok,
        "success_rate": ok / n if n else None,
        "success_wilson95": [ok_lo, ok_hi] if n else [None, None],
        "encounters": total,
        "encounters_with_collision": hit,
        "collisions_per_encounter": hit / total if total else None,
        "wilson95": [lo, hi] if total else [None, None],
    }


def encounter_rates(
    runs: Sequence[Run], method: str, include_braked: bool = False
) -> dict[str, Any]:
    """Per-encounter collision rates of one method's runs (one group)."""
    mine = [r.metrics for r in runs if r.method == method]
    recorded = [m for m in mine if m.encounters is not None]
    ok = [m for m in recorded if not solver_failed(m, include_braked)]
    failed = [m for m in recorded if solver_failed(m, include_braked)]
    during = {mode: 0 for mode in MODES}
    for m in mine:
        for mode in MODES:
            during[mode] += (m.collision_steps_during or {}).get(mode, 0)
    return {
        "method": method,
        "runs": len(mine),
        "runs_without_encounter_records": len(mine) - len(recorded),
        "solver_ok": _rate(ok),
        "solver_failed": {
            **_rate(failed),
            "numerical_failure": sum(m.status == "numerical_failure" for m in failed),
            "braked": sum(m.fallbacks > 0 for m in failed),
        },
        "all_runs": _rate(recorded),
        "collision_uav_steps_during": during,
        "runs_without_control_mode": sum(m.collision_steps_during is None for m in mine),
    }


def encounter_report(
    runs: Sequence[Run], by: Sequence[str], include_braked: bool = False
) -> dict[str, Any]:
    """encounters.json content: per group of ``by`` values, every method's rates."""
    groups = []
    for params, members in group_runs(runs, by):
        methods = sorted({r.method for r in members})
        groups.append(
            {
                "params": params,
                "methods": [encounter_rates(members, m, include_braked) for m in methods],
            }
        )
    return {
        "encounter": "a (UAV, body) pair within 1 m of clearance; collided: clearance <= 0 in it",
        "include_braked": include_braked,
        "by": list(by),
        "groups": groups,
    }
