"""Every tutorial's example runs with --quick and produces what its page shows.

Each example runs in a subprocess (as a reader runs it) with ``tmp_path`` as
``--out``; the code cache comes from the environment the suite sets (conftest).
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def run_example(name: str, out: Path, *extra: str, timeout: float = 600) -> str:
    done = subprocess.run(
        [sys.executable, str(EXAMPLES / name), "--quick", "--out", str(out), *extra],
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    return done.stdout


def numbers(pattern: str, text: str) -> list[float]:
    return [float(v) for v in re.findall(pattern, text)]


def test_reproduce_paper(tmp_path):
    out = run_example("reproduce_paper.py", tmp_path)
    for folder in ("fig4-ccmpc", "fig5-deterministic", "fig6-ccmpc", "fig7-deterministic"):
        for name in ("trajectory.png", "trajectory.npz", "metrics.json"):
            assert (tmp_path / folder / name).stat().st_size > 0, (folder, name)
    table = json.loads((tmp_path / "table1.json").read_text())
    assert set(table) == {"ccmpc", "deterministic"}
    for rows in table.values():
        assert [r["uav"] for r in rows] == [1, 2, 3]
        for r in rows:
            assert 0.0 < r["rms_m"] < 2.0 and r["orbital_length_m"] > 0.0
            assert r["collisions"] == 0
    assert table["ccmpc"][1]["paper"]["rms_m"] == 2.16  # the paper's Table 1 beside ours
    assert "| ccmpc | 1 |" in (tmp_path / "table1.md").read_text()
    assert "done in" in out


def test_own_scenario(tmp_path):
    out = run_example("own_scenario.py", tmp_path)
    assert "ok (my-crossing: 3 UAVs, 2 obstacles, 30 s)" in out
    assert "noise.velocity_sd: unknown key" in out and "[exit status 2" in out
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["scenario"] == "my-crossing" and metrics["collisions"] == 0
    assert (tmp_path / "run" / "trajectory.png").is_file()
    compare = tmp_path / "compare"
    lines = (compare / "runs.jsonl").read_text().splitlines()
    assert len(lines) == 4  # 2 seeds x 2 methods
    for name in ("table.md", "table.json", "statistics.md", "paired.json", "encounters.json"):
        assert (compare / name).is_file(), name


@pytest.mark.parametrize(
    "shooting",
    ["single", pytest.param("multiple", marks=pytest.mark.slow)],  # ~30 s
)
def test_quadrotor_cgmres(tmp_path, shooting):
    out = run_example("quadrotor_cgmres.py", tmp_path, "--shooting", shooting)
    (row,) = json.loads((tmp_path / "summary.json").read_text())
    assert (row["shooting"], row["bounds"]) == (shooting, "dummy")
    assert row["rms_m"] < 0.05  # closed-loop tracking of the moving circle after 2 s
    assert row["steps"].get("STEP_LIMITED", 0) <= 10  # the continuation is not held back
    assert row["bound_violation"] == 0.0
    assert 9.81 < row["max_thrust_N"] <= 25.0  # hover thrust with the 1.3 kg payload > m g
    assert (tmp_path / "quadrotor_cgmres.png").stat().st_size > 0
    assert numbers(r"RMS ([0-9.]+) m", out) == pytest.approx([row["rms_m"]], abs=1e-3)


def test_controller_node(tmp_path):
    out = run_example("controller_node.py", tmp_path)
    assert "estimate: x (11,)" in out and "position covariance cubic (4, 6)" in out
    record = json.loads((tmp_path / "node_run.json").read_text())
    nodes, reference = record["nodes"], record["simulate_rms_m"]
    assert nodes["worst_bound_excess"] <= 1e-12
    assert min(nodes["min_clearance_m"]) > 0.0
    # the nodes in their own loop track as the library's simulation does (other noise)
    assert nodes["rms_m"] == pytest.approx(reference, abs=0.1)


def test_cluster_sweep(tmp_path):
    out = run_example("cluster_sweep.py", tmp_path)
    said = re.findall(r"(\d+) runs in the grid: (\d+) already done, (\d+) run now", out)
    # 2 values of delta x 1 seed; the same again (resumed: nothing to run); then one
    # more seed per value through the scheduler (only the 2 new runs)
    assert said == [("2", "0", "2"), ("2", "2", "0"), ("4", "2", "2")]
    records = [json.loads(line) for line in (tmp_path / "sweep" / "runs.jsonl").open()]
    assert sorted((r["params"]["controller.delta"], r["seed"]) for r in records) == [
        (0.003, 1),
        (0.003, 2),
        (0.05, 1),
        (0.05, 2),
    ]
    assert (tmp_path / "sweep" / "statistics.md").is_file()


def test_extending(tmp_path):
    out = run_example("extending.py", tmp_path)
    assert "vehicle damped-point-mass" in out and "obstacle motion circling" in out
    metrics = json.loads((tmp_path / "closest-approach" / "metrics.json").read_text())
    assert metrics["method"] == "closest-approach" and metrics["collisions"] == 0
    assert all(u["rms_m"] < 1.0 for u in metrics["uavs"])
    assert (tmp_path / "potential-field" / "trajectory.png").is_file()


def test_registration_refuses_what_it_cannot_serve():
    from ccmpc.avoidance.registry import AvoidanceMethod, method_names, register_method
    from ccmpc.errors import ConfigError, InvalidArgumentError
    from ccmpc.vehicles import VEHICLES, DoubleIntegrator, register_vehicle
    from ccmpc.world.motion_registry import MOTION_MODELS, register_motion

    before = (method_names(), dict(VEHICLES), dict(MOTION_MODELS))
    with pytest.raises(ConfigError, match="built-in method"):
        register_method(AvoidanceMethod("ccmpc", "a copy", controller=lambda *a: None))
    with pytest.raises(ConfigError, match="either collision"):
        register_method(AvoidanceMethod("neither", "no controller, no collision terms"))
    with pytest.raises(InvalidArgumentError, match="built-in motion"):
        register_motion("white-noise", lambda center, velocity: None)
    with pytest.raises(InvalidArgumentError, match="unknown wind_std"):
        register_motion("gusty", lambda center, velocity, wind_std: None, ("wind_std",))
    with pytest.raises(InvalidArgumentError, match="built-in vehicle"):
        register_vehicle(DoubleIntegrator)
    with pytest.raises(InvalidArgumentError, match="VehicleModel subclass"):
        register_vehicle(dict)
    assert (method_names(), dict(VEHICLES), dict(MOTION_MODELS)) == before
