"""``runs.jsonl``: one JSON object per finished run, appended whole, flushed and fsynced.

A line is only ever written in one ``write`` call of a complete, newline-ended
record, so a crash (even SIGKILL) can at worst leave a *torn last line* (a
prefix without its newline). :func:`open_store` detects it when a sweep starts
or resumes, cuts the file back to the last complete line (keeping a copy of the
torn bytes in ``runs.jsonl.torn`` for inspection) and reports it. Nothing read
back is unpickled: lines are JSON.

A folder belongs to one sweep: one scenario (by content hash) and one
duration. Given ``sweep=(scenario_hash, duration_s)``, :func:`open_store`
refuses (:class:`~ccmpc.errors.UsageError`, before touching the file) a
runs.jsonl holding a record of another scenario or duration, or a record
without a scenario hash, instead of mixing them. A complete line that is not a
run record (not JSON, no key fields, malformed metrics) is a
:class:`~ccmpc.errors.DataError` naming the file and line; the file is left as
it is.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ccmpc.analysis.run_records import record_key, record_metrics
from ccmpc.errors import DataError, UsageError

__all__ = ["RunStore", "open_store"]


@dataclass
class RunStore:
    """Append-only store of finished runs."""

    path: Path
    records: list[dict[str, Any]] = field(default_factory=list)
    keys: set[str] = field(default_factory=set)
    repaired_bytes: int = 0

    def append(self, record: dict[str, Any]) -> bool:
        """Append one run; returns False (and writes nothing) if its key is already there."""
        key = record_key(record)
        if key in self.keys:
            return False
        line = (json.dumps(record, sort_keys=True) + "\n").encode()
        fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            written = os.write(fd, line)
            if written != len(line):  # pragma: no cover - a full disk
                raise OSError(f"short write to {self.path}")
            os.fsync(fd)
        finally:
            os.close(fd)
        self.records.append(record)
        self.keys.add(key)
        return True


def _check_same_sweep(path: Path, records: list[dict[str, Any]], sweep: tuple[str, float]) -> None:
    digest, duration_s = sweep
    for record in records:
        theirs = record.get("scenario_hash")
        if theirs is None:
            raise UsageError(
                f"{path.parent}: holds runs recorded without a scenario hash (an older "
                "sweep), which cannot be told apart from this one; use another --out"
            )
        if theirs != digest or record.get("duration_s") != duration_s:
            raise UsageError(
                f"{path.parent}: holds runs of another sweep (scenario "
                f"{record.get('scenario')!r} hash {theirs[:12]}, "
                f"{_seconds(record.get('duration_s'))}; this sweep: hash {digest[:12]}, "
                f"{_seconds(duration_s)}); use another --out"
            )


def _seconds(value: Any) -> str:
    return f"{value:g} s" if isinstance(value, int | float) else f"duration {value!r}"


def open_store(path: str | os.PathLike[str], *, sweep: tuple[str, float] | None = None) -> RunStore:
    """Read (and if needed repair) ``runs.jsonl``; creates the folder if missing.

    ``sweep``: (scenario hash, duration in s) of the sweep about to run here;
    records of any other sweep raise :class:`~ccmpc.errors.UsageError` before
    the file is repaired or written; a corrupt complete line raises
    :class:`~ccmpc.errors.DataError` naming the file and line.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    store = RunStore(path)
    if not path.exists():
        return store
    data = path.read_bytes()
    good_end = data.rfind(b"\n") + 1  # everything up to the last newline is complete
    torn = data[good_end:]
    for number, raw in enumerate(data[:good_end].splitlines(), start=1):
        if not raw.strip():
            continue
        try:
            record = json.loads(raw)
            key = record_key(record)
            record_metrics(record)
        except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError) as exc:
            reason = f"missing key {exc}" if isinstance(exc, KeyError) else str(exc)
            raise DataError(
                f"{path}:{number}: not a run record ({reason}); move the file away to start over"
            ) from None
        except DataError as exc:
            raise DataError(
                f"{path}:{number}: not a run record ({exc}); move the file away to start over"
            ) from None
        if key not in store.keys:
            store.records.append(record)
            store.keys.add(key)
    if sweep is not None:
        _check_same_sweep(path, store.records, sweep)
    if torn:
        torn_path = path.with_name(path.name + ".torn")
        with open(torn_path, "ab") as handle:
            handle.write(torn + b"\n")
        with open(path, "r+b") as handle:
            handle.truncate(good_end)
            handle.flush()
            os.fsync(handle.fileno())
        store.repaired_bytes = len(torn)
    return store
