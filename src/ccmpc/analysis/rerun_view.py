"""A finished run as a rerun recording (``ccmpc view RUN_DIR``).

The recording (an ``.rrd`` file, opened by the rerun viewer that ships with
``rerun-sdk``: ``pip install 'ccmpc[view]'``) holds, on the timeline
``sim_time`` (a duration: the run's t, s; the control step is k = t / Ts):

* ``world/uav{i}/true``, ``world/uav{i}/estimate``, ``world/uav{i}/target``
  (``Points3D``, m): the true position (drawn with the UAV's radius), the
  filter's estimate and the formation target of UAV i (1-based) at each step;
* ``world/uav{i}/plan`` (``LineStrips3D``, m): from the estimate to where the
  controller's plan ends, at the end of the horizon (``planned_last_position``
  of trajectory.npz; absent for runs written before that array, no strip at the
  steps without a plan);
* ``world/uav{i}/path``, ``world/uav{i}/target_path``, ``world/obstacle{o}/path``
  (static ``LineStrips3D``, m): the whole paths;
* ``world/obstacle{o}`` (``Ellipsoids3D``, m): the centre at each step; the
  semi-axes (``half_sizes`` = ``obstacle_axes``) and the orientation
  (``quaternions`` x, y, z, w, body to world: the transpose of
  ``obstacle_rotation``) are static;
* time series, one series per UAV (named ``UAV i``): ``solver/residual`` (||F||),
  ``solver/status`` (the :class:`~ccmpc.ocp.status.SolverStatus` code, -1 before
  any step), ``solver/mode`` (0 nominal, 1 recovery, 2 brake),
  ``solver/solve_time_ms`` (ms) and ``tracking/error_m`` (m, true position to
  target); and per UAV, one series per other body (named ``obstacle{o}`` or
  ``uav{j}``, the records' order; with compact records, each body the UAV's OCP
  held at some step, NaN at the other steps): ``margins/g_obstacle/uav{i}`` (stage-0 chance
  g, dimensionless: in the space where the enlarged ellipsoid is the unit ball),
  ``margins/g_uav/uav{i}`` (stage-0 chance g, m) and ``margins/clearance_m/uav{i}``
  (true surface gap, m), from the per-step records (:mod:`ccmpc.sim.records`)
  where the run has them;
* ``events`` (``TextLog``): each change of a UAV's solver status or control mode;
* ``run/metrics.json`` and ``run/scenario.toml`` (static ``TextDocument``): the
  run folder's files where present.

Series of one plot share an entity (each entity row carries its own row id and
time: one entity per series would triple the file). :func:`read_recording`
reads a recording back into arrays (for tests and summaries, without a viewer
or a display).

(About 450 lines: the loading checks of every array, one writer per entity kind,
the blueprint and the reader; splitting them would scatter one file format.)
"""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from ccmpc.analysis.pair_records import COMPACT_NAMES, PairRecords, pair_records
from ccmpc.analysis.run_records import output_file
from ccmpc.errors import DataError, UsageError
from ccmpc.files import atomic_path, load_trajectory

__all__ = [
    "RECORDING_NAME",
    "EntityData",
    "body_names",
    "display_available",
    "load_run",
    "open_viewer",
    "read_recording",
    "recording_summary",
    "require_rerun",
    "write_recording",
]

#: the recording's file name inside a run folder
RECORDING_NAME = "recording.rrd"
#: the arrays of trajectory.npz a recording needs
REQUIRED = ("t", "p", "p_hat", "target", "uav_radius", "obstacle_p", "obstacle_axes",
            "obstacle_rotation")  # fmt: skip
_TEXT_FILES = ("metrics.json", "scenario.toml")
_PALETTE = np.array(
    [
        [31, 119, 180],
        [255, 127, 14],
        [44, 160, 44],
        [214, 39, 40],
        [148, 103, 189],
        [140, 86, 75],
        [227, 119, 194],
        [127, 127, 127],
        [188, 189, 34],
        [23, 190, 207],
    ],
    dtype=np.uint8,
)
_OBSTACLE_RGBA = (200, 60, 60, 140)
_MODE_NAMES = {0: "nominal", 1: "recovery", 2: "brake"}


