"""Per-obstacle tracking quality: its keys, missed detections and the adaptive tracker,
checked against the simulated truth (Monte Carlo) rather than against themselves."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ccmpc.errors import ConfigError
from ccmpc.estimation import AdaptiveObstacleFilter, ObstacleFilter
from ccmpc.onboard import obstacle_tracking, tracker_for
from ccmpc.scenarios import resolve_scenario
from ccmpc.scenarios.sections import ObstacleSpec
from ccmpc.sim.assembly import _tracked_obstacles

TS = 0.01


def _spec(**keys) -> ObstacleSpec:
    return ObstacleSpec(
        center=(0.0, 0.0, 0.0), velocity=(1.0, 0.0, 0.0), axes=(0.3, 0.3, 0.3), **keys
    )


@pytest.mark.parametrize(
    ("keys", "message"),
    [
        ({"detection_probability": 0.0}, "detection_probability: must lie in (0, 1], got 0"),
        ({"detection_probability": 1.5}, "detection_probability: must lie in (0, 1], got 1.5"),
        ({"measurement_std": -0.1}, "measurement_std: must be >= 0, got -0.1"),
        ({"tracker_acceleration_std": "fast"}, "tracker_acceleration_std: expected a number"),
        ({"tracker": "imm"}, "tracker: expected one of constant-velocity, adaptive"),
    ],
)
def test_bad_tracking_keys_are_refused_naming_the_key(keys, message):
    with pytest.raises(ConfigError) as error:
        _spec(**keys)
    assert message in str(error.value)


def test_unset_keys_fall_back_to_the_noise_table_and_set_ones_win():
    scenario = resolve_scenario("paper-dynamic-obstacles")
    noise = scenario.noise
    assert obstacle_tracking(scenario, 0) == (
        noise.obstacle_position_std,
        noise.obstacle_acceleration_std,
    )
    own = dataclasses.replace(
        scenario.obstacles[0], measurement_std=0.25, tracker_acceleration_std=2.0,
        tracker="adaptive",
    )  # fmt: skip
    changed = scenario.replace(obstacles=(own, scenario.obstacles[1]))
    assert obstacle_tracking(changed, 0) == (0.25, 2.0)
    tracker = tracker_for(changed, 0)
    assert type(tracker) is AdaptiveObstacleFilter
    assert tracker.measurement_std == 0.25 and tracker.accel_std == 2.0
    assert tracker.P[0, 0] == pytest.approx(0.25**2)
    assert type(tracker_for(changed, 1)) is ObstacleFilter


def test_detections_are_drawn_at_the_set_rate_from_their_own_stream():
    """About p_d of the steps are detections (binomial 4-sigma band), and the other
    random streams are untouched: the true paths and first readings are the same."""
    scenario = resolve_scenario("paper-dynamic-obstacles")
    first, second = scenario.obstacles
    missed = scenario.replace(
        obstacles=(first, dataclasses.replace(second, detection_probability=0.3))
    )
    t = np.arange(2000) * TS

    def tracked(s):
        streams = tuple(np.random.default_rng(seed) for seed in (1, 2, 3))
        return _tracked_obstacles(s, [o.ellipsoid() for o in s.obstacles], t, streams)

    plain, sparse = tracked(scenario), tracked(missed)
    assert plain[0].detected is None and plain[1].detected is None
    assert sparse[0].detected is None
    rate = sparse[1].detected.mean()
    assert abs(rate - 0.3) < 4 * np.sqrt(0.3 * 0.7 / t.size)
    for a, b in zip(plain, sparse, strict=True):
        assert np.array_equal(a.positions, b.positions)
        assert np.array_equal(a.tracker.x, b.tracker.x)


def _track(tracker, positions, rng, std, detected=None):
    """Run ``tracker`` over the true positions (K, 3); returns the position NEES per step."""
    nees = []
    for k, p in enumerate(positions):
        if k:
            tracker.predict(TS)
        if detected is None or detected[k]:
            tracker.correct(p + rng.normal(size=3) * std)
        e = tracker.x[:3] - p
        nees.append(e @ np.linalg.solve(tracker.P[:3, :3], e))
    return np.array(nees)


def _turning_path(steps: int = 600, speed: float = 3.0) -> np.ndarray:
    """3 m/s straight, a 90 degree turn over 0.6 s from step 200, then straight (m)."""
    heading = np.where(np.arange(steps) < 200, 0.0, np.minimum(np.arange(steps) - 200, 60) / 60)
    velocity = speed * np.stack(
        [np.cos(heading * np.pi / 2), np.sin(heading * np.pi / 2), np.zeros(steps)], axis=1
    )
    return np.cumsum(velocity * TS, axis=0)


def test_the_adaptive_tracker_stays_consistent_through_a_manoeuvre():
    """Over 20 noise seeds, the position error's NEES (mean 3 when the covariance is
    right) around a hard turn: the fixed-noise tracker is overconfident by more than an
    order of magnitude, the adaptive one stays within a factor of two."""
    path = _turning_path()
    window = slice(200, 400)
    fixed, adaptive = [], []
    for seed in range(20):
        P0 = np.diag([0.09**2] * 3 + [1.0] * 3)
        x0 = np.concatenate([path[0], np.zeros(3)])
        rng = np.random.default_rng(seed)
        fixed.append(_track(ObstacleFilter(x0, P0, 0.1, 0.09), path, rng, 0.09)[window])
        rng = np.random.default_rng(seed)
        adaptive.append(_track(AdaptiveObstacleFilter(x0, P0, 0.1, 0.09), path, rng, 0.09)[window])
    assert np.mean(fixed) > 30.0
    assert 1.5 < np.mean(adaptive) < 6.0


def test_the_adaptive_density_follows_an_obstacle_noisier_than_assumed():
    """An obstacle whose velocity is a random walk of density q = 1 m^2/s^3, tracked with
    a floor of 0.01: the adaptive density settles near the true 1 (within 20 %, mean of the
    last 10 s over 10 seeds); with a true density at the floor it stays within 50 % of it."""
    assert _settled_density(1.0) == pytest.approx(1.0, rel=0.2)
    assert _settled_density(0.01) == pytest.approx(0.01, rel=0.5)


def _settled_density(q_true: float, steps: int = 2000) -> float:
    found = []
    for seed in range(10):
        rng = np.random.default_rng(100 + seed)
        dv = rng.normal(size=(steps, 3)) * np.sqrt(q_true * TS)
        path = np.cumsum(np.cumsum(dv, axis=0) * TS, axis=0)
        tracker = AdaptiveObstacleFilter(np.zeros(6), np.eye(6) * 0.01, 0.1, 0.05)
        densities = []
        for k, p in enumerate(path):
            if k:
                tracker.predict(TS)
            tracker.correct(p + rng.normal(size=3) * 0.05)
            densities.append(tracker.current_accel_std() ** 2)
        found.append(np.mean(densities[1000:]))
    return float(np.mean(found))


def test_missed_detections_grow_the_covariance_until_the_next_one():
    tracker = ObstacleFilter(np.zeros(6), np.eye(6) * 0.01, 0.5, 0.05)
    for _ in range(50):
        tracker.predict(TS)
        tracker.correct(np.zeros(3))
    steady = tracker.P[0, 0]
    grown = []
    for _ in range(20):
        tracker.predict(TS)
        grown.append(tracker.P[0, 0])
    assert steady < grown[0] and np.all(np.diff(grown) > 0)
    tracker.correct(np.zeros(3))
    assert tracker.P[0, 0] < grown[-1]


@pytest.mark.parametrize(
    ("keys", "name"),
    [({"memory": 0.0}, "memory"), ({"window": -1.0}, "window"), ({"max_scale": 0.5}, "max_scale")],
)
def test_bad_adaptive_settings_are_refused(keys, name):
    with pytest.raises(ConfigError) as error:
        AdaptiveObstacleFilter(np.zeros(6), np.eye(6), 0.1, 0.1, **keys)
    assert error.value.field == name


def test_the_tracking_keys_at_their_defaults_leave_the_scenario_hash_alone():
    """A scenario written out with the per-obstacle keys at their defaults hashes as one
    without them (stores resume); a key set otherwise changes the hash."""
    from ccmpc.sweep.grid import scenario_hash

    scenario = resolve_scenario("paper-dynamic-obstacles")
    first, second = scenario.obstacles
    explicit = scenario.replace(
        obstacles=(
            dataclasses.replace(first, detection_probability=1.0, tracker="constant-velocity"),
            second,
        )
    )
    assert scenario_hash(explicit) == scenario_hash(scenario)
    seen = scenario.replace(obstacles=(dataclasses.replace(first, measurement_std=0.2), second))
    assert scenario_hash(seen) != scenario_hash(scenario)
