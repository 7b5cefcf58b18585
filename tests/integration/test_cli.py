"""The command line: the demo runs and writes its figure; bad input exits 2 without a
traceback and leaves existing files alone."""

from __future__ import annotations

import io
import json
import subprocess
import sys

import numpy as np
import pytest

pytestmark = pytest.mark.integration


def run(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "ccmpc.cli", *args], capture_output=True, text=True, cwd=cwd
    )


def test_demo_writes_figure_and_table(tmp_path):
    out = tmp_path / "cp.png"
    proc = run("demo", "cartpole", "--duration", "1.0", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    assert "time per update" in proc.stdout
    assert out.stat().st_size > 10_000
    assert not list(tmp_path.glob("*.tmp*"))


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["demo", "cartpole", "--duration", "-1"], "--duration must be positive"),
        (["demo", "cartpole", "--duration", "abc"], "--duration"),
        (["demo", "nosuch"], "invalid choice"),
        (["demo", "cartpole", "--bogus"], "unrecognized arguments: --bogus"),
        ([], "usage"),
    ],
)
def test_bad_input_exits_2_without_traceback(tmp_path, args, needle):
    existing = tmp_path / "cartpole.png"
    existing.write_bytes(b"keep me")
    proc = run(*args, cwd=tmp_path)
    assert proc.returncode == 2
    assert needle in proc.stderr + proc.stdout
    assert "Traceback" not in proc.stderr
    assert existing.read_bytes() == b"keep me"


def test_exit_statuses_distinguish_bad_input_from_numerical_failure(monkeypatch, capsys):
    from ccmpc import cli
    from ccmpc.errors import DataError, ScenarioError, SolverError, UsageError

    def numerical(ns):
        raise SolverError("C/GMRES step refused (DIVERGED)")

    def bad(ns):
        raise ScenarioError("x.toml: controller.delta: must lie in (0, 0.5)")

    monkeypatch.setattr(cli, "cmd_run", numerical)
    assert cli.main(["run", "paper-dynamic-obstacles"]) == cli.EXIT_NUMERICAL_FAILURE == 3
    assert "numerical failure" in capsys.readouterr().err
    monkeypatch.setattr(cli, "cmd_run", bad)
    assert cli.main(["run", "paper-dynamic-obstacles"]) == cli.EXIT_BAD_INPUT == 2
    err = capsys.readouterr().err
    assert "controller.delta" in err and len(err.strip().splitlines()) == 1
    for error in (UsageError("--out x: exists and is not a folder"), DataError("a\nb.jsonl:3")):

        def raising(ns, error=error):
            raise error

        monkeypatch.setattr(cli, "cmd_run", raising)
        assert cli.main(["run", "paper-dynamic-obstacles"]) == 2
        err = capsys.readouterr().err
        assert err.startswith("ccmpc: error: ") and len(err.strip().splitlines()) == 1

    def bug(ns):
        raise KeyError("a bug")

    monkeypatch.setattr(cli, "cmd_run", bug)  # internal errors keep Python's traceback (exit 1)
    with pytest.raises(KeyError):
        cli.main(["run", "paper-dynamic-obstacles"])


# --- `ccmpc compare`: a sweep over the methods on the same seeds ----------------------------

SCENARIO = "paper-dynamic-obstacles"


def compare(out, *extra, runs="2"):
    return run(
        "compare", SCENARIO, "--runs", runs, "--duration", "0.3", "--jobs", "2",
        "--out", str(out), *extra,
    )  # fmt: skip


def read_records(out):
    return [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()]


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    """One 2-run compare (both methods), shared by the tests below (they only read it)."""
    out = tmp_path_factory.mktemp("compare") / "cmp"
    proc = compare(out)
    assert proc.returncode == 0, proc.stderr
    return out, proc


