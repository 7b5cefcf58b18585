"""``ccmpc view`` of a real (short) ``ccmpc run``, read back without a viewer: the
recording holds the run's positions, obstacles, plans and solver status."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from ccmpc.analysis import rerun_view
from ccmpc.files import load_trajectory

pytest.importorskip("rerun")  # the dev extra installs it: CI runs these
pytestmark = pytest.mark.integration


def _ccmpc(*args, env=None):
    return subprocess.run(
        [sys.executable, "-m", "ccmpc.cli", *args], capture_output=True, text=True, env=env
    )


@pytest.fixture(scope="module")
def viewed(tmp_path_factory):
    """(trajectory arrays, `ccmpc view` process, recording read back) of a 1 s run."""
    out = tmp_path_factory.mktemp("run")
    run = _ccmpc(
        "run", "paper-dynamic-obstacles", "--duration", "1", "--no-timing", "--out", str(out)
    )
    assert run.returncode == 0, run.stderr
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    view = _ccmpc("view", str(out), env=env)
    return (
        load_trajectory(out / "trajectory.npz"),
        view,
        rerun_view.read_recording(out / "recording.rrd"),
    )


def test_view_writes_the_recording_and_opens_nothing_without_a_display(viewed):
    _, view, _ = viewed
    assert view.returncode == 0, view.stderr
    assert view.stdout.startswith("wrote ") and view.stdout.strip().endswith("recording.rrd")
    assert "opened" not in view.stdout


def test_logged_positions_equal_the_trajectory_at_several_times(viewed):
    a, _, rec = viewed
    K, n = a["p"].shape[:2]
    for i in range(n):
        data = rec[f"/world/uav{i + 1}/true"]
        logged = data.components["Points3D:positions"]
        for k in (0, K // 3, K - 1):
            assert data.sim_time[k] == pytest.approx(a["t"][k], abs=1e-9)
            np.testing.assert_allclose(logged[k][0], a["p"][k, i], rtol=1e-6, atol=1e-6)


def test_obstacle_half_sizes_are_the_obstacle_axes(viewed):
    a, _, rec = viewed
    assert a["obstacle_axes"].shape[0] == 2
    for o, axes in enumerate(a["obstacle_axes"]):
        static = rec[f"/world/obstacle{o + 1} [static]"]
        np.testing.assert_allclose(static.components["Ellipsoids3D:half_sizes"][0], [axes])
        centres = rec[f"/world/obstacle{o + 1}"].components["Ellipsoids3D:centers"]
        np.testing.assert_allclose(centres[-1][0], a["obstacle_p"][-1, o], atol=1e-5)


def test_status_residual_and_margins_are_there_for_every_step(viewed):
    a, _, rec = viewed
    K, n = a["p"].shape[:2]
    status = np.array(rec["/solver/status"].components["Scalars:scalars"])
    np.testing.assert_array_equal(status, a["solver_status"])
    residual = np.array(rec["/solver/residual"].components["Scalars:scalars"])
    np.testing.assert_allclose(residual, a["residual"])
    g = np.array(rec["/margins/g_obstacle/uav1"].components["Scalars:scalars"])
    from ccmpc.analysis.pair_records import dense_arrays, pair_records

    chance_g = dense_arrays(pair_records(a))["chance_g"]  # every pair: no slots here
    np.testing.assert_allclose(g, chance_g[:, 0, :2])
    assert len(rec["/margins/clearance_m/uav3"].components["Scalars:scalars"]) == K
    assert rec["/events"].rows >= n  # every UAV's first status


def test_the_plans_end_is_recorded_and_drawn(viewed):
    a, _, rec = viewed
    plan = a["planned_last_position"]
    assert plan.dtype == np.float32 and plan.shape == a["p"].shape
    assert np.all(np.isfinite(plan))  # C/GMRES has a plan from the first step
    assert np.all(np.linalg.norm(plan - a["p_hat"], axis=2) < 3.0)  # m, within a horizon
    strips = rec["/world/uav2/plan"].components["LineStrips3D:strips"]
    np.testing.assert_allclose(strips[-1][0], [a["p_hat"][-1, 1], plan[-1, 1]], atol=1e-5)
