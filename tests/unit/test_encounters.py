"""Encounter statistics: clearances against the exact distance, encounter counting,
the oscillation measure against Parseval with known signals, calibration bins."""

from __future__ import annotations

import numpy as np
import pytest

from ccmpc.analysis.encounters import (
    calibration_counts,
    encounters,
    oscillation,
    pair_clearance,
)
from ccmpc.world.obstacles import Ellipsoid

pytestmark = pytest.mark.unit


def _arrays(K=400, n=2):
    t = 0.01 * np.arange(K)
    ob = Ellipsoid([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.3, 0.5, 0.4], [0.2, 0.1, 0.3])
    p = np.zeros((K, n, 3))
    p[:, 0, 0] = np.linspace(-2.0, 2.0, K)  # UAV 1 flies through the obstacle
    p[:, 1] = [0.0, 1.5, 0.0]
    return {
        "t": t,
        "p": p,
        "target": p.copy(),
        "u": np.zeros((K, n, 4)),
        "uav_radius": np.array([0.1, 0.1]),
        "obstacle_p": np.zeros((K, 1, 3)),
        "obstacle_axes": ob.axes[None, :],
        "obstacle_rotation": ob.rotation[None, :, :],
    }, ob


def test_pair_clearance_is_the_exact_distance_minus_the_radii():
    arrays, ob = _arrays()
    c = pair_clearance(arrays)
    assert c.shape == (400, 2, 2)
    for k in (0, 150, 399):
        assert c[k, 0, 0] == pytest.approx(ob.distance(arrays["p"][k, 0], 0.0) - 0.1, abs=1e-9)
        sep = np.linalg.norm(arrays["p"][k, 0] - arrays["p"][k, 1])
        assert c[k, 0, 1] == pytest.approx(sep - 0.2) and c[k, 1, 1] == pytest.approx(sep - 0.2)
    counted = encounters(c, distance=1.0)
    # UAV 1 flies through the obstacle: one encounter, with contact; the UAVs pass
    # each other 1.5 m apart (clearance 1.3 m): none; UAV 2's obstacle clearance
    near = c < 1.0
    rising = np.sum(
        np.diff(np.concatenate([np.zeros((1, 2, 2), bool), near]).astype(int), axis=0) == 1
    )
    assert counted["encounters"] == rising
    assert counted["encounters_with_collision"] == 1
    assert encounters(c, distance=2.0)["encounters"] == 4  # now the UAVs meet too


def test_oscillation_power_follows_parseval():
    arrays, _ = _arrays(K=2000)
    t = arrays["t"]
    arrays["p"][:, 0, 0] = arrays["target"][:, 0, 0] + 0.1 * np.sin(2 * np.pi * 2.0 * t)  # 2 Hz
    arrays["p"][:, 1, 0] = arrays["target"][:, 1, 0] + 0.1 * np.sin(2 * np.pi * 0.1 * t)
    arrays["u"][:, 0, 0] = np.linspace(0.0, 0.3, t.size)  # total variation 0.3 rad
    rows = oscillation(arrays)
    assert rows[0]["tracking_power_above_0p5hz_m2"] == pytest.approx(0.1**2 / 2, rel=0.02)
    assert rows[1]["tracking_power_above_0p5hz_m2"] < 1e-4
    assert rows[0]["input_total_variation_per_s"] == pytest.approx(0.3 / t[-1])


def test_calibration_counts_pool_by_predicted_probability():
    predicted = np.array([1e-9, 0.02, 0.02, 0.5, np.nan]).reshape(5, 1, 1)
    truth = np.array([False, True, False, True, False]).reshape(5, 1, 1)
    arrays = {
        "violation_probability": np.stack([predicted, predicted], axis=-1),
        "in_violating_halfspace": truth,
    }
    rows = {tuple(r["bin"]): r for r in calibration_counts(arrays)}
    assert rows[(0.0, 1e-6)]["samples"] == 1 and rows[(0.0, 1e-6)]["violations"] == 0
    assert rows[(0.01, 0.03)]["samples"] == 2 and rows[(0.01, 0.03)]["violations"] == 1
    assert rows[(0.01, 0.03)]["predicted_sum"] == pytest.approx(0.04)  # pools over runs
    assert rows[(0.01, 0.03)]["mean_predicted"] == pytest.approx(0.02)
    assert rows[(0.1, 0.3)]["predicted_sum"] == 0.0 and rows[(0.1, 0.3)]["mean_predicted"] is None
    assert rows[(0.3, 1.0)]["violations"] == 1
    assert sum(r["samples"] for r in rows.values()) == 4  # the NaN is left out


def _loop_encounters(clearance, distance):
    """Encounters counted step by step, pair by pair (the definition, written out)."""
    total = collided = 0
    K, n, B = clearance.shape
    for i in range(n):
        for b in range(B):
            k = 0
            while k < K:
                if clearance[k, i, b] >= distance:
                    k += 1
                    continue
                start = k
                while k < K and clearance[k, i, b] < distance:
                    k += 1
                total += 1
                collided += bool(np.any(clearance[start:k, i, b] <= 0.0))
    return {"encounters": total, "encounters_with_collision": collided}


def test_encounter_counts_are_the_step_by_step_definition():
    rng = np.random.default_rng(3)
    # a random walk of clearances crossing 1 m and 0 m many times, per pair
    clearance = 0.8 + np.cumsum(rng.normal(scale=0.2, size=(300, 3, 4)), axis=0)
    expected = _loop_encounters(clearance, 1.0)
    assert expected["encounters"] > 10 and expected["encounters_with_collision"] > 2
    assert encounters(clearance, 1.0) == expected


def test_run_encounters_and_contact_over_every_pair_from_the_positions():
    from ccmpc.analysis.encounters import has_contact, run_encounters

    arrays, _ = _arrays()
    c = pair_clearance(arrays)
    assert run_encounters(arrays) == encounters(c)
    assert run_encounters(arrays, 2.0) == encounters(c, 2.0)
    assert has_contact(arrays)  # UAV 1 flies through the obstacle
    arrays["p"][:, 0, 2] = 5.0  # now above it
    assert not has_contact(arrays)
