"""Obstacle geometry against brute-force sampling; the chance-constraint bound against
Monte Carlo sampling."""

from __future__ import annotations

import numpy as np
import pytest

from ccmpc.avoidance.chance import chance_constraint_obstacle, chance_margin
from ccmpc.errors import InvalidArgumentError
from ccmpc.world.obstacles import Ellipsoid, euler_to_world_to_body, spheres_collide

pytestmark = pytest.mark.unit


def random_ellipsoid(rng):
    return Ellipsoid(
        center=rng.normal(size=3),
        velocity=rng.normal(size=3) * 0.3,
        axes=rng.uniform(0.2, 0.9, size=3),
        euler=rng.uniform(-np.pi, np.pi, size=3),
    )


def surface_points(ell: Ellipsoid, t: float, n: int = 400_000, rng=None):
    rng = rng or np.random.default_rng(0)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    body = d * ell.axes
    return body @ ell.rotation + ell.position(t)  # rows: world points (R^T applied)


def test_rotation_is_orthonormal_and_matches_yaw():
    R = euler_to_world_to_body([0.3, -0.4, 1.1])
    assert np.allclose(R @ R.T, np.eye(3))
    Rz = euler_to_world_to_body([0.0, 0.0, np.pi / 2])
    assert np.allclose(Rz @ np.array([0.0, 1.0, 0.0]), [1.0, 0.0, 0.0])


def test_distance_matches_brute_force_surface_sampling():
    rng = np.random.default_rng(1)
    for _ in range(6):
        ell = random_ellipsoid(rng)
        t = rng.uniform(0, 3)
        pts = surface_points(ell, t, rng=rng)
        for _ in range(4):
            q = ell.position(t) + rng.normal(size=3) * 1.5
            exact = ell.distance(q, t)
            brute = np.linalg.norm(pts - q, axis=1).min()
            inside = np.sum((ell.rotation @ (q - ell.position(t)) / ell.axes) ** 2) <= 1
            if inside:
                assert exact == 0.0
            else:
                assert exact <= brute + 1e-9
                assert brute - exact < 5e-3


def test_paper_test_is_conservative_and_exact_test_agrees_with_sampling():
    rng = np.random.default_rng(2)
    radius = 0.1
    hits = misses = 0
    for _ in range(8):
        ell = random_ellipsoid(rng)
        pts = surface_points(ell, 0.0, n=100_000, rng=rng)
        for _ in range(25):
            q = ell.position(0.0) + rng.normal(size=3)
            brute_collides = np.linalg.norm(pts - q, axis=1).min() <= radius
            solid_inside = ell.distance(q, 0.0) == 0.0
            if abs(ell.distance(q, 0.0) - radius) < 5e-3:
                continue  # too close to the boundary for the sampled surface
            exact = ell.collides(q, 0.0, radius)
            assert exact == (brute_collides or solid_inside)
            if exact:
                assert ell.enlarged_contains(q, 0.0, radius)
                hits += 1
            else:
                misses += 1
    assert hits > 10 and misses > 10


def test_sphere_collision_matches_sampling():
    rng = np.random.default_rng(3)
    ball = rng.normal(size=(200_000, 3))
    ball = ball / np.linalg.norm(ball, axis=1, keepdims=True) * rng.random((200_000, 1)) ** (1 / 3)
    for _ in range(40):
        pi, pj = rng.normal(size=3) * 0.2, rng.normal(size=3) * 0.2
        ri, rj = rng.uniform(0.05, 0.2, size=2)
        gap = np.linalg.norm(pi - pj) - ri - rj
        if abs(gap) < 5e-3:
            continue
        sampled = np.any(np.linalg.norm(pi + ri * ball - pj, axis=1) <= rj)
        assert spheres_collide(pi, pj, ri, rj) == sampled


def test_bad_obstacle_values_raise():
    with pytest.raises(InvalidArgumentError, match="axes must be positive"):
        Ellipsoid(np.zeros(3), np.zeros(3), [0.1, -0.2, 0.3])
    with pytest.raises(InvalidArgumentError, match="center must be 3 finite numbers"):
        Ellipsoid([0.0, np.nan, 0.0], np.zeros(3), [0.1, 0.2, 0.3])
    with pytest.raises(InvalidArgumentError, match="delta"):
        chance_margin(np.ones(3), np.eye(3), 0.7)


@pytest.mark.parametrize("delta", [0.003, 0.03])
def test_chance_bound_holds_by_sampling(delta):
    """Where g >= 0 (here g = 0, the worst case), the sampled collision probability is
    <= delta; the half-space probability equals delta and the exact one is below."""
    rng = np.random.default_rng(int(delta * 1e4))
    n = 400_000
    radius = 0.1
    for _ in range(6):
        ell = Ellipsoid(
            rng.normal(size=3), np.zeros(3), rng.uniform(0.2, 0.8, 3), rng.uniform(-np.pi, np.pi, 3)
        )
        L = rng.normal(size=(3, 3)) * rng.uniform(0.02, 0.08)
        sigma_i = L @ L.T + 1e-4 * np.eye(3)
        sigma_o = np.diag(rng.uniform(0.0, 0.05, 3) ** 2)
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        # place the mean along `direction` so that g = 0 (bisection on the distance)
        lo, hi = 0.0, 10.0
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            p = ell.position(0.0) + mid * direction
            g = chance_constraint_obstacle(p, sigma_i, ell, sigma_o, 0.0, radius, delta)
            lo, hi = (mid, hi) if g < 0 else (lo, mid)
        p_hat = ell.position(0.0) + hi * direction
        assert chance_constraint_obstacle(p_hat, sigma_i, ell, sigma_o, 0.0, radius, delta) >= 0
        samples = rng.multivariate_normal(p_hat, sigma_i + sigma_o, size=n)
        omega = ell.transform(radius)
        mapped = (samples - ell.position(0.0)) @ omega.T
        inside = np.mean(np.linalg.norm(mapped, axis=1) <= 1.0)
        pt = omega @ (p_hat - ell.position(0.0))
        a = pt / np.linalg.norm(pt)
        half_space = np.mean(mapped @ a <= 1.0)
        tol = 4 * np.sqrt(delta / n)
        assert inside <= delta + tol
        assert abs(half_space - delta) <= tol
        assert inside <= half_space + 1e-12
