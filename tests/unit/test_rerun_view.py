"""``ccmpc view``: the rerun recording of a run, read back (never a window): what is
logged equals trajectory.npz; bad input is one line and exit 2; the plan's end is
recorded by the run log."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from ccmpc import cli
from ccmpc.analysis import rerun_view
from ccmpc.components import ControlInfo
from ccmpc.errors import DataError, UsageError
from ccmpc.files import write_trajectory
from ccmpc.sim.log import RunLog
from ccmpc.world.shapes import euler_to_world_to_body

pytest.importorskip("rerun")  # the dev extra installs it: CI runs these
pytestmark = pytest.mark.unit

K, N, N_O, TS = 40, 2, 1, 0.01


def _run_arrays() -> dict[str, np.ndarray]:
    """A made-up run of K steps, 2 UAVs and 1 rotated obstacle, with every optional array."""
    rng = np.random.default_rng(3)
    t = TS * np.arange(K)
    B = N_O + N - 1
    status = np.zeros((K, N), dtype=np.int8)
    status[25:28, 1] = 9  # DIVERGED
    mode = np.zeros((K, N), dtype=np.int8)
    mode[25:30, 1] = 1  # recovery
    plan = rng.normal(size=(K, N, 3)).astype(np.float32)
    plan[:3, 0] = np.nan  # no plan yet
    return {
        "t": t,
        "p": rng.normal(size=(K, N, 3)),
        "p_hat": rng.normal(size=(K, N, 3)),
        "target": rng.normal(size=(K, N, 3)),
        "u": np.zeros((K, N, 4)),
        "uav_radius": np.array([0.1, 0.15]),
        "obstacle_p": rng.normal(size=(K, N_O, 3)),
        "obstacle_axes": np.array([[0.4, 0.2, 0.1]]),
        "obstacle_rotation": euler_to_world_to_body((0.3, -0.2, 1.1))[None],
        "solve_time": rng.uniform(0, 1e-3, size=(K, N)),
        "residual": rng.uniform(0, 1, size=(K, N)),
        "solver_status": status,
        "control_mode": mode,
        "chance_g": rng.normal(size=(K, N, B)),
        "clearance": rng.normal(size=(K, N, B)),
        "planned_last_position": plan,
    }


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """(arrays, what the recording reads back as)."""
    a = _run_arrays()
    path = tmp_path_factory.mktemp("view") / "run.rrd"
    rerun_view.write_recording(a, path, name="made-up", texts={"metrics.json": "{}"})
    return a, rerun_view.read_recording(path)


def _rows(data, component):
    return data.components[component]


def test_positions_estimates_and_targets_equal_the_npz(recorded):
    a, rec = recorded
    for i in range(N):
        for entity, key in (("true", "p"), ("estimate", "p_hat"), ("target", "target")):
            data = rec[f"/world/uav{i + 1}/{entity}"]
            np.testing.assert_allclose(data.sim_time, a["t"], atol=1e-9)
            logged = np.array([row[0] for row in _rows(data, "Points3D:positions")])
            np.testing.assert_allclose(logged, a[key][:, i], rtol=1e-6, atol=1e-6)  # float32
        style = rec[f"/world/uav{i + 1}/true [static]"]
        assert _rows(style, "Points3D:radii")[0] == pytest.approx([a["uav_radius"][i]])


def test_obstacles_are_ellipsoids_with_the_npz_axes_rotation_and_centres(recorded):
    a, rec = recorded
    static = rec["/world/obstacle1 [static]"]
    np.testing.assert_allclose(_rows(static, "Ellipsoids3D:half_sizes")[0], a["obstacle_axes"])
    q = np.array(_rows(static, "Ellipsoids3D:quaternions")[0][0])  # x, y, z, w
    # the quaternion turns the body axes into the world frame: rows of world->body
    for axis in range(3):
        e = np.eye(3)[axis]
        v, w = q[:3], q[3]
        rotated = e + 2 * w * np.cross(v, e) + 2 * np.cross(v, np.cross(v, e))
        np.testing.assert_allclose(rotated, a["obstacle_rotation"][0][axis], atol=1e-6)
    centres = np.array([r[0] for r in _rows(rec["/world/obstacle1"], "Ellipsoids3D:centers")])
    np.testing.assert_allclose(centres, a["obstacle_p"][:, 0], atol=1e-6)


def test_plans_run_from_the_estimate_to_the_plans_end(recorded):
    a, rec = recorded
    strips = _rows(rec["/world/uav1/plan"], "LineStrips3D:strips")
    assert len(strips) == K and all(row == [] for row in strips[:3])  # no plan: no strip
    for k in (3, 17, K - 1):
        np.testing.assert_allclose(
            strips[k][0], [a["p_hat"][k, 0], a["planned_last_position"][k, 0]], atol=1e-6
        )


def test_solver_series_hold_the_status_residual_and_mode(recorded):
    a, rec = recorded
    for entity, key in (
        ("/solver/status", "solver_status"),
        ("/solver/residual", "residual"),
        ("/solver/mode", "control_mode"),
    ):
        rows = _rows(rec[entity], "Scalars:scalars")
        np.testing.assert_allclose(np.array(rows), a[key])
    names = _rows(rec["/solver/status [static]"], "SeriesLines:names")[0]
    assert names == ["UAV 1", "UAV 2"]
    ms = np.array(_rows(rec["/solver/solve_time_ms"], "Scalars:scalars"))
    np.testing.assert_allclose(ms, 1e3 * a["solve_time"])


def test_margins_are_per_uav_and_body_in_the_records_order(recorded):
    a, rec = recorded
    g_obs = np.array(_rows(rec["/margins/g_obstacle/uav2"], "Scalars:scalars"))
    g_uav = np.array(_rows(rec["/margins/g_uav/uav2"], "Scalars:scalars"))
    clearance = np.array(_rows(rec["/margins/clearance_m/uav2"], "Scalars:scalars"))
    np.testing.assert_allclose(g_obs, a["chance_g"][:, 1, :N_O])
    np.testing.assert_allclose(g_uav, a["chance_g"][:, 1, N_O:])
    np.testing.assert_allclose(clearance, a["clearance"][:, 1])
    names = _rows(rec["/margins/clearance_m/uav2 [static]"], "SeriesLines:names")[0]
    assert names == rerun_view.body_names(N, N_O, 1) == ["obstacle1", "uav1"]


def test_status_and_mode_changes_are_events(recorded):
    _, rec = recorded
    events = rec["/events"]
    texts = [row[0] for row in _rows(events, "TextLog:text")]
    assert texts[:2] == ["UAV 1: status OK, mode nominal", "UAV 2: status OK, mode nominal"]
    assert "UAV 2: status DIVERGED, mode recovery" in texts
    assert events.sim_time[texts.index("UAV 2: status DIVERGED, mode recovery")] == pytest.approx(
        25 * TS
    )
    assert _rows(rec["/run/metrics.json [static]"], "TextDocument:text") == [["{}"]]


def test_a_run_without_the_optional_arrays_still_records(tmp_path):
    a = {k: v for k, v in _run_arrays().items() if k in rerun_view.REQUIRED}
    a["obstacle_p"] = np.zeros((K, 0, 3))
    a["obstacle_axes"] = np.zeros((0, 3))
    a["obstacle_rotation"] = np.zeros((0, 3, 3))
    rec = rerun_view.read_recording(rerun_view.write_recording(a, tmp_path / "r.rrd"))
    assert "/world/uav2/true" in rec and "/tracking/error_m" in rec
    assert not any(e.startswith(("/world/obstacle", "/margins", "/events")) for e in rec)
    assert "/world/uav1/plan" not in rec and "/solver/status" not in rec
    error = np.array(_rows(rec["/tracking/error_m"], "Scalars:scalars"))
    np.testing.assert_allclose(error, np.linalg.norm(a["p"] - a["target"], axis=2), rtol=1e-12)


def test_summary_lists_every_entity_with_its_rows(recorded, tmp_path):
    a, _ = recorded
    path = rerun_view.write_recording(a, tmp_path / "s.rrd")
    summary = dict(rerun_view.recording_summary(path))
    assert summary["/world/uav1/true"] == K and summary["/world/obstacle1 [static]"] == 1
    assert not list(tmp_path.glob(".*tmp*"))  # written to a temporary name and renamed


# ------------------------------------------------------------------ the command
def _run_dir(tmp_path, arrays=None):
    write_trajectory(tmp_path / "trajectory.npz", _run_arrays() if arrays is None else arrays)
    (tmp_path / "metrics.json").write_text('{"scenario": "made-up"}\n')
    return tmp_path


@pytest.mark.parametrize(
    ("display", "flags", "opened"),
    [
        ({"DISPLAY": ":0"}, [], True),
        ({"WAYLAND_DISPLAY": "w"}, ["--no-open"], False),
        ({}, [], False),
    ],
)
def test_view_opens_the_viewer_only_with_a_display(
    monkeypatch, tmp_path, capsys, display, flags, opened
):
    calls = []
    monkeypatch.setattr(rerun_view, "open_viewer", calls.append)
    for name in ("DISPLAY", "WAYLAND_DISPLAY"):
        monkeypatch.delenv(name, raising=False)
    for name, value in display.items():
        monkeypatch.setenv(name, value)
    run_dir = _run_dir(tmp_path)
    assert cli.main(["view", str(run_dir), *flags]) == 0
    out = capsys.readouterr().out
    assert f"wrote {run_dir / 'recording.rrd'}" in out
    assert calls == ([run_dir / "recording.rrd"] if opened else [])
    assert ("opened the rerun viewer" in out) == opened
    texts = rerun_view.read_recording(run_dir / "recording.rrd")["/run/metrics.json [static]"]
    assert texts.components["TextDocument:text"] == [['{"scenario": "made-up"}\n']]


def test_view_writes_where_out_says(tmp_path, capsys):
    run_dir = _run_dir(tmp_path / "run")
    out = tmp_path / "elsewhere" / "x.rrd"
    assert cli.main(["view", str(run_dir), "--out", str(out), "--no-open"]) == 0
    assert out.is_file() and not (run_dir / "recording.rrd").exists()


def _bad(tmp_path, case):
    if case == "missing folder":
        return tmp_path / "nope", "nope: no such folder"
    if case == "no trajectory":
        return tmp_path, "no trajectory.npz"
    if case == "corrupt":
        (tmp_path / "trajectory.npz").write_bytes(b"PK\x03\x04 not a zip")
        return tmp_path, "trajectory.npz: unreadable trajectory"
    a = _run_arrays()
    if case == "no positions":
        del a["p"]
        return _run_dir(tmp_path, a), "trajectory.npz: no array p"
    a["chance_g"] = a["chance_g"][:, :, :1]
    return _run_dir(tmp_path, a), "trajectory.npz: array chance_g has shape (40, 2, 1)"


@pytest.mark.parametrize(
    "case", ["missing folder", "no trajectory", "corrupt", "no positions", "wrong shape"]
)
def test_bad_run_folder_is_one_line_naming_the_file_exit_2(tmp_path, capsys, case):
    run_dir, needle = _bad(tmp_path, case)
    if run_dir.is_dir():
        (run_dir / "recording.rrd").write_bytes(b"keep me")
    assert cli.main(["view", str(run_dir), "--no-open"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ccmpc: error: ") and needle in err
    assert len(err.strip().splitlines()) == 1
    if run_dir.is_dir():
        assert (run_dir / "recording.rrd").read_bytes() == b"keep me"
    with pytest.raises(
        DataError if case in ("corrupt", "no positions", "wrong shape") else UsageError
    ):
        rerun_view.load_run(run_dir)


def test_without_rerun_the_error_names_the_extra(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "rerun", None)  # import rerun -> ImportError
    assert cli.main(["view", str(_run_dir(tmp_path)), "--no-open"]) == 2
    err = capsys.readouterr().err
    assert err == "ccmpc: error: ccmpc view needs rerun-sdk: pip install 'ccmpc[view]'\n"
    assert not (tmp_path / "recording.rrd").exists()


def test_display_needs_display_or_wayland():
    assert rerun_view.display_available({"DISPLAY": ":1"})
    assert rerun_view.display_available({"WAYLAND_DISPLAY": "wayland-0"})
    assert not rerun_view.display_available({"DISPLAY": ""})
    assert not rerun_view.display_available({})


# ------------------------------------------------------------------ the log
def test_run_log_keeps_the_plans_end_as_float32_nan_without_a_plan():
    log = RunLog(np.arange(4) * 0.1, n=2, n_u=4, n_o=0, record_timing=False)
    end = np.array([1.0, 2.0, 3.0])
    log.command(0, 0, np.zeros(4), ControlInfo(planned_last_position=end), 0.0, 0.0, np.zeros(3))
    log.command(0, 1, np.zeros(4), ControlInfo(), 0.0, 0.0, np.zeros(3))
    assert log.planned_last_position.dtype == np.float32
    assert log.planned_last_position[0, 0].tolist() == [1.0, 2.0, 3.0]
    assert np.all(np.isnan(log.planned_last_position[0, 1]))
    log.truncate(2)
    assert log.planned_last_position.shape == (2, 2, 3)
