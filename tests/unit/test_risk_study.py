"""The risk study's statistics (benchmarks/risk_study.py): rates over the runs whose
solver did not fail, paired differences on the seeds, and the dominance rule of its
verdicts, on metrics whose values are set here so that the answers are known."""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from ccmpc.analysis.metrics import RunMetrics
from ccmpc.scenarios import resolve_scenario
from ccmpc.sim.run import measure
from ccmpc.sim.simulate import simulate

pytestmark = pytest.mark.unit

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"


@pytest.fixture(scope="module")
def study():
    sys.path.insert(0, str(BENCHMARKS))
    try:
        import risk_study

        yield risk_study
    finally:
        sys.path.remove(str(BENCHMARKS))
        sys.modules.pop("risk_study", None)


@pytest.fixture(scope="module")
def template() -> RunMetrics:
    """One real run's metrics (the paper scenario, 0.2 s), whose fields the tests set."""
    return measure(simulate(resolve_scenario("paper-dynamic-obstacles"), method="deterministic",
                            seed=1, duration=0.2, record_timing=False))  # fmt: skip


def _run(template: RunMetrics, rms: float, encounters: int = 10, hit: int = 0, fallbacks: int = 0,
         length: float = 10.0, clearance: float = 0.3) -> RunMetrics:  # fmt: skip
    uavs = tuple(dataclasses.replace(u, rms_m=rms, orbital_length_m=length,
                                     min_clearance_m=clearance)
                 for u in template.uavs)  # fmt: skip
    return dataclasses.replace(template, uavs=uavs, encounters=encounters,
                               encounters_with_collision=hit, fallbacks=fallbacks,
                               collisions=hit)  # fmt: skip


def _point(study, template, method, value, rms, **keys):
    runs = {seed: _run(template, r, **keys) for seed, r in enumerate(rms, start=1)}
    return study.Point(method, "controller.delta", value, runs)


RMS = [1.0, 1.1, 0.9, 1.05, 0.95, 1.02]


def test_rates_leave_out_the_runs_whose_solver_failed(study, template):
    runs = {1: _run(template, 1.0, hit=1), 2: _run(template, 1.0, hit=3, fallbacks=2),
            3: _run(template, 1.0)}  # fmt: skip
    point = study.Point("ccmpc", "controller.delta", 0.003, runs)
    total, hit, rate, (lo, hi) = point.rate()
    assert (total, hit, point.failed()) == (20, 1, 1)
    assert rate == pytest.approx(0.05) and lo < 0.05 < hi


def test_paired_differences_are_the_mean_of_the_per_seed_differences(study, template):
    a = _point(study, template, "ccmpc", 0.01, [r - 0.05 + 0.01 * i for i, r in enumerate(RMS)])
    b = _point(study, template, "ccmpc", 0.003, RMS)
    d = study.paired(a, b, "rms_m")
    expected = np.mean([0.01 * i - 0.05 for i in range(len(RMS))])
    assert d.n == len(RMS) and d.mean == pytest.approx(expected)
    longer = _point(study, template, "ccmpc", 0.01, RMS, length=10.5)
    assert study.paired(longer, b, "orbital_length_m", relative=True).mean == pytest.approx(0.05)


def test_the_dominance_rule(study, template):
    better = _point(study, template, "ccmpc", 0.01, [r - 0.1 for r in RMS])
    worse = _point(study, template, "deterministic", 0.3, RMS)
    assert study.dominates(better, worse) and not study.dominates(worse, better)
    assert study.dominated_points([better, worse]) == {worse.label: [better.label]}
    # the same tracking with more solver failures dominates nothing
    failing = _point(study, template, "ccmpc", 0.01, [r - 0.1 for r in RMS], fallbacks=1)
    assert not study.dominates(failing, worse)
    # safer by Wilson intervals that do not overlap, tracking not worse: dominates
    safe = _point(study, template, "ccmpc", 1e-4, RMS, encounters=40, hit=0)
    risky = _point(study, template, "deterministic", 0.05, RMS, encounters=40, hit=20)
    assert study.dominates(safe, risky) and not study.dominates(risky, safe)
    # better tracking bought with clearance where neither collided: not as safe
    closer = [0.3 - 0.05 + 0.001 * i for i in range(len(RMS))]
    runs = {seed: _run(template, r - 0.1, clearance=c)
            for seed, (r, c) in enumerate(zip(RMS, closer, strict=True), start=1)}  # fmt: skip
    assert not study.dominates(
        study.Point("deterministic", "controller.d_safe", 0.05, runs), better
    )
    # equally safe and equally good: neither
    twin = _point(study, template, "deterministic", 0.15, RMS)
    assert not study.dominates(worse, twin) and not study.dominates(twin, worse)


def test_the_study_reads_its_sweep_folders(study, template, tmp_path):
    folder = tmp_path / "frontier" / "paper-dynamic-obstacles" / "ccmpc"
    folder.mkdir(parents=True)
    lines = [json.dumps({"seed": s, "method": "ccmpc", "params": {"controller.delta": v},
                         "metrics": _run(template, 1.0 + v).to_dict()})
             for v in (0.003, 0.1) for s in (1, 2)]  # fmt: skip
    (folder / "runs.jsonl").write_text("\n".join(lines) + "\n")
    points = study.points_of(folder, "ccmpc", "controller.delta")
    assert [(p.value, sorted(p.runs)) for p in points] == [(0.003, [1, 2]), (0.1, [1, 2])]
    summary = study.summary(tmp_path)["scenarios"]["paper-dynamic-obstacles"]
    far = summary["points"]["ccmpc"][1]
    assert far["rms_minus_reference_m"]["mean"] == pytest.approx(0.1 - 0.003)
