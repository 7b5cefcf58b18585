"""Writing files atomically (to a temporary name beside the target, then renamed) and
reading and writing a run's ``trajectory.npz`` reproducibly.

A failed or interrupted write never leaves a half-written file and never replaces
an earlier one. ``trajectory.npz`` is written with sorted members and fixed zip
timestamps, so that the same run gives the same bytes (the reproducibility checks
compare files byte for byte). This module imports nothing of ccmpc but its errors,
so every layer (the generic solver's code cache, the simulation's outputs, the
analysis' reports and readers) writes and reads through it.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import tempfile
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from ccmpc.errors import DataError

__all__ = [
    "atomic_path",
    "atomic_write_bytes",
    "atomic_write_json",
    "atomic_write_text",
    "load_trajectory",
    "trajectory_bytes",
    "write_trajectory",
]


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary path beside ``path`` to write to; renamed onto ``path`` (fsynced,
    mode 0644) when the block ends normally, removed if it raises.

    The temporary name ends in ``.tmp`` plus ``path``'s suffix, so writers that
    choose the format by extension (matplotlib, Pillow, ffmpeg) pick the right one.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(
        dir=path.parent, prefix=f".{path.name}.", suffix=f".tmp{path.suffix}"
    )
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        with open(tmp, "rb+") as handle:
            os.fsync(handle.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` via a temporary file and rename."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def atomic_write_json(path: str | os.PathLike[str], obj: Any) -> None:
    """Write ``obj`` as indented JSON (and a newline) via a temporary file and rename."""
    atomic_write_bytes(path, (json.dumps(obj, indent=2) + "\n").encode())


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` via a temporary file and rename."""
    atomic_write_bytes(path, text.encode())


_EPOCH = (1980, 1, 1, 0, 0, 0)


def trajectory_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    """An .npz archive with deterministic bytes (sorted names, fixed timestamps)."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for name in sorted(arrays):
            member = io.BytesIO()
            np.lib.format.write_array(
                member, np.ascontiguousarray(arrays[name]), allow_pickle=False
            )
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_EPOCH)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            archive.writestr(info, member.getvalue())
    return buffer.getvalue()


def write_trajectory(path: str | os.PathLike[str], arrays: dict[str, np.ndarray]) -> None:
    """Write ``arrays`` as a reproducible .npz archive, atomically."""
    atomic_write_bytes(path, trajectory_bytes(arrays))


def load_trajectory(path: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """Read a trajectory.npz (never unpickles); :class:`~ccmpc.errors.DataError`
    naming the file if it is missing, truncated or not an .npz archive.

    Examples:
        >>> import pathlib, tempfile
        >>> import ccmpc
        >>> out = pathlib.Path(tempfile.mkdtemp()) / "run"
        >>> scenario = ccmpc.builtin_scenario("paper-dynamic-obstacles")
        >>> _ = ccmpc.write_run(ccmpc.simulate(scenario, duration=0.5), out)
        >>> arrays = ccmpc.load_trajectory(out / "trajectory.npz")
        >>> arrays["p"].shape, float(arrays["t"][-1])
        ((51, 3, 3), 0.5)
    """
    try:
        data = np.load(path, allow_pickle=False)
        if not isinstance(data, np.lib.npyio.NpzFile):
            raise ValueError("a single array, not an .npz archive")
        with data:
            return {k: data[k] for k in data.files}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        if "pickle" in reason:  # numpy's guess for bytes it does not recognise
            reason = "not an .npz archive"
        raise DataError(f"{path}: unreadable trajectory ({reason})") from None
