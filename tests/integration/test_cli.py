"""The command line: the demo runs and writes its figure; bad input exits 2 without a
traceback and leaves existing files alone."""

from __future__ import annotations

import subprocess
import sys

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
    from ccmpc.errors import ScenarioError, SolverError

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