def require_rerun() -> ModuleType:
    """The ``rerun`` module, or a :class:`UsageError` naming the extra to install."""
    try:
        import rerun
    except ImportError:
        raise UsageError("ccmpc view needs rerun-sdk: pip install 'ccmpc[view]'") from None
    return rerun


# ------------------------------------------------------------------ input
def load_run(run_dir: str | os.PathLike[str]) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """The arrays of ``RUN_DIR/trajectory.npz`` (checked) and the text of the folder's
    metrics.json / scenario.toml where present (name -> text).

    Raises :class:`UsageError` for a missing folder or trajectory.npz and
    :class:`DataError` naming the file for a corrupt or incomplete one.
    """
    run_dir = Path(run_dir)
    path = output_file(run_dir, "trajectory.npz", "`ccmpc run`")
    arrays = load_trajectory(path)
    _check_arrays(path, arrays)
    texts = {}
    for name in _TEXT_FILES:
        with_text = run_dir / name
        if with_text.is_file():
            texts[name] = with_text.read_text(errors="replace")
    return arrays, texts


def _check_arrays(path: Path, a: dict[str, np.ndarray]) -> None:
    missing = [k for k in REQUIRED if k not in a]
    if missing:
        raise DataError(f"{path}: no array {', '.join(missing)} (not a ccmpc trajectory)")
    K, n = a["t"].shape[0], a["uav_radius"].shape[0]
    n_o = a["obstacle_axes"].shape[0] if a["obstacle_axes"].ndim == 2 else -1
    expected = {
        "t": (K,),
        "p": (K, n, 3),
        "p_hat": (K, n, 3),
        "target": (K, n, 3),
        "obstacle_p": (K, n_o, 3),
        "obstacle_axes": (n_o, 3),
        "obstacle_rotation": (n_o, 3, 3),
        "planned_last_position": (K, n, 3),
    }
    for key in ("residual", "solver_status", "control_mode", "solve_time"):
        expected[key] = (K, n)
    for key in ("chance_g", "clearance"):
        expected[key] = (K, n, n_o + n - 1)
    for key, shape in expected.items():
        if key in a and a[key].shape != shape:
            raise DataError(f"{path}: array {key} has shape {a[key].shape}, expected {shape}")
    lengths = {k: a[k].shape[0] for k in COMPACT_NAMES.values() if k in a}
    if len(set(lengths.values())) > 1:
        raise DataError(f"{path}: the record arrays differ in length: {lengths}")
    if K == 0:
        raise DataError(f"{path}: the run has no steps")


# ------------------------------------------------------------------ writing
def write_recording(
    arrays: dict[str, np.ndarray],
    path: str | os.PathLike[str],
    *,
    name: str = "ccmpc run",
    texts: dict[str, str] | None = None,
) -> Path:
    """Write the run ``arrays`` (trajectory.npz's) as a rerun recording at ``path``
    (via a temporary file and a rename); returns the path. ``name`` is the
    recording's name in the viewer; ``texts``: documents to attach (name -> text)."""
    rr = require_rerun()
    path = Path(path)
    rec = rr.RecordingStream("ccmpc")  # a fresh recording id: two runs never merge
    with atomic_path(path) as tmp:
        rec.save(tmp, default_blueprint=_blueprint(arrays))
        try:
            rec.send_recording_name(name)
            _log_run(rr, rec, arrays, texts or {})
            rec.flush()
        finally:
            rec.disconnect()  # closes the file
    return path


def _log_run(rr, rec, a: dict[str, np.ndarray], texts: dict[str, str]) -> None:
    times = [rr.TimeColumn("sim_time", duration=a["t"])]
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    for name, text in texts.items():
        rec.log(f"run/{name}", rr.TextDocument(text), static=True)
    _log_uavs(rr, rec, a, times)
    _log_plans(rr, rec, a, times)
    _log_obstacles(rr, rec, a, times)
    _log_solver(rr, rec, a, times)
    _log_margins(rr, rec, a, times)
    _log_events(rr, rec, a)


