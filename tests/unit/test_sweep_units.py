"""Sweep building blocks: grid product, keys, Wilson intervals, summaries."""

from __future__ import annotations

import itertools
import json
import shutil
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from ccmpc.analysis.run_records import record_key, run_key
from ccmpc.errors import DataError, ScenarioError, UsageError
from ccmpc.scenarios import load_scenario, resolve_scenario
from ccmpc.sweep.grid import apply_params, build_grid, parse_set, scenario_hash
from ccmpc.sweep.store import open_store
from ccmpc.sweep.summary import (
    distributions_figure,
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
    grid = build_grid(
        "paper-dynamic-obstacles",
        ["ccmpc", "deterministic"],
        sets,
        runs=4,
        first_seed=10,
        duration=None,
    )
    assert len(grid) == 2 * 3 * 2 * 4
    assert len({g.key for g in grid}) == len(grid)
    assert {g.seed for g in grid} == {10, 11, 12, 13}
    assert run_key("ccmpc", 1, {"b": 1, "a": 2}) == run_key("ccmpc", 1, {"a": 2, "b": 1})
    with pytest.raises(UsageError, match="unknown method"):
        build_grid("s", ["magic"], [], 1, 1, None)
    with pytest.raises(UsageError, match="--methods: no method given"):
        build_grid("s", [], [], 1, 1, None)
    with pytest.raises(UsageError, match="--methods: the same method is given twice"):
        build_grid("s", ["ccmpc", "ccmpc"], [], 1, 1, None)
    with pytest.raises(UsageError, match="the same key is given twice"):
        build_grid("s", ["ccmpc"], [parse_set("delta=0.1"), parse_set("delta=0.2")], 1, 1, None)


def test_joined_keys_are_one_axis_of_the_grid():
    axis = parse_set("noise.position_std+noise.velocity_std=0.03,0.2")
    assert axis == ("noise.position_std+noise.velocity_std", [0.03, 0.2])
    grid = build_grid("paper-dynamic-obstacles", ["ccmpc"], [axis], 2, 1, None)
    assert len(grid) == 2 * 2  # two values of the joined axis, not 2 x 2
    assert {g.params for g in grid} == {
        (("noise.position_std", 0.03), ("noise.velocity_std", 0.03)),
        (("noise.position_std", 0.2), ("noise.velocity_std", 0.2)),
    }
    with pytest.raises(UsageError, match="unknown key"):
        parse_set("noise.position_std+noise.magic=0.1")
    with pytest.raises(UsageError, match="joined twice"):
        parse_set("delta+controller.delta=0.1")
    with pytest.raises(UsageError, match="the same key is given twice"):
        build_grid("s", ["ccmpc"], [axis, parse_set("noise.velocity_std=0.1")], 1, 1, None)


def test_offset_scale_and_sensing_keys():
    sc = resolve_scenario("paper-dynamic-obstacles")
    changed = apply_params(sc, {"formation.offset_scale": 0.5, "sensing.latency_steps": 2.0})
    for before, after in zip(sc.uavs, changed.uavs, strict=True):
        assert np.allclose(after.offset, 0.5 * np.asarray(before.offset))
        assert np.allclose(after.target_offset, 0.5 * np.asarray(before.target_offset))
    assert changed.sensing.latency_steps == 2
    assert apply_params(sc, {"sensing.latency_steps": 0.0}).sensing.latency_steps == 0
    assert sc.sensing.latency_steps == 0  # the original is left alone
    with pytest.raises(ScenarioError, match="offset_scale"):
        apply_params(sc, {"formation.offset_scale": 0.0})
    with pytest.raises(ScenarioError, match="dropout_probability"):
        apply_params(sc, {"sensing.dropout_probability": 1.0})
    # the one key whose values are names
    assert parse_set("sensing.estimate=kalman,raw") == ("sensing.estimate", ["kalman", "raw"])
    assert apply_params(sc, {"sensing.estimate": "raw"}).sensing.estimate == "raw"
    with pytest.raises(UsageError, match="not one of kalman, raw"):
        parse_set("sensing.estimate=kalman,magic")
    with pytest.raises(UsageError, match="takes names"):
        parse_set("sensing.estimate+delta=raw")
    grid = build_grid(
        "paper-dynamic-obstacles", ["ccmpc"], [parse_set("sensing.estimate=kalman,raw")], 1, 1, None
    )
    assert len({g.key for g in grid}) == 2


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


def metrics_dict(seed=1, uavs=None, **changes):
    """A complete metrics.json object (as runs.jsonl holds it)."""
    uav = {
        "id": 1,
        "convergence_time_s": 20.0,
        "orbital_length_m": 9.0,
        "rms_m": 1.5,
        "min_clearance_m": 0.2,
    }
    metrics = {
        "scenario": "s",
        "method": "ccmpc",
        "seed": seed,
        "duration_s": 30.0,
        "uavs": [uav] if uavs is None else uavs,
        "collisions": 0,
        "collision_steps": 0,
        "collision_steps_during": None,
        "uav_steps": 1000,
        "min_separation_m": None,
        "fallbacks": 0,
        "recoveries": 0,
        "solver_status": {"CONVERGED": 1000},
        "chance_margin_m": {"first_stage": 0.04, "last_stage": 0.3},
        "solve_time_ms": {"mean": 0.4, "p99": 0.9, "max": 1.3},
    }
    metrics.update(changes)
    return metrics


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
            "metrics": metrics_dict(
                seed, [uav], collisions=collisions, collision_steps=steps, fallbacks=1
            ),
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
            "metrics": metrics_dict(seed, [uav], uav_steps=21),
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
    # a swept name (sensing.estimate) is labelled as it is, numbers in short form
    for r, estimate in zip(records, ("kalman", "raw"), strict=True):
        r["params"] = {"sensing.estimate": estimate, "controller.delta": 0.01}
    named = summarise_records(records)
    text = summary_markdown(named, "solo")
    assert "sensing.estimate=raw" in text and "controller.delta=0.01" in text
    assert plot_summary(records, named, tmp_path / "named")


@pytest.mark.parametrize("n_values", [3, 8])
def test_distribution_box_labels_do_not_overlap(n_values):
    """A sweep over a long setting name (here 3 or 8 values of
    controller.neighbour_slots, two methods): every box's tick label keeps clear of
    its neighbours' in each panel (they overlapped in a 3-value sweep before)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    records = [
        {"scenario": "s", "method": method, "seed": 1,
         "params": {"controller.neighbour_slots": k, "noise.position_std": 0.05},
         "metrics": metrics_dict(1)}
        for method in ("ccmpc", "deterministic") for k in range(3, 3 + n_values)
    ]  # fmt: skip
    fig = distributions_figure(records)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    for ax in fig.axes:
        boxes = sorted(
            (t.get_window_extent(renderer) for t in ax.get_xticklabels() if t.get_text()),
            key=lambda b: b.x0,
        )
        assert len(boxes) == 2 * n_values
        for left, right in itertools.pairwise(boxes):
            assert left.x1 <= right.x0, (left, right)


BUILTIN = "paper-dynamic-obstacles"
DELTA_SWEEP = Path(__file__).resolve().parents[2] / "data" / "sweeps" / "delta-1000"


def test_obstacle_acceleration_scale_multiplies_only_white_noise_obstacles():
    sc = resolve_scenario("delta-calibration")
    (before,) = sc.obstacles
    assert before.motion == "white-noise" and before.acceleration_std > 0
    twice = apply_params(sc, {"obstacles.acceleration_std_scale": 2.0})
    assert twice.obstacles[0].acceleration_std == 2.0 * before.acceleration_std
    # the tracker's model is not the world's: it stays as it was
    assert twice.noise.obstacle_acceleration_std == sc.noise.obstacle_acceleration_std
    assert scenario_hash(twice) != scenario_hash(sc)
    with pytest.raises(ScenarioError, match="no white-noise obstacle"):
        apply_params(resolve_scenario(BUILTIN), {"obstacles.acceleration_std_scale": 2.0})
    with pytest.raises(ScenarioError, match="must be >= 0"):
        apply_params(sc, {"obstacles.acceleration_std_scale": -1.0})


def test_wind_keys_set_the_gusts():
    sc = resolve_scenario(BUILTIN)
    windy = apply_params(sc, {"wind.std": 0.5, "wind.time_constant": 3.0})
    assert windy.wind.std == (0.5, 0.5, 0.5) and windy.wind.time_constant == 3.0
    assert sc.wind.std == (0.0, 0.0, 0.0)
    with pytest.raises(ScenarioError, match=r"wind\.time_constant"):
        apply_params(sc, {"wind.time_constant": 0.0})
    assert parse_set("wind.std=0,0.5") == ("wind.std", [0.0, 0.5])


def test_optional_fields_at_their_listed_values_leave_the_scenario_hash_fixed():
    # the paper scenario with every optional field of the hash at its listed value
    # (the unconverged-residual monitor off) hashes to this constant, so that the stores
    # of such runs stay resumable; the monitor at its default changes results, so the
    # default scenario hashes differently
    old = "3c02d8a4fa3b6c29e091bf4c41ece0a2418d92e9d3aa014fc929ed980f26d158"
    sc = apply_params(resolve_scenario(BUILTIN), {"controller.unconverged_residual": 0.0})
    assert scenario_hash(sc) == old
    assert scenario_hash(resolve_scenario(BUILTIN)) != old
    changed = apply_params(sc, {"noise.obstacle_initial_velocity_std": 0.2})
    assert changed.noise.obstacle_initial_velocity_std == 0.2
    assert scenario_hash(changed) != scenario_hash(sc)
    # the same for the slots (controller.neighbourhood) and [random_transitions]
    slots = apply_params(sc, {"controller.neighbour_slots": 3.0})
    assert slots.controller.neighbour_slots == 3
    assert scenario_hash(slots) != scenario_hash(sc)
    assert resolve_scenario("random-transitions-20").random_transitions is not None


def builtin_text(name: str = BUILTIN) -> str:
    return resources.files("ccmpc.scenarios").joinpath(f"builtin/{name}.toml").read_text()


def test_scenario_hash_is_of_the_content_not_the_file(tmp_path):
    builtin = scenario_hash(resolve_scenario(BUILTIN))
    copy = tmp_path / "renamed-copy.toml"
    copy.write_text("# the same scenario, another name and a comment\n" + builtin_text())
    assert scenario_hash(load_scenario(copy)) == builtin
    edited = tmp_path / "edited.toml"
    assert "duration = 30.0" in builtin_text()
    edited.write_text(builtin_text().replace("duration = 30.0", "duration = 31.0"))
    assert scenario_hash(load_scenario(edited)) != builtin
    assert scenario_hash(resolve_scenario("paper-formation-change")) != builtin


def test_run_key_holds_scenario_hash_and_duration(tmp_path):
    sc = resolve_scenario(BUILTIN)
    default = build_grid(BUILTIN, ["ccmpc"], [], 2, 1, None)
    explicit = build_grid(BUILTIN, ["ccmpc"], [], 2, 1, sc.duration)
    shorter = build_grid(BUILTIN, ["ccmpc"], [], 2, 1, 0.5)
    assert [s.key for s in default] == [s.key for s in explicit]  # same simulated time
    assert not {s.key for s in default} & {s.key for s in shorter}
    assert {s.duration_s for s in shorter} == {0.5}
    assert {s.scenario_hash for s in default} == {scenario_hash(sc)}
    edited = tmp_path / "edited.toml"  # the sphere moves a little faster
    edited.write_text(
        builtin_text().replace("velocity = [0.0, 0.5, 0.0]", "velocity = [0.0, 0.6, 0.0]")
    )
    moved = build_grid(str(edited), ["ccmpc"], [], 2, 1, None)
    assert moved[0].duration_s == default[0].duration_s == 30.0
    assert not {s.key for s in default} & {s.key for s in moved}
    record = {
        "scenario": BUILTIN,
        "method": "ccmpc",
        "seed": 1,
        "params": {},
        "scenario_hash": default[0].scenario_hash,
        "duration_s": default[0].duration_s,
        "metrics": {},
    }
    assert record_key(record) == default[0].key
    unhashed = {k: v for k, v in record.items() if k not in ("scenario_hash", "duration_s")}
    assert record_key(unhashed) == run_key("ccmpc", 1, {}) != default[0].key


def _record(digest, duration_s, seed=1):
    return {
        "scenario": "s",
        "scenario_hash": digest,
        "method": "ccmpc",
        "seed": seed,
        "params": {},
        "duration_s": duration_s,
        "metrics": metrics_dict(seed),
    }


@pytest.mark.parametrize(
    ("stored", "needle"),
    [
        (_record("b" * 64, 2.0), "holds runs of another sweep (scenario 's' hash bbbbbbbbbbbb"),
        (_record("a" * 64, 3.0), "3 s; this sweep: hash aaaaaaaaaaaa, 2 s"),
        (
            {k: v for k, v in _record("a" * 64, 2.0).items() if k != "scenario_hash"},
            "recorded without a scenario hash",
        ),
    ],
)
def test_store_of_another_sweep_is_refused_untouched(tmp_path, stored, needle):
    path = tmp_path / "sweep" / "runs.jsonl"
    path.parent.mkdir()
    data = (json.dumps(stored) + "\n" + '{"scenario": "torn').encode()
    path.write_bytes(data)
    with pytest.raises(UsageError, match="another --out") as info:
        open_store(path, sweep=("a" * 64, 2.0))
    message = str(info.value)
    assert message.startswith(f"{path.parent}: ") and needle in message
    assert "\n" not in message
    assert path.read_bytes() == data and not path.with_name("runs.jsonl.torn").exists()
    same = open_store(path.with_name("mine.jsonl"), sweep=("a" * 64, 2.0))
    assert same.append(_record("a" * 64, 2.0))
    again = open_store(path.with_name("mine.jsonl"), sweep=("a" * 64, 2.0))
    assert len(again.records) == 1 and not again.append(_record("a" * 64, 2.0))


def test_runs_jsonl_without_scenario_hash_and_duration_is_summarised(tmp_path):
    """data/sweeps/delta-1000 holds records without scenario_hash/duration_s: its
    summary reproduces."""
    copy = tmp_path / "runs.jsonl"
    shutil.copyfile(DELTA_SWEEP / "runs.jsonl", copy)
    store = open_store(copy)
    assert store.repaired_bytes == 0 and "scenario_hash" not in store.records[0]
    summary = summarise_records(store.records)
    expected = json.loads((DELTA_SWEEP / "summary.json").read_text())
    assert summary["runs"] == expected["runs"] == 1002
    assert summary["groups"] == expected["groups"]


def test_worker_refuses_a_scenario_that_changed_since_the_sweep_started():
    from ccmpc.sweep.runner import execute_run

    spec = {
        "scenario": BUILTIN,
        "method": "ccmpc",
        "seed": 1,
        "params": [],
        "duration": 0.1,
        "scenario_hash": "0" * 64,
        "duration_s": 0.1,
    }
    with pytest.raises(ScenarioError, match="not the scenario the sweep started with"):
        execute_run(spec)


@pytest.mark.parametrize(
    ("line", "needle"),
    [
        ("{not json", "Expecting property name"),
        ('{"scenario": "s", "seed": 1, "params": {}, "metrics": {}}', "missing key 'method'"),
        ('["a list"]', "not a run record"),
        (
            json.dumps({**_record("a" * 64, 2.0, 2), "metrics": {"uavs": []}}),
            "metrics.uavs: expected a non-empty list",
        ),
        (
            json.dumps({**_record("a" * 64, 2.0, 2), "metrics": metrics_dict(2, collisions="two")}),
            "metrics.collisions: expected a count",
        ),
    ],
)
def test_a_corrupt_runs_jsonl_line_is_a_data_error_naming_file_and_line(tmp_path, line, needle):
    path = tmp_path / "runs.jsonl"
    data = (json.dumps(_record("a" * 64, 2.0)) + "\n" + line + "\n").encode()
    path.write_bytes(data)
    with pytest.raises(DataError) as info:
        open_store(path, sweep=("a" * 64, 2.0))
    message = str(info.value)
    assert message.startswith(f"{path}:2: not a run record (") and needle in message
    assert "\n" not in message and "move the file away" in message
    assert path.read_bytes() == data


def test_table_1_is_a_summary_of_the_records():
    from ccmpc.analysis.compare import summarise, table_from_records, table_markdown

    def record(method, seed):
        rms = 1.0 + 0.1 * seed + (0.5 if method == "deterministic" else 0.0)
        uav = {
            "id": 1,
            "convergence_time_s": None if seed == 3 else 20.0 + seed,
            "orbital_length_m": 9.0 + seed,
            "rms_m": rms,
            "min_clearance_m": 0.1 * seed,
        }
        metrics = metrics_dict(
            seed, [uav], method=method, collisions=int(seed == 2), fallbacks=seed, recoveries=1
        )
        return {"scenario": "s", "method": method, "seed": seed, "params": {}, "metrics": metrics}

    records = [record(m, s) for s in (1, 2, 3) for m in ("deterministic", "ccmpc")]
    records.append(record("ccmpc", 9))  # not one of this table's seeds: left out
    table = table_from_records("s", [1, 2, 3], ["ccmpc", "deterministic"], records)
    assert table["scenario"] == "s" and table["runs"] == 3 and table["seeds"] == [1, 2, 3]
    assert list(table["methods"]) == ["ccmpc", "deterministic"]  # the order asked for
    ccmpc = table["methods"]["ccmpc"]
    (uav,) = ccmpc["uavs"]
    assert uav["convergence_time_s"] == {
        "mean": pytest.approx(21.5),
        "std": pytest.approx(np.std([21.0, 22.0], ddof=1)),
        "converged": 2,
    }
    assert uav["rms_m"]["mean"] == pytest.approx(1.2)
    assert uav["orbital_length_m"]["std"] == pytest.approx(1.0)
    assert set(uav["rms_m"]) == {"mean", "std"}  # Table 1's shape: mean and std
    assert ccmpc["collisions"] == 1 and ccmpc["runs_with_collision"] == 1
    assert ccmpc["fallbacks"] == 6 and ccmpc["recoveries"] == 3
    assert ccmpc["min_clearance_m"] == pytest.approx(0.1) and ccmpc["min_separation_m"] is None
    by_method = {
        m: [r["metrics"] for r in records[:6] if r["method"] == m] for m in table["methods"]
    }
    assert summarise("s", [1, 2, 3], by_method) == table
    text = table_markdown(table)
    assert "| ccmpc | 1 | 21.5 ± 0.7 (2/3) | 11.00 ± 1.00 | 1.20 ± 0.10 |" in text
    assert "| ccmpc | 1 (1) | - | 0.100 | 6 | 3 | 0.90 |" in text
    with pytest.raises(DataError, match="no record of deterministic seed 4"):
        table_from_records("s", [1, 4], ["ccmpc", "deterministic"], [*records, record("ccmpc", 4)])
