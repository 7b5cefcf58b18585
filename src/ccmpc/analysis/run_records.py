"""A sweep's run records (the lines of runs.jsonl): their keys and typed metrics,
and the per-UAV statistics over runs that Table 1 and the summaries share.

The sweep writes these records (:mod:`ccmpc.sweep`) and the analysis reads them
(:mod:`ccmpc.analysis.compare`, :mod:`ccmpc.analysis.groups`); both import them
from here.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ccmpc.analysis.metrics import RunMetrics
from ccmpc.analysis.stats import Description, describe
from ccmpc.errors import DataError, UsageError

__all__ = [
    "KEY_ALIASES",
    "UavSummary",
    "min_clearance",
    "output_file",
    "per_uav",
    "record_key",
    "record_metrics",
    "run_key",
]


#: short names of swept keys, as `ccmpc sweep --set` and `ccmpc summarize --by` take them
KEY_ALIASES = {"delta": "controller.delta"}


def run_key(
    method: str,
    seed: int,
    params: dict[str, Any],
    scenario_hash: str | None = None,
    duration_s: float | None = None,
) -> str:
    """Canonical identity of a run (sorted JSON)."""
    return json.dumps(
        {
            "duration_s": duration_s,
            "method": method,
            "params": params,
            "scenario_hash": scenario_hash,
            "seed": seed,
        },
        sort_keys=True,
    )


def record_key(record: dict[str, Any]) -> str:
    """The key of a runs.jsonl record (null hash and duration in records without them)."""
    return run_key(
        record["method"],
        record["seed"],
        record["params"],
        record.get("scenario_hash"),
        record.get("duration_s"),
    )


def record_metrics(record: Mapping[str, Any]) -> RunMetrics:
    """The typed metrics of a runs.jsonl record (DataError naming the key if malformed)."""
    if not isinstance(record, Mapping) or "metrics" not in record:
        raise DataError("metrics: missing")
    return RunMetrics.from_dict(record["metrics"], "metrics.")


@dataclass(frozen=True)
class UavSummary:
    """Table 1 statistics of one UAV over runs; the convergence time over the runs
    in which it converged (``converged`` of them)."""

    id: int
    convergence_time_s: Description
    converged: int
    orbital_length_m: Description
    rms_m: Description


def per_uav(metrics: Sequence[RunMetrics]) -> list[UavSummary]:
    """Per-UAV statistics over runs of one scenario (one entry per UAV)."""
    counts = {len(m.uavs) for m in metrics}
    if len(counts) > 1:
        raise DataError(f"runs of one group have different numbers of UAVs: {sorted(counts)}")
    out = []
    for i in range(next(iter(counts), 0)):
        conv = [m.uavs[i].convergence_time_s for m in metrics]
        converged = [c for c in conv if c is not None]
        out.append(
            UavSummary(
                id=i + 1,
                convergence_time_s=describe(converged),
                converged=len(converged),
                orbital_length_m=describe([m.uavs[i].orbital_length_m for m in metrics]),
                rms_m=describe([m.uavs[i].rms_m for m in metrics]),
            )
        )
    return out


def min_clearance(metrics: Sequence[RunMetrics]) -> float | None:
    """Smallest clearance of any UAV over the runs, m (None: no other body at all)."""
    values = [m.min_clearance_m for m in metrics if m.min_clearance_m is not None]
    return float(min(values)) if values else None


def output_file(folder: str | os.PathLike[str], name: str, made_by: str) -> Path:
    """``folder/name``, a file of an output folder that ``made_by`` writes (for example
    "`ccmpc run`"); UsageError naming the folder if either is missing."""
    folder = Path(folder)
    if not folder.is_dir():
        raise UsageError(f"{folder}: no such folder (give a {made_by} output folder)")
    path = folder / name
    if not path.is_file():
        raise UsageError(f"{folder}: no {name} (is it a {made_by} folder?)")
    return path