def _uav_color(i: int) -> np.ndarray:
    return _PALETTE[i % len(_PALETTE)]


def _points(rr, rec, path: str, times, positions: np.ndarray, **style) -> None:
    """One point per step (positions (K, 3), m) with a static style (radii in m, ...)."""
    rec.log(path, rr.Points3D.from_fields(**style), static=True)
    rec.send_columns(path, times, rr.Points3D.columns(positions=positions))


def _log_uavs(rr, rec, a, times) -> None:
    """True positions (drawn with the UAV's radius, m), estimates, targets, paths."""
    for i in range(a["p"].shape[1]):
        base, color = f"world/uav{i + 1}", _uav_color(i)
        r = float(a["uav_radius"][i])
        _points(
            rr,
            rec,
            f"{base}/true",
            times,
            a["p"][:, i],
            radii=r,
            colors=color,
            labels=f"UAV {i + 1}",
        )
        _points(rr, rec, f"{base}/estimate", times, a["p_hat"][:, i], radii=0.3 * r, colors=color)
        _points(
            rr, rec, f"{base}/target", times, a["target"][:, i], radii=0.4 * r, colors=(*color, 110)
        )
        path = rr.LineStrips3D([a["p"][:, i]], colors=color, radii=0.01)
        rec.log(f"{base}/path", path, static=True)
        target_path = rr.LineStrips3D([a["target"][:, i]], colors=(*color, 90), radii=0.005)
        rec.log(f"{base}/target_path", target_path, static=True)


def _log_plans(rr, rec, a, times) -> None:
    """A segment from the estimate to the plan's end at each step (steps with no plan:
    no segment)."""
    if "planned_last_position" not in a:
        return
    plan = a["planned_last_position"].astype(float)
    for i in range(plan.shape[1]):
        has = np.all(np.isfinite(plan[:, i]), axis=1)
        strips = np.stack([a["p_hat"][has, i], plan[has, i]], axis=1)  # (m, 2, 3)
        base = f"world/uav{i + 1}/plan"
        rec.log(base, rr.LineStrips3D.from_fields(colors=_uav_color(i), radii=0.008), static=True)
        columns = rr.LineStrips3D.columns(strips=strips).partition(has.astype(np.int32))
        rec.send_columns(base, times, columns)


def _log_obstacles(rr, rec, a, times) -> None:
    """Ellipsoids: semi-axes and orientation static, centre per step (m)."""
    for o in range(a["obstacle_axes"].shape[0]):
        base = f"world/obstacle{o + 1}"
        rec.log(
            base,
            rr.Ellipsoids3D.from_fields(
                half_sizes=[a["obstacle_axes"][o]],
                quaternions=[_quaternion_xyzw(a["obstacle_rotation"][o].T)],
                colors=[_OBSTACLE_RGBA],
                fill_mode=rr.components.FillMode.Solid,
                labels=[f"obstacle {o + 1}"],
            ),
            static=True,
        )
        rec.send_columns(base, times, rr.Ellipsoids3D.columns(centers=a["obstacle_p"][:, o]))
        rec.log(
            f"{base}/path",
            rr.LineStrips3D([a["obstacle_p"][:, o]], colors=_OBSTACLE_RGBA[:3], radii=0.005),
            static=True,
        )


