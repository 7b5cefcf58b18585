"""The runs of a sweep folder as typed records, and how the statistics group them.

A sweep (``ccmpc sweep`` or ``ccmpc compare``) writes one runs.jsonl line per
run: ``{"scenario", "method", "seed", "params", "metrics", ...}``. The paired,
per-encounter and calibration statistics read it through :func:`read_runs`
(read-only: unlike resuming a sweep it never repairs or creates anything) and
group the runs by the values of some swept settings (:func:`resolve_by`):

* by default every swept setting, i.e. one group per grid point;
* ``by=("controller.delta",)``: one group per delta, pooling the other swept
  settings. Paired differences still pair runs of the same seed *and* the same
  value of every swept setting (only the summary pools them).

``delta`` is accepted for ``controller.delta``, as ``ccmpc sweep --set`` does.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ccmpc.analysis.metrics import RunMetrics
from ccmpc.analysis.run_records import KEY_ALIASES, output_file, record_key, record_metrics
from ccmpc.errors import DataError, UsageError

__all__ = [
    "Run",
    "check_reference",
    "group_runs",
    "params_label",
    "read_runs",
    "resolve_by",
    "runs_from_records",
]


@dataclass(frozen=True)
class Run:
    """One finished run of a sweep.

    Attributes:
        method: avoidance method name.
        seed: noise seed (the pairing key, with ``params``).
        params: the swept settings of the run, sorted by key (empty: none swept).
        metrics: its metrics.json content, typed.
    """

    method: str
    seed: int | None
    params: tuple[tuple[str, Any], ...]
    metrics: RunMetrics

    @property
    def params_dict(self) -> dict[str, Any]:
        return dict(self.params)


def runs_from_records(records: Iterable[Mapping[str, Any]]) -> list[Run]:
    """Typed runs of runs.jsonl records (DataError naming the key if one is malformed)."""

    runs = []
    for record in records:
        params = record.get("params") or {}
        if not isinstance(params, Mapping):
            raise DataError(f"params: expected an object, got {params!r}")
        metrics = record_metrics(record)
        runs.append(Run(metrics.method, metrics.seed, tuple(sorted(params.items())), metrics))
    return runs


def _parse_line(path: Path, number: int, raw: bytes) -> dict[str, Any]:

    try:
        record = json.loads(raw)
        if not isinstance(record, dict):
            raise DataError("expected a JSON object")
        for key in ("method", "seed", "params"):
            if key not in record:
                raise DataError(f"{key}: missing")
        record_metrics(record)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DataError(f"{path}:{number}: not a run record ({exc})") from None
    except DataError as exc:
        raise DataError(f"{path}:{number}: not a run record ({exc})") from None
    return record


def read_runs(folder: str | Path) -> tuple[list[dict[str, Any]], int]:
    """The run records of ``folder/runs.jsonl`` and the bytes of a torn last line
    left out (a sweep killed mid-write; resuming the sweep repairs it).

    Raises UsageError if the folder or its runs.jsonl is missing, DataError
    naming the file (and line) if it holds no complete run or a line is not a
    run record. A run recorded twice (same key) is read once.
    """

    path = output_file(folder, "runs.jsonl", "`ccmpc sweep` or `compare`")
    data = path.read_bytes()
    good_end = data.rfind(b"\n") + 1
    records, keys = [], set()
    for number, raw in enumerate(data[:good_end].splitlines(), start=1):
        if not raw.strip():
            continue
        record = _parse_line(path, number, raw)
        key = record_key(record)
        if key not in keys:
            keys.add(key)
            records.append(record)
    if not records:
        raise DataError(f"{path}: holds no complete run record")
    return records, len(data) - good_end


def swept_keys(runs: Sequence[Run]) -> list[str]:
    """Every swept setting that any run records, sorted."""
    return sorted({k for r in runs for k, _ in r.params})


def resolve_by(runs: Sequence[Run], by: Sequence[str] | None) -> tuple[str, ...]:
    """The swept keys to group by (default: all of them); UsageError naming a key
    that was not swept in these runs."""
    swept = swept_keys(runs)
    if by is None:
        return tuple(swept)
    out = []
    for key in by:
        full = KEY_ALIASES.get(key, key)
        if full not in swept:
            raise UsageError(
                f"--by {key}: not swept in these runs; swept: {', '.join(swept) or 'none'}"
            )
        if full not in out:
            out.append(full)
    return tuple(out)


def check_reference(runs: Sequence[Run], reference: str) -> None:
    """UsageError if no run used the reference method."""
    methods = sorted({r.method for r in runs})
    if reference not in methods:
        raise UsageError(
            f"--reference {reference}: no run of it; methods here: {', '.join(methods)}"
        )


def group_runs(runs: Sequence[Run], by: Sequence[str]) -> list[tuple[dict[str, Any], list[Run]]]:
    """Runs by the values of the ``by`` keys: [(group params, runs)], in a stable order."""
    groups: dict[str, tuple[dict[str, Any], list[Run]]] = {}
    for run in runs:
        values = run.params_dict
        group = {k: values.get(k) for k in by}
        label = json.dumps(group, sort_keys=True)
        groups.setdefault(label, (group, []))[1].append(run)
    return [groups[label] for label in sorted(groups, key=_sort_key(groups))]


def _sort_key(groups):
    def key(label: str):
        return tuple(_orderable(v) for v in groups[label][0].values())

    return key


def _orderable(value: Any) -> tuple[int, float, str]:
    if isinstance(value, int | float) and not isinstance(value, bool):
        return (0, float(value), "")
    return (1, 0.0, str(value))


def params_label(params: Mapping[str, Any]) -> str:
    """``delta=0.01, noise.position_std=0.09`` (``-`` for no swept setting)."""
    parts = []
    for k, v in params.items():
        name = "delta" if k == "controller.delta" else k
        parts.append(f"{name}={v:g}" if isinstance(v, int | float) else f"{name}={v}")
    return ", ".join(parts) or "-"
