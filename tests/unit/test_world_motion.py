"""Obstacle motion models: constant velocity, white-noise acceleration (Monte Carlo
against the tracker's own covariance), manoeuvring (Poisson turns)."""

from __future__ import annotations

import numpy as np
import pytest

from ccmpc.errors import InvalidArgumentError
from ccmpc.estimation.covariance import cv_position_covariance_poly, poly_covariance
from ccmpc.estimation.obstacle_tracker import ObstacleFilter
from ccmpc.world import ConstantVelocity, Manoeuvring, WhiteNoiseAcceleration, make_motion

pytestmark = pytest.mark.unit

C0, V0 = np.array([1.0, -2.0, 0.5]), np.array([0.3, 0.1, -0.05])


def test_constant_velocity_is_the_line_and_draws_nothing():
    rng = np.random.default_rng(0)
    before = rng.bit_generator.state
    t = np.linspace(0.0, 3.0, 7)
    np.testing.assert_allclose(ConstantVelocity(C0, V0).positions(t, rng), C0 + t[:, None] * V0)
    assert rng.bit_generator.state == before


def test_white_noise_without_noise_is_constant_velocity_and_draws_a_fixed_size():
    t = np.array([0.0, 0.4, 0.4, 1.7])
    rng, twin = np.random.default_rng(3), np.random.default_rng(3)
    out = WhiteNoiseAcceleration(C0, V0, 0.0).positions(t, rng)
    np.testing.assert_allclose(out, C0 + t[:, None] * V0, atol=1e-12)
    twin.normal(size=(t.size, 3, 2))
    assert rng.bit_generator.state == twin.bit_generator.state


def test_white_noise_covariance_is_the_trackers_monte_carlo():
    """Sample covariance of seeded paths against cv_position_covariance_poly (exact
    for the tracker's model), at uneven instants (an Euler discretisation fails)."""
    std, n = 0.4, 4000
    t = np.array([0.0, 0.3, 1.0, 2.5])
    motion = WhiteNoiseAcceleration(C0, V0, std)
    rng = np.random.default_rng(12345)
    paths = np.array([motion.positions(t, rng) for _ in range(n)])  # (n, K, 3)
    poly = cv_position_covariance_poly(np.zeros((6, 6)), std)  # known start: P = 0
    for k in range(1, t.size):
        expected = poly_covariance(poly, t[k])
        sample = np.cov(paths[:, k, :].T)
        scale = expected[0, 0]
        # relative error of a sample variance: sqrt(2/n) = 2.2 %; allow 5 sigma
        np.testing.assert_allclose(np.diag(sample), np.diag(expected), rtol=5 * np.sqrt(2 / n))
        off = sample[~np.eye(3, dtype=bool)]
        assert np.all(np.abs(off) < 5 * scale / np.sqrt(n))
        mean_error = paths[:, k, :].mean(axis=0) - (C0 + t[k] * V0)
        assert np.all(np.abs(mean_error) < 5 * np.sqrt(scale / n))


def test_white_noise_matches_the_trackers_prediction_step():
    """One tracker prediction from an exactly known state gives the same covariance
    (position, velocity and their cross term) as the samples."""
    std, dt, n = 0.5, 0.7, 6000
    motion = WhiteNoiseAcceleration(np.zeros(3), np.zeros(3), std)
    rng = np.random.default_rng(7)
    # the velocity at dt from a second-order difference over a tiny extra step
    t = np.array([dt, dt + 1e-6])
    samples = np.array([motion.positions(t, rng) for _ in range(n)])
    p = samples[:, 0, 0]
    v = (samples[:, 1, 0] - samples[:, 0, 0]) / 1e-6
    tracker = ObstacleFilter(np.zeros(6), np.zeros((6, 6)), std, 0.1)
    tracker.predict(dt)
    sample = np.cov(np.vstack([p, v]))
    expected = tracker.P[np.ix_([0, 3], [0, 3])]
    np.testing.assert_allclose(sample, expected, rtol=5 * np.sqrt(2 / n))


def test_manoeuvring_without_events_is_constant_velocity():
    t = np.linspace(0.0, 5.0, 11)
    out = Manoeuvring(C0, V0, rate=0.0, turn_std=0.5).positions(t, np.random.default_rng(1))
    np.testing.assert_allclose(out, C0 + t[:, None] * V0)


def test_manoeuvring_turns_keep_speed_and_come_at_the_poisson_rate():
    rate, turn, end = 0.8, 0.6, 20.0
    motion = Manoeuvring(C0, np.array([0.5, 0.0, 0.1]), rate=rate, turn_std=turn)
    counts, turns = [], []
    rng = np.random.default_rng(2024)
    for _ in range(400):
        events, velocities = motion.manoeuvres(end, rng)
        counts.append(events.size)
        speeds = np.hypot(velocities[:, 0], velocities[:, 1])
        np.testing.assert_allclose(speeds, 0.5)  # no speed change asked for
        np.testing.assert_allclose(velocities[:, 2], 0.1)  # vertical kept
        heading = np.unwrap(np.arctan2(velocities[:, 1], velocities[:, 0]))
        turns.extend(np.diff(heading))
    counts = np.array(counts)
    # Poisson: mean and variance rate * end = 16; 400 runs: se of the mean 0.2
    assert abs(counts.mean() - rate * end) < 5 * np.sqrt(rate * end / counts.size)
    assert abs(counts.var() / (rate * end) - 1) < 0.25
    assert abs(np.std(turns) / turn - 1) < 0.05


def test_manoeuvring_path_is_continuous_and_piecewise_straight():
    motion = Manoeuvring(C0, V0, rate=2.0, turn_std=1.0, speed_std=0.2)
    t = np.arange(0.0, 10.0, 0.01)
    out = motion.positions(t, np.random.default_rng(5))
    events, velocities = motion.manoeuvres(10.0, np.random.default_rng(5))
    assert events.size > 5
    steps = np.linalg.norm(np.diff(out, axis=0), axis=1)
    assert steps.max() <= 0.01 * np.linalg.norm(velocities, axis=1).max() + 1e-12
    # between the first two events the finite-difference velocity is the drawn one
    inside = (t > events[0] + 0.02) & (t < events[1] - 0.02)
    if inside.sum() > 2:
        fd = np.diff(out[inside], axis=0) / 0.01
        np.testing.assert_allclose(fd, np.broadcast_to(velocities[1], fd.shape), atol=1e-9)
    assert np.all(np.hypot(velocities[:, 0], velocities[:, 1]) >= 0)


def test_motion_registry_and_validation():
    assert isinstance(make_motion("white-noise", C0, V0, acceleration_std=0.1),
                      WhiteNoiseAcceleration)  # fmt: skip
    with pytest.raises(InvalidArgumentError, match="unknown motion"):
        make_motion("teleport", C0, V0)
    with pytest.raises(InvalidArgumentError, match="acceleration_std"):
        WhiteNoiseAcceleration(C0, V0, -1.0)
    with pytest.raises(InvalidArgumentError, match="turn_std"):
        Manoeuvring(C0, V0, rate=1.0, turn_std=float("nan"))