def _quaternion_xyzw(body_to_world: np.ndarray) -> np.ndarray:
    """The unit quaternion (x, y, z, w) of a rotation matrix (body to world)."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(body_to_world).as_quat()


def _series(rr, rec, path: str, times, values: np.ndarray, names: list[str], colors) -> None:
    """Scalars (K, m) as m named series of one entity (one entity per plot keeps the
    recording small: each entity row carries its own row id and time)."""
    values = np.asarray(values, dtype=float)
    K, m = values.shape
    if m == 0:
        return
    rec.log(path, rr.SeriesLines(names=names, colors=colors), static=True)
    columns = rr.Scalars.columns(scalars=values.reshape(-1)).partition(np.full(K, m))
    rec.send_columns(path, times, columns)


def _log_solver(rr, rec, a, times) -> None:
    """||F||, status code, control mode, solve time (ms) and tracking error (m), one
    series per UAV."""
    n = a["p"].shape[1]
    names = [f"UAV {i + 1}" for i in range(n)]
    colors = [_uav_color(i) for i in range(n)]
    series = {
        "solver/residual": a.get("residual"),
        "solver/status": a.get("solver_status"),
        "solver/mode": a.get("control_mode"),
        "solver/solve_time_ms": None if "solve_time" not in a else 1e3 * a["solve_time"],
        "tracking/error_m": np.linalg.norm(a["p"] - a["target"], axis=2),
    }
    for path, values in series.items():
        if values is not None:
            _series(rr, rec, path, times, values, names, colors)


def body_names(n: int, n_o: int, i: int) -> list[str]:
    """The other bodies of UAV i (0-based) in the records' order: the obstacles, then
    the other UAVs by index (names 1-based: ``obstacle1``, ``uav2``, ...)."""
    return [f"obstacle{o + 1}" for o in range(n_o)] + [f"uav{j + 1}" for j in range(n) if j != i]


def _log_margins(rr, rec, a, times) -> None:
    """Per UAV, one series per other body: the stage-0 chance g (obstacles and UAVs
    apart: their units differ) and the true clearance (m); from compact records, one
    series per body the UAV ever recorded (NaN at the steps without its record)."""
    n, n_o = a["p"].shape[1], a["obstacle_axes"].shape[0]
    compact = pair_records(a) if COMPACT_NAMES["step"] in a else None
    for i in range(n):
        names = body_names(n, n_o, i)
        colors = [_OBSTACLE_RGBA[:3]] * n_o + [_uav_color(j) for j in range(n) if j != i]
        if compact is None:
            bodies = np.arange(n_o + n - 1)
            g, clearance = _dense_series(a, "chance_g", i), _dense_series(a, "clearance", i)
        else:
            bodies, g, clearance = _compact_series(compact, i)
        uav = f"uav{i + 1}"
        names = [names[b] for b in bodies]
        colors = [colors[b] for b in bodies]
        split = int(np.searchsorted(bodies, n_o))
        if g is not None:
            _series(rr, rec, f"margins/g_obstacle/{uav}", times, g[:, :split], names[:split],
                    colors[:split])  # fmt: skip
            _series(rr, rec, f"margins/g_uav/{uav}", times, g[:, split:], names[split:],
                    colors[split:])  # fmt: skip
        if clearance is not None:
            _series(rr, rec, f"margins/clearance_m/{uav}", times, clearance, names, colors)


def _dense_series(a, key: str, i: int) -> np.ndarray | None:
    return a[key][:, i] if key in a else None


def _compact_series(records: PairRecords, i: int) -> tuple[np.ndarray, ...]:
    """UAV i's recorded bodies (ascending) and its g and clearance (K, bodies), NaN
    where a body has no record (clearance None when the records have none)."""
    mine = records.of_uav(i)
    bodies, column = np.unique(records.body[mine], return_inverse=True)
    K = records.shape[0]
    g = np.full((K, bodies.size), np.nan)
    g[records.step[mine], column] = records.chance_g[mine]
    clearance = None
    if records.clearance is not None:
        clearance = np.full((K, bodies.size), np.nan)
        clearance[records.step[mine], column] = records.clearance[mine]
    return bodies, g, clearance


def _log_events(rr, rec, a) -> None:
    """A text line at every step where a UAV's solver status or control mode changes
    (and at its first step)."""
    if "solver_status" not in a or "control_mode" not in a:
        return
    t, status, mode = a["t"], a["solver_status"], a["control_mode"]
    changed = np.ones(status.shape, dtype=bool)
    changed[1:] = (status[1:] != status[:-1]) | (mode[1:] != mode[:-1])
    for k, i in zip(*np.nonzero(changed), strict=True):
        rec.set_time("sim_time", duration=float(t[k]))
        code, m = int(status[k, i]), int(mode[k, i])
        level = "WARN" if m != 0 or _failed(code) else "INFO"
        text = f"UAV {i + 1}: status {_status_name(code)}, mode {_MODE_NAMES.get(m, m)}"
        rec.log("events", rr.TextLog(text, level=level))


def _status_name(code: int) -> str:
    from ccmpc.ocp.status import SolverStatus

    try:
        return SolverStatus(int(code)).name
    except ValueError:
        return "none" if code < 0 else str(int(code))


def _failed(code: int) -> bool:
    from ccmpc.ocp.status import FIRST_FAILURE

    return int(code) >= FIRST_FAILURE


def _blueprint(a: dict[str, np.ndarray]) -> Any:
    """The viewer's layout: the 3D scene beside tabs of time series."""
    import rerun.blueprint as rrb

    plots = [
        rrb.TimeSeriesView(origin="solver/residual", name="||F||"),
        rrb.TimeSeriesView(origin="solver/status", name="solver status"),
        rrb.TimeSeriesView(origin="solver/mode", name="control mode"),
        rrb.TimeSeriesView(origin="tracking/error_m", name="tracking error [m]"),
        rrb.TimeSeriesView(origin="margins/clearance_m", name="clearance [m]"),
        rrb.TimeSeriesView(origin="margins/g_uav", name="stage-0 g, UAVs [m]"),
    ]
    if a["obstacle_axes"].shape[0] > 0:
        plots.append(rrb.TimeSeriesView(origin="margins/g_obstacle", name="stage-0 g, obstacles"))
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(origin="world", name="3D"),
                rrb.TextLogView(origin="events", name="solver events"),
                row_shares=[4, 1],
            ),
            rrb.Tabs(*plots),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


