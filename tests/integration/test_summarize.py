"""`ccmpc summarize SWEEP_DIR`: the statistics files of a finished sweep folder, and
bad input (missing folder, empty or corrupt runs.jsonl, unknown reference, a --by
key not swept): exit 2, one line naming what is wrong, no traceback, nothing written."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from ccmpc import cli

pytestmark = pytest.mark.integration

OUTPUTS = ("paired.json", "encounters.json", "calibration.json", "calibration.png", "statistics.md")


def write_sweep(folder, records):
    folder.mkdir(parents=True, exist_ok=True)
    lines = [json.dumps(r, sort_keys=True) for r in records]
    (folder / "runs.jsonl").write_text("".join(line + "\n" for line in lines))
    return folder


def sweep_records(record):
    rows = [[900, 0, 1e-9], [60, 1, 6e-4], [30, 2, 0.06]] + [[0, 0, 0.0]] * 6
    return [
        record(m, seed, {"controller.delta": d}, rms=base + 0.01 * seed, calibration=rows)
        for m, base in (("ccmpc", 1.0), ("deterministic", 1.1))
        for seed in (1, 2, 3)
        for d in (0.01, 0.1)
    ]


def test_summarize_writes_the_statistics_of_a_sweep_folder(tmp_path, capsys, record):
    folder = write_sweep(tmp_path / "sweep", sweep_records(record))
    data = (folder / "runs.jsonl").read_bytes()
    assert cli.main(["summarize", str(folder), "--by", "delta"]) == 0
    out = capsys.readouterr().out
    assert "## Paired differences: method - ccmpc" in out and "wrote " in out
    for name in OUTPUTS:
        assert (folder / name).stat().st_size > 0, name
    assert (folder / "calibration.png").stat().st_size > 20_000
    assert (folder / "runs.jsonl").read_bytes() == data  # read only
    assert not [p for p in folder.iterdir() if ".tmp" in p.name]
    paired = json.loads((folder / "paired.json").read_text())
    assert paired["reference"] == "ccmpc" and paired["by"] == ["controller.delta"]
    (c,) = paired["groups"][0]["comparisons"]
    assert c["method"] == "deterministic" and c["pairs"] == 3 and c["used_pairs"] == 3
    rms = next(d for d in c["differences"] if d["metric"] == "rms_m" and d["uav"] == 1)
    assert rms["mean"] == pytest.approx(0.1) and rms["favours_reference"] == 3
    enc = json.loads((folder / "encounters.json").read_text())
    assert enc["groups"][0]["methods"][0]["solver_ok"]["encounters"] == 6
    cal = json.loads((folder / "calibration.json").read_text())
    assert cal["groups"][1]["deltas"] == [0.1]
    assert cal["groups"][0]["methods"][0]["bins"][2]["samples"] == 90

    elsewhere = tmp_path / "stats"  # --out, and the other reference
    argv = ["summarize", str(folder), "--reference", "deterministic", "--out", str(elsewhere)]
    assert cli.main([*argv, "--interval", "bootstrap", "--by", "none"]) == 0
    paired = json.loads((elsewhere / "paired.json").read_text())
    assert paired["interval"] == "bootstrap" and paired["by"] == [] and len(paired["groups"]) == 1
    (c,) = paired["groups"][0]["comparisons"]
    assert c["method"] == "ccmpc" and c["pairs"] == 6


def test_summarize_leaves_a_torn_last_line_out_and_says_so(tmp_path, capsys, record):
    folder = write_sweep(tmp_path / "s", sweep_records(record))
    with open(folder / "runs.jsonl", "ab") as handle:
        handle.write(b'{"method": "ccm')
    data = (folder / "runs.jsonl").read_bytes()
    assert cli.main(["summarize", str(folder)]) == 0
    assert "left out a torn last line" in capsys.readouterr().out
    assert (folder / "runs.jsonl").read_bytes() == data  # not repaired: that is the sweep's job


def _bad_cases(tmp_path, record):
    good = write_sweep(tmp_path / "good", sweep_records(record))
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "runs.jsonl").write_text("")
    corrupt = write_sweep(tmp_path / "corrupt", sweep_records(record))
    lines = (corrupt / "runs.jsonl").read_text().splitlines()
    lines[2] = lines[2].replace('"rms_m": ', '"rms_m": "x", "was": ', 1)
    (corrupt / "runs.jsonl").write_text("\n".join(lines) + "\n")
    nojson = write_sweep(tmp_path / "nojson", [])
    (nojson / "runs.jsonl").write_text("not json\n")
    no_ccmpc = write_sweep(tmp_path / "no_ccmpc", [record("orca", 1), record("deterministic", 1)])
    return [
        ([str(tmp_path / "missing")], f"{tmp_path / 'missing'}: no such folder"),
        ([str(tmp_path)], f"{tmp_path}: no runs.jsonl"),
        ([str(empty)], f"{empty / 'runs.jsonl'}: holds no complete run record"),
        ([str(corrupt)], f"{corrupt / 'runs.jsonl'}:3: not a run record"),
        ([str(nojson)], f"{nojson / 'runs.jsonl'}:1: not a run record"),
        ([str(good), "--reference", "magic"], "--reference magic: no run of it; methods here: "
                                              "ccmpc, deterministic"),
        ([str(good), "--by", "speed"], "--by speed: not swept in these runs; swept: "
                                       "controller.delta"),
        ([str(good), "--by", ","], "--by: no key given"),
        ([str(no_ccmpc)], "--reference: no run of ccmpc (the default); name one of "
                          "deterministic, orca"),
        ([str(good), "--out", str(good / "runs.jsonl")], "exists and is not a folder"),
    ]  # fmt: skip


def test_summarize_bad_input_exits_2_with_one_line_and_writes_nothing(tmp_path, capsys, record):
    for args, needle in _bad_cases(tmp_path, record):
        before = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
        assert cli.main(["summarize", *args]) == 2, args
        err = capsys.readouterr().err
        assert err.startswith("ccmpc: error: ") and needle in err, (args, err)
        assert len(err.strip().splitlines()) == 1
        after = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
        assert after == before, args


def test_summarize_bad_input_has_no_traceback_from_the_console(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "ccmpc.cli", "summarize", str(tmp_path / "nope")],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr == (
        f"ccmpc: error: {tmp_path / 'nope'}: no such folder "
        "(give a `ccmpc sweep` or `compare` output folder)\n"
    )
    proc = subprocess.run(
        [sys.executable, "-m", "ccmpc.cli", "summarize", str(tmp_path), "--interval", "z"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2 and "invalid choice" in proc.stderr
