"""`ccmpc run/compare/scenarios/check/animate`: outputs and bad input (exit 2, one line,
no traceback, existing results untouched)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

pytestmark = pytest.mark.integration


def ccmpc(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "ccmpc.cli", *args], capture_output=True, text=True, cwd=cwd
    )


def test_run_writes_the_contract_files(tmp_path):
    out = tmp_path / "run"
    proc = ccmpc(
        "run", "paper-dynamic-obstacles", "--duration", "0.5", "--seed", "2", "--out", str(out)
    )
    assert proc.returncode == 0, proc.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["scenario"] == "paper-dynamic-obstacles" and metrics["seed"] == 2
    assert {
        "uavs",
        "collisions",
        "min_separation_m",
        "fallbacks",
        "chance_margin_m",
        "solve_time_ms",
        "duration_s",
        "method",
    } <= set(metrics)
    with np.load(out / "trajectory.npz", allow_pickle=False) as data:
        K = data["t"].shape[0]
        assert data["p"].shape == (K, 3, 3) and data["u"].shape == (K, 3, 4)
        assert data["obstacle_p"].shape == (K, 2, 3)
        assert data["obstacle_rotation"].shape == (2, 3, 3)
        assert data["solve_time"].shape == (K, 3) and data["residual"].shape == (K, 3)
    assert (out / "trajectory.png").stat().st_size > 20_000
    anim = ccmpc("animate", str(out))
    assert anim.returncode == 0, anim.stderr
    assert (out / "animation.gif").stat().st_size > 10_000


def test_compare_writes_table(tmp_path):
    out = tmp_path / "cmp"
    proc = ccmpc(
        "compare", "paper-dynamic-obstacles", "--runs", "2", "--duration", "0.3", "--out", str(out)
    )
    assert proc.returncode == 0, proc.stderr
    table = json.loads((out / "table.json").read_text())
    assert table["runs"] == 2 and table["seeds"] == [1, 2]
    assert set(table["methods"]) == {"ccmpc", "deterministic"}
    uav = table["methods"]["ccmpc"]["uavs"][0]
    assert {"convergence_time_s", "orbital_length_m", "rms_m"} <= set(uav)
    assert "Table 1" in (out / "table.md").read_text()


def test_scenarios_and_check(tmp_path):
    proc = ccmpc("scenarios")
    assert proc.returncode == 0 and "paper-dynamic-obstacles" in proc.stdout
    assert "paper-formation-change" in proc.stdout
    good = tmp_path / "g.toml"
    good.write_text('name = "g"\nduration = 1.0\n[[uav]]\noffset = [0.0, 0.0, 0.0]\n')
    assert ccmpc("check", str(good)).returncode == 0


BAD_TOML = {
    "wrong_type.toml": (
        'name = "x"\nduration = "long"\n[[uav]]\noffset = [0.0, 0.0, 0.0]\n',
        "duration: expected a number",
    ),
    "unknown_key.toml": (
        'name = "x"\nduration = 1.0\nfoo = 1\n[[uav]]\noffset = [0, 0, 0]\n',
        "foo: unknown key",
    ),
    "negative_axis.toml": (
        'name = "x"\nduration = 1.0\n[[uav]]\noffset = [0, 0, 0]\n'
        "[[obstacle]]\ncenter = [0, 0, 0]\naxes = [0.1, -1, 0.1]\n",
        "obstacle[0].axes[1]: must be > 0",
    ),
    "negative_radius.toml": (
        'name = "x"\nduration = 1.0\n[[uav]]\noffset = [0, 0, 0]\nradius = -0.1\n',
        "uav[0].radius: must be > 0",
    ),
    "nan.toml": (
        'name = "x"\nduration = nan\n[[uav]]\noffset = [0, 0, 0]\n',
        "duration: must be finite",
    ),
    "no_uav.toml": ('name = "x"\nduration = 1.0\n', "uav: at least one"),
    "syntax.toml": ('name = "x\n', "TOML syntax error"),
}


@pytest.mark.parametrize("name", sorted(BAD_TOML))
def test_bad_scenario_files_exit_2_with_the_key(tmp_path, name):
    text, needle = BAD_TOML[name]
    path = tmp_path / name
    path.write_text(text)
    for args in (("check", str(path)), ("run", str(path), "--out", str(tmp_path / "o"))):
        proc = ccmpc(*args)
        assert proc.returncode == 2, proc.stderr
        assert needle in proc.stderr and str(path) in proc.stderr
        assert "Traceback" not in proc.stderr
        assert len(proc.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["run", "missing.toml"], "no such file"),
        (["run", "nosuch-scenario"], "unknown scenario"),
        (["run", "paper-dynamic-obstacles", "--method", "magic"], "invalid choice: 'magic'"),
        (["run", "paper-dynamic-obstacles", "--duration", "0"], "--duration must be positive"),
        (["run", "paper-dynamic-obstacles", "--duration", "-3"], "--duration must be positive"),
        (["compare", "paper-dynamic-obstacles", "--runs", "0"], "--runs must be >= 1"),
        (["compare", "paper-dynamic-obstacles", "--runs", "two"], "--runs must be an integer"),
        (["run", "paper-dynamic-obstacles", "--seed", "-1"], "--seed must be >= 0"),
        (["animate", "nowhere"], "no trajectory.npz"),
        (["run", "paper-dynamic-obstacles", "--set", "delta=0.01,0.02"], "takes one value"),
        (["run", "paper-dynamic-obstacles", "--set", "warp=1"], "--set 'warp': unknown key"),
        (["run", "paper-dynamic-obstacles", "--set", "communication.loss=1"], "must lie in [0, 1)"),
        (
            ["run", "paper-dynamic-obstacles", "--set", "delta=0.01", "--set", "delta=0.02"],
            "--set controller.delta: given twice",
        ),
    ],
)
def test_bad_flags_exit_2_and_keep_existing_results(tmp_path, args, needle):
    out = tmp_path / "out"
    out.mkdir()
    keep = out / "metrics.json"
    keep.write_text('{"keep": true}')
    proc = ccmpc(*args, "--out", str(out)) if args[0] in ("run", "compare") else ccmpc(*args)
    assert proc.returncode == 2
    assert needle in proc.stderr
    assert "Traceback" not in proc.stderr
    assert keep.read_text() == '{"keep": true}'


SOLO_TOML = 'name = "solo"\nduration = 5.0\n[[uav]]\noffset = [0.0, 0.0, 0.0]\n'


def test_run_with_one_uav_and_no_obstacle(tmp_path):
    """Nothing to keep clear of: the run prints "no other bodies", metrics.json holds null."""
    scenario = tmp_path / "solo.toml"
    scenario.write_text(SOLO_TOML)
    out = tmp_path / "run"
    proc = ccmpc("run", str(scenario), "--duration", "0.2", "--no-timing", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    assert "min clearance - (no other bodies)" in proc.stdout
    assert "min separation - (no other UAV)" in proc.stdout
    assert "nan" not in proc.stdout
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["min_separation_m"] is None
    assert [u["min_clearance_m"] for u in metrics["uavs"]] == [None]


def test_run_set_changes_one_setting(tmp_path):
    """``ccmpc run --set``: the solo UAV with shared plans (no neighbour: nothing to
    share, the run is the same) and a noisier position sensor (the run differs)."""
    scenario = tmp_path / "solo.toml"
    scenario.write_text(SOLO_TOML)
    runs = {}
    for name, extra in (("base", []), ("plan", ["--set", "communication.neighbours=plan"]),
                        ("noisy", ["--set", "noise.position_std=0.3"])):  # fmt: skip
        out = tmp_path / name
        proc = ccmpc("run", str(scenario), "--duration", "0.3", "--no-timing", "--out", str(out),
                     *extra)  # fmt: skip
        assert proc.returncode == 0, proc.stderr
        runs[name] = (out / "trajectory.npz").read_bytes()
    assert runs["plan"] == runs["base"]  # and the setting did arrive:
    from ccmpc.cli import _with_settings
    from ccmpc.scenarios.reader import load_scenario

    solo = _with_settings(load_scenario(scenario), ["communication.neighbours=plan"])
    assert solo.communication.neighbours == "plan"
    assert runs["noisy"] != runs["base"]
