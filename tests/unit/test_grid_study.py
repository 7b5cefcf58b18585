"""The grid study's page (benchmarks/grid_study.py): from a store of short real runs at
two grids, its tables count the runs and pair them on the seeds, the paired RMS
difference is the mean of the per-seed differences computed here from the records,
and its figure is written."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import pytest

from ccmpc.scenarios import resolve_scenario
from ccmpc.sim.run import run_metrics
from ccmpc.sim.simulate import simulate
from ccmpc.sweep.grid import apply_params

pytestmark = pytest.mark.unit

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"


@pytest.fixture(scope="module")
def grid_study():
    sys.path.insert(0, str(BENCHMARKS))
    try:
        import grid_study

        yield grid_study
    finally:
        sys.path.remove(str(BENCHMARKS))
        sys.modules.pop("grid_study", None)


#: the scenario of the short runs: the paper's, whose kernels the suite compiles anyway
SCENARIO = "paper-dynamic-obstacles"


def _store(folder: Path) -> list[dict]:
    """Two seeds of the paper scenario for 0.3 s at 100 and 20 stages, as runs.jsonl
    records."""
    base = resolve_scenario(SCENARIO)
    records = []
    for steps in (100, 20):
        scenario = apply_params(base, {"controller.steps": float(steps)})
        for seed in (1, 2):
            result = simulate(scenario, seed=seed, duration=0.3)
            records.append({"seed": seed, "method": "ccmpc",
                            "params": {"controller.steps": float(steps)},
                            "metrics": run_metrics(result)})  # fmt: skip
    folder.mkdir(parents=True)
    (folder / "runs.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    return records


def _team_rms(record: dict) -> float:
    values = [u["rms_m"] for u in record["metrics"]["uavs"]]
    return math.sqrt(sum(v * v for v in values) / len(values))


def test_the_page_pairs_each_grid_with_100_stages_on_the_seeds(grid_study, tmp_path, monkeypatch):
    monkeypatch.setattr(grid_study, "SCENARIOS", (SCENARIO,))
    records = _store(tmp_path / "grid" / SCENARIO)
    lines = grid_study.page_lines(tmp_path / "grid", lambda f: f"figures/{f}", tmp_path / "fig")
    assert (tmp_path / "fig" / "grid_frontier.png").stat().st_size > 0
    rows = [line for line in lines if line.startswith("| 100 |") or line.startswith("| 20 |")]
    assert rows[0].startswith("| 100 | 0.01 | 2 |") and rows[1].startswith("| 20 | 0.05 | 2 |")
    paired = rows[2].split(" | ")
    assert paired[:2] == ["| 20", "2"]  # two seeds paired
    rms = {(r["params"]["controller.steps"], r["seed"]): _team_rms(r) for r in records}
    expected = sum(rms[(20.0, s)] - rms[(100.0, s)] for s in (1, 2)) / 2
    assert paired[2].startswith(f"{expected:+.3g} [")


def test_the_study_sweeps_every_scenario_in_passes_then_summarises(grid_study, tmp_path):
    calls, summaries = [], []
    grid_study.run_study(lambda scenario, seeds, folder: calls.append((scenario, seeds)),
                         summaries.append, 20, tmp_path)  # fmt: skip
    n = len(grid_study.SCENARIOS)
    assert [seeds for _, seeds in calls] == [2] * n + [5] * n + [20] * n
    assert [s for s, _ in calls[:n]] == list(grid_study.SCENARIOS)
    assert summaries == [tmp_path / s for s in grid_study.SCENARIOS] * 3  # after each sweep
    assert grid_study.sweep_sets() == ["controller.steps=100,50,25,20"]