def test_compare_is_a_sweep_and_table_1_is_its_summary(compared):
    from ccmpc.analysis.compare import table_from_records
    from ccmpc.analysis.run_records import record_metrics
    from ccmpc.files import load_trajectory

    out, proc = compared
    assert "4 runs in the grid: 0 already done, 4 run now" in proc.stdout
    records = read_records(out)
    assert sorted((r["method"], r["seed"]) for r in records) == [
        ("ccmpc", 1), ("ccmpc", 2), ("deterministic", 1), ("deterministic", 2),
    ]  # fmt: skip
    for r in records:  # the same records as `ccmpc sweep`
        assert set(r) >= {"scenario", "scenario_hash", "method", "seed", "params", "metrics"}
        assert r["params"] == {} and r["duration_s"] == 0.3
    table = json.loads((out / "table.json").read_text())
    assert table == table_from_records(SCENARIO, [1, 2], ["ccmpc", "deterministic"], records)
    rms = [r["metrics"]["uavs"][0]["rms_m"] for r in records if r["method"] == "ccmpc"]
    assert table["methods"]["ccmpc"]["uavs"][0]["rms_m"]["mean"] == pytest.approx(np.mean(rms))
    text = (out / "table.md").read_text()
    assert "paper: conv / length / RMS" in text and "20.2 / 9.62 / 1.54" in text
    assert "brakes (fallbacks) | recoveries" in text
    runs_json = json.loads((out / "runs.json").read_text())
    assert [(m["method"], m["seed"]) for m in runs_json] == [
        ("ccmpc", 1), ("ccmpc", 2), ("deterministic", 1), ("deterministic", 2),
    ]  # fmt: skip
    for method in ("ccmpc", "deterministic"):  # the first seed in full, as `ccmpc run` writes it
        folder = out / f"{method}-seed1"
        (record,) = [r for r in records if r["method"] == method and r["seed"] == 1]
        metrics = json.loads((folder / "metrics.json").read_text())
        assert metrics == record["metrics"] and list(metrics) == list(runs_json[0])
        assert record_metrics(record).to_dict() == metrics
        arrays = load_trajectory(folder / "trajectory.npz")
        assert arrays["p"].shape[1:] == (3, 3) and arrays["t"][-1] == pytest.approx(0.3)
        assert (folder / "trajectory.png").stat().st_size > 20_000
    assert not (out / "ccmpc-seed2").exists()
    assert not [p for p in out.rglob("*") if ".tmp" in p.name]
    # the paired differences and per-encounter rates beside Table 1
    paired = json.loads((out / "paired.json").read_text())
    assert paired["reference"] == "ccmpc" and paired["interval"] == "t"
    ((c,),) = [g["comparisons"] for g in paired["groups"]]
    assert c["method"] == "deterministic" and c["pairs"] == 2
    by = {(d["metric"], d["uav"]): d for d in c["differences"]}
    n = c["used_pairs"]
    assert by[("rms_m", 1)]["n"] == n and by[("rms_m", "team")]["n"] == n
    if n:
        diff = [
            r["metrics"]["uavs"][0]["rms_m"] * (1 if r["method"] == "deterministic" else -1)
            for r in records
        ]  # the sum of the paired differences of UAV 1's RMS
        assert by[("rms_m", 1)]["mean"] * n == pytest.approx(sum(diff))
    encounters = json.loads((out / "encounters.json").read_text())
    assert [m["method"] for m in encounters["groups"][0]["methods"]] == ["ccmpc", "deterministic"]
    assert (out / "calibration.png").stat().st_size > 20_000
    assert json.loads((out / "calibration.json").read_text())["groups"][0]["deltas"] == [0.003]
    assert "## Paired differences: method - ccmpc" in text
    assert "## Collisions per encounter" in text


