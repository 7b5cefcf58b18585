"""Closed-loop formation runs: no collision, reproducible by seed, identical noise for
both methods, inputs inside their bounds, estimates used instead of measurements."""

from __future__ import annotations

import numpy as np
import pytest

from ccmpc.analysis.metrics import compute_metrics
from ccmpc.scenarios import resolve_scenario
from ccmpc.sim.simulate import simulate
from ccmpc.vehicles import AttitudeMultirotor

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def scenario():
    return resolve_scenario("paper-dynamic-obstacles")


@pytest.fixture(scope="module")
def ccmpc_run(scenario):
    # 12 s covers UAV 2's encounter with the moving sphere (about 9-11 s)
    return simulate(scenario, method="ccmpc", seed=3, duration=12.0)


def test_short_paper_run_has_no_collision_and_keeps_clear(ccmpc_run):
    m = compute_metrics(ccmpc_run.arrays())
    assert m["collisions"] == 0
    assert all(u["min_clearance_m"] > 0.05 for u in m["uavs"])
    assert m["min_separation_m"] > 0.5
    assert ccmpc_run.fallbacks == 0  # no brake: refused steps are recovered from
    assert "WRONG_BRANCH" not in ccmpc_run.status_counts
    assert ccmpc_run.control_mode.shape == ccmpc_run.solver_status.shape == (1201, 3)
    assert set(np.unique(ccmpc_run.control_mode)) <= {0, 1}


def test_inputs_stay_inside_the_ocp_bounds_and_yaw_is_not_used(ccmpc_run):
    bounds = np.array(AttitudeMultirotor().input_bounds())
    u = ccmpc_run.u
    assert np.all(u >= bounds[:, 0] - 1e-12) and np.all(u <= bounds[:, 1] + 1e-12)
    assert np.all(u[..., 2] == 0.0)  # yaw held at 0 (yaw_mode "hold")


def test_controller_sees_filtered_estimates_far_better_than_the_sensors(ccmpc_run):
    err = ccmpc_run.p_hat - ccmpc_run.p
    assert np.std(err[200:]) < 0.03  # sensors: 0.09 m per axis


def test_chance_margin_has_the_expected_size(ccmpc_run):
    # about 0.035 m at the first stage with a good filter, growing over the horizon
    assert 0.01 < ccmpc_run.chance_margin_first < 0.1
    assert ccmpc_run.chance_margin_last > ccmpc_run.chance_margin_first


def test_same_seed_gives_identical_results(scenario):
    a = simulate(scenario, method="ccmpc", seed=7, duration=1.0)
    b = simulate(scenario, method="ccmpc", seed=7, duration=1.0)
    c = simulate(scenario, method="ccmpc", seed=8, duration=1.0)
    for key, value in a.arrays().items():
        if key not in ("solve_time", "command_time"):  # wall-clock timing: not reproducible
            assert np.array_equal(value, b.arrays()[key]), key
    assert not np.array_equal(a.p, c.p)


def test_same_seed_gives_identical_trajectory_files(tmp_path):
    import subprocess
    import sys

    files = []
    for name in ("a", "b"):
        out = tmp_path / name
        proc = subprocess.run(
            [
                sys.executable,
                "-m",
                "ccmpc.cli",
                "run",
                "paper-dynamic-obstacles",
                "--seed",
                "4",
                "--duration",
                "1.0",
                "--no-timing",
                "--out",
                str(out),
            ],
            capture_output=True,
            text=True,
        )
        assert proc.returncode == 0, proc.stderr
        files.append((out / "trajectory.npz").read_bytes())
    assert files[0] == files[1]


def test_both_methods_see_the_same_noise(scenario):
    a = simulate(scenario, method="ccmpc", seed=5, duration=0.5)
    b = simulate(scenario, method="deterministic", seed=5, duration=0.5)
    assert np.array_equal(a.p_hat[0], b.p_hat[0])  # same initial estimate and first reading
    assert np.array_equal(a.obstacle_p, b.obstacle_p)
    assert not np.array_equal(a.u, b.u)  # ... but different controllers


def test_deterministic_method_has_zero_chance_margin(scenario):
    from ccmpc.sim.run import run_metrics

    b = simulate(scenario, method="deterministic", seed=5, duration=0.3)
    assert run_metrics(b)["chance_margin_m"] == {"first_stage": 0.0, "last_stage": 0.0}


def test_circle_swap_scenario_is_the_standard_one():
    sc = resolve_scenario("circle-swap-6")
    offsets = np.array([u.offset for u in sc.uavs])
    targets = np.array([u.target_offset for u in sc.uavs])
    assert len(sc.uavs) == 6 and len(sc.obstacles) == 0
    assert np.allclose(np.linalg.norm(offsets[:, :2], axis=1), 3.2)
    assert np.allclose(targets, -offsets)  # antipodal points
    assert sc.formation.start[2] == pytest.approx(1.2) and sc.formation.speed == 0.0
    assert sc.noise.position_std == sc.noise.velocity_std == 0.09


@pytest.mark.slow
def test_circle_swap_crosses_without_collision_or_brake():
    # the six UAVs meet near the centre at about 6 s; 12 s covers the crossing (both
    # methods over 20 seeds: benchmarks/fallbacks.py)
    result = simulate(resolve_scenario("circle-swap-6"), method="ccmpc", seed=2, duration=12.0)
    m = compute_metrics(result.arrays())
    assert m["collisions"] == 0 and m["min_separation_m"] > 0.2
    assert result.fallbacks == 0 and "WRONG_BRANCH" not in result.status_counts