# ------------------------------------------------------------------ viewer
def display_available(environ: dict[str, str] | None = None) -> bool:
    """Whether a graphical display exists (DISPLAY or WAYLAND_DISPLAY set)."""
    env = os.environ if environ is None else environ
    return bool(env.get("DISPLAY") or env.get("WAYLAND_DISPLAY"))


def open_viewer(path: Path) -> None:
    """Start the rerun viewer on ``path`` as a detached process (returns at once)."""
    subprocess.Popen(
        [sys.executable, "-m", "rerun", str(path)],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )


# ------------------------------------------------------------------ reading back
@dataclass
class EntityData:
    """One entity of a recording: its rows' ``sim_time`` (s; None for static data) and
    each component's values per row (``"Points3D:positions"`` -> list of rows)."""

    sim_time: np.ndarray | None
    components: dict[str, list]

    @property
    def rows(self) -> int:
        return len(next(iter(self.components.values()), []))


def read_recording(path: str | os.PathLike[str]) -> dict[str, EntityData]:
    """A recording's data by entity path (``"/world/uav1/true"``), temporal and static
    data under separate keys (static ones end in ``" [static]"``); rows in time order."""
    require_rerun()
    from rerun.chunk import RrdReader

    parts: dict[str, list] = {}
    for chunk in RrdReader(str(path)).stream():
        key = chunk.entity_path + (" [static]" if chunk.is_static else "")
        parts.setdefault(key, []).append(chunk.to_record_batch())
    return {key: _entity(batches) for key, batches in sorted(parts.items())}


def _entity(batches: list) -> EntityData:
    sim_time, components = [], {}
    for batch in batches:
        names = batch.schema.names
        if "sim_time" in names:
            ns = batch.column("sim_time").cast("int64").to_numpy(zero_copy_only=False)
            sim_time.append(ns * 1e-9)
        for name in names:
            if ":" in name:  # "Archetype:component"; skips RowId and the timelines
                components.setdefault(name, []).extend(batch.column(name).to_pylist())
    if not sim_time:
        return EntityData(None, components)
    t = np.concatenate(sim_time)
    if any(len(v) != t.size for v in components.values()):  # components in other rows
        return EntityData(t, components)
    order = np.argsort(t, kind="stable")
    return EntityData(t[order], {k: [v[j] for j in order] for k, v in components.items()})


def recording_summary(path: str | os.PathLike[str]) -> list[tuple[str, int]]:
    """(entity path, number of rows) of every entity in the recording."""
    return [(key, data.rows) for key, data in read_recording(path).items()]
