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
    assert compute_metrics(a)["collision_steps_during"] is None  # older files
