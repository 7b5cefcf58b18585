"""Metrics with the paper's definitions, on synthetic trajectories with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from ccmpc.analysis.metrics import compute_metrics, convergence_time

pytestmark = pytest.mark.unit


def arrays(p, target, obstacles=None, radius=0.1, dt=0.01):
    K, n, _ = p.shape
    obs_p = np.zeros((K, 0, 3)) if obstacles is None else obstacles[0]
    axes = np.zeros((0, 3)) if obstacles is None else obstacles[1]
    rot = np.zeros((0, 3, 3)) if obstacles is None else np.repeat(np.eye(3)[None], len(axes), 0)
    return {
        "t": dt * np.arange(K),
        "p": p,
        "target": target,
        "uav_radius": np.full(n, radius),
        "obstacle_p": obs_p,
        "obstacle_axes": axes,
        "obstacle_rotation": rot,
        "solve_time": np.full((K, n), 1e-3),
    }


def test_convergence_needs_more_than_three_seconds_inside():
    t = 0.01 * np.arange(4001)  # 40 s
    d = np.where(t < 10, 1.0, 0.1)
    d[(t > 12) & (t < 14)] = 0.5  # leaves again after 2 s: the first entry does not count
    assert convergence_time(t, d) == pytest.approx(14.0, abs=0.011)
    assert convergence_time(t, np.ones_like(t)) is None
    late = np.where(t < 38, 1.0, 0.0)  # only 2 s left at the end: not converged
    assert convergence_time(t, late) is None


def test_orbital_length_rms_and_window():
    K = 4001  # 40 s; metrics use 0-30 s
    t = 0.01 * np.arange(K)
    p = np.zeros((K, 1, 3))
    p[:, 0, 0] = 0.1 * t  # 0.1 m/s along x
    target = np.zeros((K, 1, 3))
    target[:, 0, 0] = 0.1 * t + 2.0  # constant 2 m lag
    m = compute_metrics(arrays(p, target))
    assert m["uavs"][0]["orbital_length_m"] == pytest.approx(3.0, rel=1e-9)
    assert m["uavs"][0]["rms_m"] == pytest.approx(2.0)
    assert m["collisions"] == 0 and m["min_separation_m"] is None


def test_collision_events_with_an_ellipsoid_and_between_uavs():
    K = 300
    p = np.zeros((K, 2, 3))
    p[:, 0, 0] = np.linspace(-2, 2, K)  # UAV 1 passes through a sphere of radius 0.5
    p[:, 1] = [0.0, 5.0, 0.0]
    p[20:30, 1] = p[20:30, 0] + [0.0, 0.15, 0]  # UAV 2 touches UAV 1 (far from the sphere)
    obs = (np.zeros((K, 1, 3)), np.array([[0.5, 0.5, 0.5]]))
    m = compute_metrics(arrays(p, p.copy(), obs))
    assert m["collisions"] == 2  # one entry into the obstacle, one UAV-UAV contact
    assert m["uavs"][0]["min_clearance_m"] < 0
    assert m["min_separation_m"] == pytest.approx(0.15)
    assert m["collision_steps"] > 10


def test_collision_steps_are_split_by_control_mode():
    K = 300
    p = np.zeros((K, 1, 3))
    p[:, 0, 0] = np.linspace(-2, 2, K)  # passes through a sphere of radius 0.5
    obs = (np.zeros((K, 1, 3)), np.array([[0.5, 0.5, 0.5]]))
    a = arrays(p, p.copy(), obs)
    contact = np.abs(p[:, 0, 0]) <= 0.6  # UAV radius 0.1 + sphere 0.5
    mode = np.zeros((K, 1), dtype=np.int8)
    mode[: K // 2] = 1  # the first half flown in recovery, the rest nominal
    a["control_mode"] = mode
    m = compute_metrics(a)
    during = m["collision_steps_during"]
    assert sum(during.values()) == m["collision_steps"] == int(contact.sum())
    assert during["recovery"] == int(contact[: K // 2].sum()) > 0
    assert during["nominal"] == int(contact[K // 2 :].sum()) > 0 and during["brake"] == 0
    del a["control_mode"]
    assert compute_metrics(a)["collision_steps_during"] is None  # a trajectory without control_mode


# --- RunMetrics: the typed record behind metrics.json and runs.jsonl ------------------------

METRICS_JSON = {  # today's metrics.json, keys in the order ccmpc writes them
    "scenario": "paper-dynamic-obstacles",
    "method": "ccmpc",
    "seed": 1,
    "duration_s": 30.0,
    "uavs": [
        {
            "id": 1,
            "convergence_time_s": 20.2,
            "orbital_length_m": 9.62,
            "rms_m": 1.54,
            "min_clearance_m": 0.31,
            "tracking_power_above_0p5hz_m2": 1e-4,
            "input_total_variation_per_s": 0.5,
        },
        {
            "id": 2,
            "convergence_time_s": None,
            "orbital_length_m": 11.9,
            "rms_m": 2.16,
            "min_clearance_m": None,
            "tracking_power_above_0p5hz_m2": 2e-4,
            "input_total_variation_per_s": 0.7,
        },
    ],
    "collisions": 1,
    "collision_steps": 4,
    "collision_steps_during": {"nominal": 3, "recovery": 1, "brake": 0},
    "uav_steps": 6002,
    "min_separation_m": 0.41,
    "fallbacks": 2,
    "recoveries": 3,
    "solver_status": {"CONVERGED": 5990, "DIVERGED": 12},
    "chance_margin_m": {"first_stage": 0.04, "last_stage": 0.3},
    "solve_time_ms": {"mean": 0.4, "p99": 0.9, "max": 1.3},
    "status": "collision",
    "encounters": 5,
    "encounters_with_collision": 1,
    "calibration": [[10, 0], [2, 1]],
}


def test_run_metrics_round_trips_metrics_json_exactly():
    import json

    from ccmpc.analysis.metrics import RunMetrics

    m = RunMetrics.from_dict(METRICS_JSON)
    assert m.to_dict() == METRICS_JSON
    assert list(m.to_dict()) == list(METRICS_JSON)  # metrics.json keeps its key order
    assert list(m.to_dict()["uavs"][0]) == list(METRICS_JSON["uavs"][0])
    assert RunMetrics.from_dict(json.loads(json.dumps(m.to_dict()))) == m
    assert m.uavs[1].convergence_time_s is None and m.min_clearance_m == 0.31
    assert m.solve_time_p99_ms == 0.9 and m.chance_margin_last_m == 0.3
    with pytest.raises(AttributeError):
        m.collisions = 0  # frozen


def test_records_without_the_optional_fields_read_as_none():
    from ccmpc.analysis.metrics import RunMetrics
    from ccmpc.errors import DataError

    new = ("status", "encounters", "encounters_with_collision", "calibration")
    old = {k: v for k, v in METRICS_JSON.items() if k not in new}
    old["uavs"] = [{k: v for k, v in u.items() if not k.startswith(("tracking", "input"))}
                   for u in METRICS_JSON["uavs"]]  # fmt: skip
    m = RunMetrics.from_dict(old)
    assert m.status is None and m.encounters is None and m.calibration is None
    assert m.uavs[0].tracking_power_above_0p5hz_m2 is None
    with pytest.raises(DataError, match="calibration"):
        RunMetrics.from_dict({**METRICS_JSON, "calibration": [[1, 0, 0.1, 4]]})


def test_run_metrics_reads_records_without_recoveries_and_solver_status():
    """data/sweeps/delta-1000/runs.jsonl lacks recoveries, solver_status and
    collision_steps_during: they read as None."""
    import json
    from pathlib import Path

    from ccmpc.analysis.metrics import RunMetrics

    path = Path(__file__).resolve().parents[2] / "data/sweeps/delta-1000/runs.jsonl"
    record = json.loads(path.read_text().splitlines()[0])
    m = RunMetrics.from_dict(record["metrics"])
    assert m.recoveries is None and m.solver_status is None
    assert m.collision_steps_during is None and len(m.uavs) == 3
    for new, old in zip(m.to_dict()["uavs"], record["metrics"]["uavs"], strict=True):
        assert {k: new[k] for k in old} == old  # the old keys read back unchanged
        assert new["tracking_power_above_0p5hz_m2"] is None  # not in the record


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        ({"uavs": []}, "metrics.uavs: expected a non-empty list"),
        ({"collisions": -1}, "metrics.collisions: expected a count"),
        ({"collisions": 1.5}, "metrics.collisions: expected a count"),
        ({"min_separation_m": "far"}, "metrics.min_separation_m: expected a number"),
        ({"solve_time_ms": {"mean": 1.0, "p99": 2.0}}, "metrics.solve_time_ms.max: missing"),
        ({"solver_status": {"CONVERGED": "x"}}, "metrics.solver_status.CONVERGED"),
        ({"method": 3}, "metrics.method: expected a string"),
    ],
)
def test_run_metrics_names_the_bad_key(change, needle):
    from ccmpc.analysis.metrics import RunMetrics
    from ccmpc.errors import DataError

    with pytest.raises(DataError) as info:
        RunMetrics.from_dict({**METRICS_JSON, **change}, "metrics.")
    assert needle in str(info.value)
    bad_uav = {**METRICS_JSON, "uavs": [{**METRICS_JSON["uavs"][0], "rms_m": None}]}
    with pytest.raises(DataError, match=r"metrics\.uavs\[0\]\.rms_m: expected a number"):
        RunMetrics.from_dict(bad_uav, "metrics.")
    missing = {k: v for k, v in METRICS_JSON.items() if k != "fallbacks"}
    with pytest.raises(DataError, match=r"metrics\.fallbacks: missing"):
        RunMetrics.from_dict(missing, "metrics.")
