"""Per-step encounter records: the violation probability against Monte Carlo
sampling, g against the chance-constraint functions, the body order."""

from __future__ import annotations

import numpy as np
import pytest

from ccmpc.avoidance.chance import chance_constraint_obstacle, chance_constraint_uav
from ccmpc.estimation.predictor import BodyPrediction, Estimate
from ccmpc.sim.records import EncounterRecorder, _halfspace
from ccmpc.world.obstacles import Ellipsoid

pytestmark = pytest.mark.unit

OBSTACLE = Ellipsoid([0.0, 0.0, 0.0], [0.2, 0.0, 0.0], [0.3, 0.5, 0.4], [0.3, 0.1, 0.6])


def test_violation_probability_matches_sampling():
    rng = np.random.default_rng(4)
    omega = OBSTACLE.transform(0.1)
    mean = np.array([0.45, 0.2, -0.1])
    A = rng.normal(size=(3, 3)) * 0.05
    cov = A @ A.T + 1e-3 * np.eye(3)
    _, p, normal = _halfspace(omega, mean, cov, 1.0, 2.0)
    samples = rng.multivariate_normal(mean, cov, size=400_000)
    frequency = np.mean(samples @ normal <= 1.0)  # the world-frame half-space
    se = np.sqrt(p * (1 - p) / samples.shape[0])
    assert 0.01 < p < 0.99 and abs(frequency - p) < 4 * se


def test_records_match_the_chance_constraints_and_keep_the_body_order():
    delta = 0.01
    kappa = 1.6449763571331868  # erfinv(1 - 2 * 0.01)
    radii = [0.1, 0.15, 0.2]
    rec = EncounterRecorder(2, 3, [OBSTACLE.transform], radii, kappa, 1.0)
    own = np.zeros((4, 6))
    own[0, :3] = [0.01, 0.02, 0.015]
    body_cov = np.zeros((4, 6))
    body_cov[0, :3] = 0.005
    p_uav = [np.array([0.9, 0.1, 0.0]), np.array([1.6, 0.4, 0.2]), np.array([0.2, 1.5, 0.0])]
    i = 1  # UAV 2: bodies are the obstacle, then UAV 1 and UAV 3
    bodies = [BodyPrediction(OBSTACLE.center, OBSTACLE.velocity, body_cov)]
    bodies += [BodyPrediction(p_uav[j], np.zeros(3), body_cov) for j in (0, 2)]
    rec.record(0, i, Estimate(np.zeros(11), own), p_uav[i], bodies, p_uav[i])
    sigma_own, sigma_body = np.diag(own[0, :3]), np.diag(body_cov[0, :3])
    g_obstacle = chance_constraint_obstacle(
        p_uav[i], sigma_own, OBSTACLE, sigma_body, 0.0, radii[i], delta
    )
    dense = rec.dense()
    assert dense["chance_g"][0, i, 0] == pytest.approx(g_obstacle, rel=1e-9)
    for b, j in ((1, 0), (2, 2)):  # radii of UAV 1 and UAV 3 in that order
        g = chance_constraint_uav(
            p_uav[i], p_uav[j], sigma_own, sigma_body, radii[i], radii[j], delta
        )
        assert dense["chance_g"][0, i, b] == pytest.approx(g, rel=1e-9)
    # the truth: a UAV far outside every half-space is in none; one moved onto the
    # obstacle's centre is in the obstacle's
    rec.truth(0, np.array(p_uav), np.array([OBSTACLE.center]))
    assert not rec.dense()["in_violating_halfspace"][0, i].any()
    moved = [p.copy() for p in p_uav]
    moved[i] = OBSTACLE.center.copy()
    rec.truth(0, np.array(moved), np.array([OBSTACLE.center]))
    assert rec.dense()["in_violating_halfspace"][0, i, 0]
