"""`ccmpc sweep` on Dask: a real LocalCluster, an external scheduler with a worker killed
mid-sweep, SIGKILL of the client and resume, torn-line repair, bad --set input."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from ccmpc.analysis.run_records import record_key
from ccmpc.sweep.store import open_store

pytestmark = [pytest.mark.integration, pytest.mark.slow]

SCENARIO = "paper-dynamic-obstacles"
BIN = Path(sys.executable).parent


def ccmpc(*args, **kw):
    return subprocess.run(
        [sys.executable, "-m", "ccmpc.cli", *args], capture_output=True, text=True, **kw
    )


def records(out: Path) -> list[dict]:
    lines = (out / "runs.jsonl").read_text().splitlines()
    return [json.loads(line) for line in lines]


def keys_of(recs):
    return [record_key(r) for r in recs]


def test_local_cluster_sweep_then_resume_skips_finished_runs(tmp_path):
    out = tmp_path / "sweep"
    args = (
        "sweep",
        SCENARIO,
        "--runs",
        "2",
        "--duration",
        "0.2",
        "--methods",
        "ccmpc",
        "--set",
        "delta=0.003,0.03",
        "--set",
        "noise.position_std=0.09",
        "--workers",
        "2",
        "--keep-trajectories",
        "--out",
        str(out),
    )
    first = ccmpc(*args)
    assert first.returncode == 0, first.stderr
    recs = records(out)
    assert len(recs) == 4 and len(set(keys_of(recs))) == 4
    assert {r["params"]["controller.delta"] for r in recs} == {0.003, 0.03}
    assert all(set(r) >= {"scenario", "method", "seed", "params", "metrics"} for r in recs)
    for r in recs:  # kept trajectories beside runs.jsonl, readable without pickle
        with np.load(out / r["trajectory"], allow_pickle=False) as data:
            assert data["p"].shape[1:] == (3, 3)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"] == 4 and len(summary["groups"]) == 2
    assert (out / "summary.md").exists() and (out / "collision_rate_vs_delta.png").exists()
    assert (out / "metric_distributions.png").exists()
    again = ccmpc(*args)
    assert again.returncode == 0, again.stderr
    assert "4 already done, 0 run now" in again.stdout
    assert len(records(out)) == 4


def test_resume_refuses_a_folder_of_another_sweep(tmp_path):
    """The run key holds the scenario's content hash and the duration: another scenario,
    an edited TOML or another --duration in the same --out is refused (exit 2, one line
    naming the folder, runs.jsonl untouched); the same content under any name resumes."""
    text = resources.files("ccmpc.scenarios").joinpath(f"builtin/{SCENARIO}.toml").read_text()
    toml = tmp_path / "scenario.toml"
    toml.write_text(text)
    out = tmp_path / "sweep"

    def sweep(scenario, duration="0.1"):
        return ccmpc(
            "sweep", str(scenario), "--runs", "1", "--methods", "ccmpc", "--duration", duration,
            "--workers", "1", "--out", str(out),
        )  # fmt: skip

    first = sweep(toml)
    assert first.returncode == 0, first.stderr
    (record,) = records(out)
    assert set(record) >= {"scenario", "method", "seed", "params", "metrics"}
    assert record["duration_s"] == 0.1 and len(record["scenario_hash"]) == 64
    data = (out / "runs.jsonl").read_bytes()

    renamed = tmp_path / "renamed.toml"  # same content, another file name and a comment
    renamed.write_text("# a copy\n" + text)
    for same in (toml, renamed, SCENARIO):
        again = sweep(same)
        assert again.returncode == 0, again.stderr
        assert "1 already done, 0 run now" in again.stdout
    assert (out / "runs.jsonl").read_bytes() == data

    edited = text.replace("velocity = [0.0, 0.5, 0.0]", "velocity = [0.0, 0.6, 0.0]")
    assert edited != text
    for scenario, duration, edit in (
        ("paper-formation-change", "0.1", None),  # another scenario
        (toml, "0.1", edited),  # the same file, edited
        (toml, "0.2", None),  # another duration
    ):
        if edit is not None:
            toml.write_text(edit)
        refused = sweep(scenario, duration)
        assert refused.returncode == 2, refused.stdout + refused.stderr
        assert refused.stderr.startswith(f"ccmpc: error: {out}: holds runs of another sweep")
        assert len(refused.stderr.strip().splitlines()) == 1
        assert "Traceback" not in refused.stderr
        assert (out / "runs.jsonl").read_bytes() == data
        toml.write_text(text)

    unhashed = tmp_path / "unhashed"  # runs.jsonl without a scenario hash
    unhashed.mkdir()
    shutil.copyfile(
        Path(__file__).parents[2] / "data/sweeps/delta-1000/runs.jsonl", unhashed / "runs.jsonl"
    )
    proc = ccmpc("sweep", SCENARIO, "--runs", "1", "--methods", "ccmpc", "--out", str(unhashed))
    assert proc.returncode == 2
    assert proc.stderr.startswith(f"ccmpc: error: {unhashed}: holds runs recorded without")
    assert len(proc.stderr.strip().splitlines()) == 1


METRICS = {
    "scenario": SCENARIO,
    "method": "ccmpc",
    "seed": 1,
    "duration_s": 1.0,
    "uavs": [
        {
            "id": 1,
            "convergence_time_s": None,
            "orbital_length_m": 0.1,
            "rms_m": 1.0,
            "min_clearance_m": 1.0,
        }
    ],
    "collisions": 0,
    "collision_steps": 0,
    "uav_steps": 101,
    "min_separation_m": None,
    "fallbacks": 0,
    "chance_margin_m": {"first_stage": 0.0, "last_stage": 0.0},
    "solve_time_ms": {"mean": 0.1, "p99": 0.2, "max": 0.3},
}


def test_torn_last_line_is_detected_and_repaired(tmp_path):
    out = tmp_path / "sweep"
    out.mkdir()
    good = {
        "scenario": SCENARIO,
        "method": "ccmpc",
        "seed": 1,
        "params": {},
        "metrics": METRICS,
    }
    (out / "runs.jsonl").write_text(json.dumps(good) + "\n" + '{"scenario": "paper-dyn')
    store = open_store(out / "runs.jsonl")
    assert store.repaired_bytes == len('{"scenario": "paper-dyn')
    assert len(store.records) == 1
    assert (out / "runs.jsonl").read_text().endswith("\n")
    assert (out / "runs.jsonl.torn").read_text().startswith('{"scenario": "paper-dyn')
    assert not store.append(good)  # the same key is never recorded twice
    assert len((out / "runs.jsonl").read_text().splitlines()) == 1


def wait_for_lines(path: Path, n: int, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists() and path.read_text().count("\n") >= n:
            return
        time.sleep(0.2)
    raise AssertionError(f"{path} did not reach {n} lines in {timeout} s")


def test_sigkill_of_the_client_loses_only_runs_in_flight(tmp_path):
    out = tmp_path / "sweep"
    args = [
        sys.executable,
        "-m",
        "ccmpc.cli",
        "sweep",
        SCENARIO,
        "--runs",
        "8",
        "--duration",
        "1.0",
        "--methods",
        "ccmpc,deterministic",
        "--workers",
        "2",
        "--out",
        str(out),
    ]
    proc = subprocess.Popen(
        args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    try:
        wait_for_lines(out / "runs.jsonl", 3, timeout=240)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # client and its LocalCluster, no clean-up
        proc.wait()
    partial = (out / "runs.jsonl").read_bytes()
    done_before = partial.count(b"\n")
    assert 3 <= done_before < 16
    resumed = subprocess.run(args, capture_output=True, text=True)
    assert resumed.returncode == 0, resumed.stderr
    recs = records(out)
    assert len(recs) == 16 and len(set(keys_of(recs))) == 16
    assert f"{done_before} already done" in resumed.stdout


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_external_scheduler_survives_a_killed_worker(tmp_path):
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ)
    procs = [
        subprocess.Popen(
            [
                str(BIN / "dask"),
                "scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                str(port),
                "--no-dashboard",
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            env=env,
            start_new_session=True,
        )
    ]
    time.sleep(3)
    for _ in range(2):
        procs.append(
            subprocess.Popen(
                [
                    str(BIN / "dask"),
                    "worker",
                    address,
                    "--nthreads",
                    "1",
                    "--no-nanny",
                    "--no-dashboard",
                    "--host",
                    "127.0.0.1",
                ],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
                env=env,
                start_new_session=True,
            )
        )
    out = tmp_path / "sweep"
    try:
        sweep = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "ccmpc.cli",
                "sweep",
                SCENARIO,
                "--runs",
                "6",
                "--duration",
                "1.0",
                "--methods",
                "ccmpc",
                "--scheduler",
                address,
                "--out",
                str(out),
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        wait_for_lines(out / "runs.jsonl", 1, timeout=240)
        os.killpg(procs[1].pid, signal.SIGKILL)  # one worker dies mid-sweep
        _, stderr = sweep.communicate(timeout=400)
        assert sweep.returncode == 0, stderr
    finally:
        for p in procs:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    recs = records(out)
    assert len(recs) == 6 and len(set(keys_of(recs))) == 6
    assert sorted(r["seed"] for r in recs) == [1, 2, 3, 4, 5, 6]


@pytest.mark.parametrize(
    ("flag", "needle"),
    [
        ("wind=1,2", "unknown key; valid keys: delta, controller."),
        ("delta=abc", "'abc' is not a number"),
        ("delta=0.7", "must lie in (0, 0.5)"),
        ("noise.position_std=-1", "must be >= 0"),
        ("delta", "expected KEY=V1,V2"),
        ("controller.kmax=2.5", "controller.kmax: expected an integer, got 2.5"),
    ],
)
def test_bad_set_exits_2(tmp_path, flag, needle):
    proc = ccmpc("sweep", SCENARIO, "--runs", "1", "--set", flag, "--out", str(tmp_path / "o"))
    assert proc.returncode == 2
    assert needle in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "o" / "runs.jsonl").exists()
