"""Where benchmarks/experiments.py writes: its sweep folder by default, the committed
pages and data only with --update-docs.

The report tests rebuild the committed claim-baselines page from the committed
summaries in data/experiments/claim-baselines/ (its report needs no runs.jsonl),
once into a scratch --out and once with --update-docs into a scratch copy of the
repository's layout, and compare the tables with docs/results/experiments/.
"""

from __future__ import annotations

import importlib.util
import json
import shutil
import sys
from pathlib import Path

import pytest

REPOSITORY = Path(__file__).resolve().parents[2]
BENCHMARKS = REPOSITORY / "benchmarks"
COMMITTED = REPOSITORY / "data" / "experiments" / "claim-baselines"
COMMITTED_PAGE = REPOSITORY / "docs" / "results" / "experiments" / "claim-baselines.md"


@pytest.fixture(scope="module")
def experiments():
    """benchmarks/experiments.py as a module (its sibling provenance.py importable)."""
    sys.path.insert(0, str(BENCHMARKS))
    try:
        spec = importlib.util.spec_from_file_location("experiments", BENCHMARKS / "experiments.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules["experiments"] = module  # dataclasses look their module up there
        spec.loader.exec_module(module)
        yield module
    finally:
        sys.modules.pop("experiments", None)
        sys.path.remove(str(BENCHMARKS))


def _finished_sweep(out: Path) -> Path:
    """A sweep folder of claim-baselines holding the committed summaries and timing."""
    folder = out / "claim-baselines"
    folder.mkdir(parents=True)
    for name in ("paired.json", "encounters.json", "calibration.json", "timing.json"):
        shutil.copyfile(COMMITTED / name, folder / name)
    (folder / "statistics.md").write_text("# not copied by --update-docs\n")
    return folder


def _table(text: str) -> list[str]:
    return [line for line in text.splitlines() if line.startswith("| x")]


def _tree(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def test_by_default_pages_and_figures_stay_under_out(experiments, tmp_path):
    dest = experiments.outputs(tmp_path, update_docs=False)
    assert (dest.pages, dest.figures, dest.data) == (tmp_path, tmp_path / "figures", None)
    assert (dest.pages / dest.figure_link("x.png")).resolve() == (dest.figures / "x.png")


def test_update_docs_writes_the_sites_pages_figures_and_data(experiments, tmp_path):
    dest = experiments.outputs(tmp_path, update_docs=True)
    root = experiments.ROOT
    assert dest.pages == root / "docs" / "results" / "experiments"
    assert dest.figures == root / "docs" / "figures"
    assert dest.data == root / "data" / "experiments"
    assert (dest.pages / dest.figure_link("x.png")).resolve() == (dest.figures / "x.png")
    assert dest.summaries_of("claim") == "data/experiments/claim/"


def test_every_experiment_has_a_page(experiments):
    assert set(experiments.PAGES) == set(experiments.EXPERIMENTS)
    assert experiments.PAGES["delta-soft"] == "delta"
    assert experiments.PAGES["rotorpy-swap"] == "rotorpy"


@pytest.mark.parametrize("inside", ["docs", "docs/results", "data", "data/experiments"])
def test_sweeps_inside_docs_or_data_are_refused(experiments, inside, capsys):
    with pytest.raises(SystemExit) as stop:
        experiments.main(["delta", "--out", str(experiments.ROOT / inside)])
    assert stop.value.code == 2
    message = capsys.readouterr().err.strip()
    assert message.count("\n") == 0 and f"--out {experiments.ROOT / inside}" in message


def test_a_sweep_folder_outside_docs_and_data_is_accepted(experiments, tmp_path):
    assert not experiments.writes_committed_files(tmp_path)
    assert not experiments.writes_committed_files(experiments.ROOT / "runs" / "experiments")


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["delta", "--report-only"], "timing.json"),
        (["claim", "--refresh-braked", "--where", "sensing.estimate"], "--where"),
        (["claim", "--where", "sensing.estimate=raw"], "--where"),
        (["delta", "--runs", "0"], "--runs"),
    ],
)
def test_bad_input_is_one_line_and_exit_status_2(experiments, tmp_path, capsys, argv, named):
    with pytest.raises(SystemExit) as stop:
        experiments.main([*argv, "--out", str(tmp_path)])
    assert stop.value.code == 2
    message = capsys.readouterr().err.strip()
    assert message.count("\n") == 0 and named in message
    assert not any(tmp_path.iterdir())


def test_report_only_writes_the_page_under_out_and_leaves_docs_and_data_alone(
    experiments, tmp_path
):
    _finished_sweep(tmp_path)
    before = {top: _tree(REPOSITORY / top) for top in ("docs", "data")}
    assert experiments.main(["claim-baselines", "--report-only", "--out", str(tmp_path)]) == 0
    page = (tmp_path / "claim-baselines.md").read_text()
    figures = sorted(p.name for p in (tmp_path / "figures").iterdir())
    assert figures == [
        "claim-baselines_paired.png",
        "claim-baselines_paired_deterministic-matched.png",
        "claim-baselines_paired_deterministic-squared.png",
        "claim-baselines_paired_potential-field.png",
    ]
    assert all(f"](figures/{name})" in page for name in figures)
    assert _table(page) == _table(COMMITTED_PAGE.read_text())
    assert {top: _tree(REPOSITORY / top) for top in ("docs", "data")} == before


def test_update_docs_copies_the_summaries_and_writes_the_page_for_the_site(
    experiments, tmp_path, monkeypatch
):
    root = tmp_path / "repository"
    monkeypatch.setattr(experiments, "ROOT", root)
    out = tmp_path / "runs"
    _finished_sweep(out)
    argv = ["claim-baselines", "--report-only", "--update-docs", "--out", str(out)]
    assert experiments.main(argv) == 0
    page = root / "docs" / "results" / "experiments" / "claim-baselines.md"
    text = page.read_text()
    assert "](../../figures/claim-baselines_paired.png)" in text
    assert (root / "docs" / "figures" / "claim-baselines_paired.png").is_file()
    assert "`data/experiments/claim-baselines/`" in text
    assert _table(text) == _table(COMMITTED_PAGE.read_text())
    copied = sorted(p.name for p in (root / "data" / "experiments" / "claim-baselines").iterdir())
    assert copied == ["calibration.json", "encounters.json", "paired.json", "timing.json"]
    timing = json.loads((root / "data/experiments/claim-baselines/timing.json").read_text())
    assert timing == json.loads((COMMITTED / "timing.json").read_text())


def test_the_timing_line_names_commit_cpu_and_cores(experiments):
    line = experiments._timing_line(
        {
            "grid": 10,
            "ran": 10,
            "sweep_s": 60.0,
            "runs_per_minute": 10.0,
            "machine": {"commit": "0123456789ab", "dirty": False, "cpu_model": "CPU X", "cores": 4},
        }
    )
    assert line.endswith("Commit 0123456; CPU X; 4 cores.")
    unrecorded = experiments._timing_line({"grid": 10, "machine": {"recorded_in": "abc1234"}})
    assert "not recorded (the store was committed in abc1234)" in unrecorded
    assert "CPU model not recorded" in unrecorded
