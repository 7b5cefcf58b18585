"""Writing and reading a run's trajectory reproducibly.

``trajectory.npz`` is written with fixed zip timestamps so that the same run
gives the same bytes (the reproducibility test compares files byte for byte).
It is written through :mod:`ccmpc.files` (a temporary name, then a rename), so
a failed or interrupted run never leaves a half-written file and never
replaces an earlier result.
"""

from __future__ import annotations

import io
import os
import zipfile
from pathlib import Path

import numpy as np

from ccmpc.errors import DataError
from ccmpc.files import atomic_write_bytes

__all__ = [
    "load_trajectory",
    "trajectory_bytes",
    "write_trajectory",
]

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


def write_trajectory(path: Path, arrays: dict[str, np.ndarray]) -> None:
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