def test_summarize_of_a_compare_folder_gives_its_statistics(compared, tmp_path):
    out = tmp_path / "summary"
    proc = run("summarize", str(compared[0]), "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    for name in ("paired.json", "encounters.json", "calibration.json"):
        assert (out / name).read_bytes() == (compared[0] / name).read_bytes(), name
    assert (
        "## Calibration of the stage-0 violation probability" in (out / "statistics.md").read_text()
    )
    proc = run("summarize", str(compared[0]), "--by", "delta", "--out", str(out))
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr == "ccmpc: error: --by delta: not swept in these runs; swept: none\n"


def compare_here(capsys, out, *extra, runs="2", duration="0.3"):
    """``ccmpc compare`` in this process, its runs one after the other (the command as a
    process, its runs in a pool of two: ``compared``); its status, stdout and stderr."""
    from ccmpc import cli

    argv = ["compare", SCENARIO, "--runs", runs, "--duration", duration, "--jobs", "1",
            "--out", str(out), *extra]  # fmt: skip
    status = cli.main(argv)
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def test_compare_resumes_in_the_same_folder(compared, tmp_path, capsys):
    import shutil

    out = tmp_path / "cmp"
    shutil.copytree(compared[0], out)
    data = (out / "runs.jsonl").read_bytes()
    table = (out / "table.json").read_bytes()
    status, stdout, stderr = compare_here(capsys, out)
    assert status == 0, stderr
    assert "4 runs in the grid: 4 already done, 0 run now" in stdout
    assert (out / "runs.jsonl").read_bytes() == data and (out / "table.json").read_bytes() == table
    kept = {p.name: p.read_bytes() for p in (out / "trajectories").iterdir()}
    assert len(kept) == 2  # the first seed of each method, nothing else
    first = out / "deterministic-seed1"
    metrics = (first / "metrics.json").read_bytes()
    shutil.rmtree(first)
    for path in (out / "trajectories").iterdir():  # a kept trajectory lost: that run again
        path.unlink()
    status, stdout, stderr = compare_here(capsys, out, "--methods", "deterministic", runs="3")
    assert status == 0, stderr  # one more seed, one method
    assert "3 runs in the grid: 2 already done, 1 run now" in stdout
    records = read_records(out)
    assert (out / "runs.jsonl").read_bytes().startswith(data) and len(records) == 5
    table = json.loads((out / "table.json").read_text())
    assert list(table["methods"]) == ["deterministic"] and table["seeds"] == [1, 2, 3]
    assert (first / "metrics.json").read_bytes() == metrics  # from the one record of seed 1
    (again,) = (out / "trajectories").iterdir()
    assert again.read_bytes() == (first / "trajectory.npz").read_bytes()
    old = np.load(io.BytesIO(kept[again.name]), allow_pickle=False)
    with np.load(again, allow_pickle=False) as new:
        for name in ("t", "p", "u", "residual"):  # the same run, simulated again
            assert np.array_equal(new[name], old[name]), name


def test_compare_refuses_bad_input_with_one_line(compared, tmp_path, capsys):
    out = tmp_path / "o"
    for args, needle in (
        (("--methods", "ccmpc,magic"), "--methods: unknown method 'magic'; valid: ccmpc"),
        (("--methods", ","), "--methods: no method given"),
        (("--reference", "orca"), "--reference orca: not among --methods (ccmpc,deterministic)"),
    ):
        status, _, err = compare_here(capsys, out, *args)
        assert status == 2, err
        assert err.startswith(f"ccmpc: error: {needle}")
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
        assert not out.exists()

    a_file = tmp_path / "table.md"
    a_file.write_text("keep me")
    status, _, err = compare_here(capsys, a_file)
    assert status == 2 and a_file.read_text() == "keep me"
    assert err == f"ccmpc: error: --out {a_file}: exists and is not a folder\n"

    other = tmp_path / "other"  # a folder of another sweep: another duration
    other.mkdir()
    (other / "runs.jsonl").write_bytes((compared[0] / "runs.jsonl").read_bytes())
    data = (other / "runs.jsonl").read_bytes()
    status, _, err = compare_here(capsys, other, runs="1", duration="0.2")
    assert status == 2
    assert err.startswith(f"ccmpc: error: {other}: holds runs of another sweep")
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert (other / "runs.jsonl").read_bytes() == data and not (other / "table.json").exists()

    corrupt = tmp_path / "corrupt"  # a complete line that is not a run record
    corrupt.mkdir()
    lines = (compared[0] / "runs.jsonl").read_text().splitlines()
    lines[1] = lines[1].replace('"rms_m": ', '"rms_m": "x", "was": ', 1)
    (corrupt / "runs.jsonl").write_text("\n".join(lines) + "\n")
    data = (corrupt / "runs.jsonl").read_bytes()
    status, _, err = compare_here(capsys, corrupt)
    assert status == 2
    assert err.startswith(f"ccmpc: error: {corrupt / 'runs.jsonl'}:2: not a run record")
    assert "rms_m: expected a number" in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert (corrupt / "runs.jsonl").read_bytes() == data


def test_animate_of_a_corrupt_trajectory_exits_2(tmp_path):
    (tmp_path / "trajectory.npz").write_bytes(b"PK\x03\x04 not really a zip")
    proc = run("animate", str(tmp_path))
    assert proc.returncode == 2
    assert proc.stderr.startswith(f"ccmpc: error: {tmp_path / 'trajectory.npz'}: unreadable")
    assert len(proc.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "animation.gif").exists()


def test_run_that_stops_non_finite_exits_3_and_keeps_its_files(monkeypatch, tmp_path, capsys):
    import json

    from ccmpc import cli
    from ccmpc.sim import simulate as simulate_module
    from ccmpc.sim.components import RunStatus

    real = simulate_module.run_loop

    def stops_early(loop, log, progress=None, **options):
        real(loop, log, progress, **options)
        log.truncate(3)  # as the loop does when a state becomes non-finite
        return RunStatus.NUMERICAL_FAILURE

    monkeypatch.setattr(simulate_module, "run_loop", stops_early)
    out = tmp_path / "run"
    args = ["run", "paper-dynamic-obstacles", "--duration", "0.05", "--out", str(out)]
    assert cli.main(args) == cli.EXIT_NUMERICAL_FAILURE
    err = capsys.readouterr().err
    assert "numerical failure" in err and len(err.strip().splitlines()) == 1
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "numerical_failure" and metrics["duration_s"] == 0.02
    assert (out / "trajectory.npz").is_file()


def test_unknown_plant_is_bad_input(capsys):
    from ccmpc import cli

    with pytest.raises(SystemExit) as info:  # argparse's own exit, status 2
        cli.main(["run", "paper-dynamic-obstacles", "--plant", "balloon"])
    assert info.value.code == 2
    assert "--plant" in capsys.readouterr().err
