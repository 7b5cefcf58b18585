"""benchmarks/reference_check.py: its comparison of two run folders (identical bytes,
differing arrays, differing metrics, missing files) and the runs of its two sets."""

from __future__ import annotations

import importlib
import json
import sys
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.unit

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"


@pytest.fixture(scope="module")
def rc():
    sys.path.insert(0, str(BENCHMARKS))
    try:
        yield importlib.import_module("reference_check")
    finally:
        sys.path.remove(str(BENCHMARKS))


METRICS = {"collisions": 0, "uavs": [{"rms_m": 0.5, "convergence_time_s": None}], "name": "a"}


def write_run(folder: Path, metrics: dict, **arrays: np.ndarray) -> Path:
    folder.mkdir(parents=True)
    base = {"t": np.arange(4) * 0.01, "p": np.zeros((4, 2, 3)), "mode": np.zeros(4, np.int8)}
    np.savez(folder / "trajectory.npz", **{**base, **arrays})
    (folder / "metrics.json").write_text(json.dumps(metrics, indent=2))
    return folder


def test_two_folders_with_the_same_bytes_are_identical(rc, tmp_path):
    a = write_run(tmp_path / "a", METRICS)
    b = write_run(tmp_path / "b", METRICS)
    assert (a / "trajectory.npz").read_bytes() == (b / "trajectory.npz").read_bytes()
    assert rc.compare_run(a, b) == {"trajectory.npz": None, "metrics.json": None}


def test_a_differing_array_is_named_with_its_largest_difference(rc, tmp_path):
    p = np.zeros((4, 2, 3))
    p[2, 1, 0] = 0.25
    p[3, 0, 2] = -1e-12
    a = write_run(tmp_path / "a", METRICS)
    b = write_run(tmp_path / "b", METRICS, p=p, extra=np.ones(2))
    result = rc.compare_run(a, b)
    assert result["metrics.json"] is None
    lines = result["trajectory.npz"]
    assert lines[0] == "extra: only in the other tree"
    assert lines[1] == "p: largest |difference| 0.25, 2 of 24 entries"
    assert len(lines) == 2  # t and mode agree


def test_shape_dtype_and_nan_differences_are_told_apart(rc, tmp_path):
    t = np.arange(4) * 0.01
    t[1] = np.nan
    a = write_run(tmp_path / "a", METRICS)
    b = write_run(tmp_path / "b", METRICS, t=t, mode=np.zeros(4, np.int16), p=np.zeros(3))
    lines = rc.compare_run(a, b)["trajectory.npz"]
    assert "mode: dtype int8 against int16" in lines
    assert "p: shape (4, 2, 3) against (3,)" in lines
    assert any(line.startswith("t: ") and "NaN in one only at 1 entries" in line for line in lines)


def test_the_same_nan_on_both_sides_is_no_difference(rc, tmp_path):
    t = np.arange(4) * 0.01
    t[1] = np.nan
    a = write_run(tmp_path / "a", METRICS, t=t)
    b = write_run(tmp_path / "b", METRICS, t=t.copy())
    assert rc.compare_run(a, b)["trajectory.npz"] is None


def test_differing_metrics_name_the_key_and_the_difference(rc, tmp_path):
    other = {**METRICS, "collisions": 2, "uavs": [{"rms_m": 0.75, "convergence_time_s": 3.0}]}
    del other["name"]
    a = write_run(tmp_path / "a", METRICS)
    b = write_run(tmp_path / "b", other)
    assert rc.compare_run(a, b)["metrics.json"] == [
        "name: only in this tree",
        "collisions: 0 against 2 (|difference| 2)",
        "uavs[0].convergence_time_s: None against 3.0",
        "uavs[0].rms_m: 0.5 against 0.75 (|difference| 0.25)",
    ]


def test_the_same_values_in_other_bytes_are_reported_as_such(rc, tmp_path):
    a = write_run(tmp_path / "a", METRICS)
    b = write_run(tmp_path / "b", METRICS)
    (b / "metrics.json").write_text(json.dumps(METRICS))  # no indentation
    assert rc.compare_run(a, b)["metrics.json"] == ["the bytes differ, the values agree"]


def test_a_missing_file_says_which_tree_lacks_it(rc, tmp_path):
    a = write_run(tmp_path / "a", METRICS)
    b = write_run(tmp_path / "b", METRICS)
    (b / "metrics.json").unlink()
    result = rc.compare_run(a, b)
    assert result == {
        "trajectory.npz": None,
        "metrics.json": ["missing from the other tree"],
    }
    outcome = rc.Outcome(rc.Run("s"), {"this": 0, "other": 0}, {"this": 1.0, "other": 1.0}, result)
    assert not outcome.identical
    assert outcome.to_dict()["files"]["trajectory.npz"] == "identical"
    same = rc.Outcome(rc.Run("s"), {"this": 0, "other": 1}, {"this": 1.0, "other": 1.0},
                      {"trajectory.npz": None, "metrics.json": None})  # fmt: skip
    assert not same.identical  # an exit status that differs is a difference


def test_the_sets_run_the_paper_scenario_and_every_builtin(rc, tmp_path):
    quick = rc.quick_set()
    assert [(r.scenario, r.method, r.duration_s) for r in quick] == [
        ("paper-dynamic-obstacles", "ccmpc", 8.0),
        ("paper-dynamic-obstacles", "deterministic", 8.0),
    ]
    assert quick[1].arguments(Path("out")) == [
        "run", "paper-dynamic-obstacles", "--seed", "1", "--no-timing",
        "--method", "deterministic", "--duration", "8", "--out", "out",
    ]  # fmt: skip
    for name in ("b-two", "a-one"):
        (tmp_path / f"{name}.toml").write_text("")
    full = rc.reference_set(tmp_path)
    assert [r.name for r in full] == [
        "a-one-default-8s",
        "b-two-default-8s",
        "paper-dynamic-obstacles-ccmpc-full",
        "paper-dynamic-obstacles-deterministic-full",
    ]
    assert "--duration" not in full[-1].arguments(Path("out"))
    builtins = {r.scenario for r in rc.reference_set()}
    assert {"paper-dynamic-obstacles", "swarm-20", "circle-swap-6"} <= builtins
