"""Sweep building blocks: grid product, keys, Wilson intervals, summaries."""

from __future__ import annotations

import numpy as np
import pytest

from ccmpc.errors import ScenarioError
from ccmpc.scenarios import resolve_scenario
from ccmpc.sweep.grid import apply_params, build_grid, parse_set, run_key
from ccmpc.sweep.summary import (
    plot_summary,
    summarise_records,
    summary_markdown,
    wilson_interval,
)

pytestmark = pytest.mark.unit


def test_wilson_interval_matches_known_values_and_sampling():
    lo, hi = wilson_interval(0, 100)
    assert lo == 0.0 and hi == pytest.approx(0.0370, abs=1e-4)
    lo, hi = wilson_interval(50, 100)
    assert lo == pytest.approx(0.4038, abs=1e-4) and hi == pytest.approx(0.5962, abs=1e-4)
    # coverage by simulation: p = 0.02, n = 200 -> the interval covers p about 95 % of the time
    rng = np.random.default_rng(0)
    hits = [wilson_interval(int(k), 200) for k in rng.binomial(200, 0.02, size=4000)]
    coverage = np.mean([lo <= 0.02 <= hi for lo, hi in hits])
    assert 0.92 < coverage < 0.99


def test_grid_is_the_product_of_sets_methods_and_seeds():
    sets = [parse_set("delta=1e-3,1e-2"), parse_set("formation.speed=0.3,0.5,0.7")]
    grid = build_grid("s", ["ccmpc", "deterministic"], sets, runs=4, first_seed=10, duration=None)
    assert len(grid) == 2 * 3 * 2 * 4
    assert len({g.key for g in grid}) == len(grid)
    assert {g.seed for g in grid} == {10, 11, 12, 13}
    assert run_key("ccmpc", 1, {"b": 1, "a": 2}) == run_key("ccmpc", 1, {"a": 2, "b": 1})
    with pytest.raises(ScenarioError, match="unknown method"):
        build_grid("s", ["magic"], [], 1, 1, None)
    with pytest.raises(ScenarioError, match="the same key is given twice"):
        build_grid("s", ["ccmpc"], [parse_set("delta=0.1"), parse_set("delta=0.2")], 1, 1, None)


def test_apply_params_changes_the_scenario():
    sc = resolve_scenario("paper-dynamic-obstacles")
    changed = apply_params(
        sc,
        {
            "controller.delta": 0.01,
            "noise.position_std": 0.05,
            "formation.speed": 0.4,
            "controller.kmax": 7.0,
        },
    )
    assert changed.controller.delta == 0.01 and changed.noise.position_std == 0.05
    assert changed.formation.speed == 0.4 and changed.controller.kmax == 7


def test_summary_counts_collisions_and_steps():
    def rec(seed, collisions, steps):
        uav = {
            "id": 1,
            "convergence_time_s": 20.0 + seed,
            "orbital_length_m": 9.0,
            "rms_m": 1.5,
            "min_clearance_m": 0.2,
        }
        return {
            "scenario": "s",
            "method": "ccmpc",
            "seed": seed,
            "params": {"controller.delta": 0.01},
            "metrics": {
                "uavs": [uav],
                "collisions": collisions,
                "collision_steps": steps,
                "uav_steps": 1000,
                "fallbacks": 1,
            },
        }

    summary = summarise_records([rec(1, 0, 0), rec(2, 1, 5), rec(3, 0, 0), rec(4, 2, 7)])
    g = summary["groups"][0]
    assert g["runs"] == 4 and g["collisions"] == 3
    assert g["collision_rate_per_run"]["rate"] == 0.5
    assert g["collision_rate_per_uav_step"]["rate"] == pytest.approx(12 / 4000)
    conv = g["uavs"][0]["convergence_time_s"]
    assert conv["mean"] == pytest.approx(22.5) and conv["ci95"][0] < 22.5 < conv["ci95"][1]


def test_summary_of_one_uav_without_obstacles_has_no_clearance(tmp_path):
    """One UAV, no obstacle: every min clearance is None -> null in JSON, "-" in the table."""
    uav = {
        "id": 1,
        "convergence_time_s": None,
        "orbital_length_m": 0.1,
        "rms_m": 0.05,
        "min_clearance_m": None,
    }
    records = [
        {
            "scenario": "solo",
            "method": "ccmpc",
            "seed": seed,
            "params": {},
            "metrics": {
                "uavs": [uav],
                "collisions": 0,
                "collision_steps": 0,
                "uav_steps": 21,
                "fallbacks": 0,
                "min_separation_m": None,
            },
        }
        for seed in (1, 2)
    ]
    summary = summarise_records(records)
    assert summary["groups"][0]["min_clearance_m"] is None
    text = summary_markdown(summary, "solo")
    assert text.splitlines()[-1].endswith("| 0.00 | - |")
    assert [p.name for p in plot_summary(records, summary, tmp_path)] == [
        "metric_distributions.png"
    ]
