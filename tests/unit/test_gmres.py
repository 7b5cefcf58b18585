"""The GMRES kernels against numpy.linalg.solve."""

from __future__ import annotations

import numpy as np
import pytest

from ccmpc.ocp.gmres import gmres_dense

pytestmark = pytest.mark.unit


@pytest.mark.parametrize("n", [1, 4, 25, 80])
def test_full_gmres_matches_numpy_solve(n):
    rng = np.random.default_rng(n)
    A = rng.normal(size=(n, n)) / np.sqrt(n) + 2.0 * np.eye(n)  # well conditioned
    b = rng.normal(size=n)
    x0 = rng.normal(size=n)
    x, residual, iterations = gmres_dense(A, b, x0, n, 1e-13)
    expected = np.linalg.solve(A, b)
    assert np.allclose(x, expected, rtol=1e-9, atol=1e-10)
    assert residual <= 1e-12 * np.linalg.norm(b) * 10
    assert iterations <= n


def test_truncated_gmres_residual_estimate_is_exact_and_decreasing():
    rng = np.random.default_rng(7)
    n = 60
    A = rng.normal(size=(n, n)) / np.sqrt(n) + 1.5 * np.eye(n)
    b = rng.normal(size=n)
    previous = np.inf
    for k in (1, 2, 4, 8, 16):
        x, residual, _ = gmres_dense(A, b, np.zeros(n), k, 0.0)
        true_residual = np.linalg.norm(b - A @ x)
        assert residual == pytest.approx(true_residual, rel=1e-8)
        assert true_residual < previous
        previous = true_residual


def test_initial_guess_that_solves_returns_immediately():
    A = np.diag([1.0, 2.0, 3.0])
    b = np.array([1.0, 2.0, 3.0])
    x, residual, iterations = gmres_dense(A, b, np.ones(3), 3, 1e-12)
    assert iterations == 0 and residual == 0.0
    assert np.array_equal(x, np.ones(3))


@pytest.mark.parametrize("n", [0, 1, 3, 4, 5, 17, 300])
def test_blocked_and_sequential_dot_match_exact_sum(n):
    import math

    from ccmpc.ocp.gmres import dot

    rng = np.random.default_rng(n + 1)
    a, b = rng.normal(size=n), rng.normal(size=n)
    exact = math.fsum(a * b)  # products are exact enough here; fsum adds them exactly
    scale = float(np.abs(a * b).sum()) + 1e-300
    for blocked in (False, True):
        assert abs(dot(a, b, blocked) - exact) <= 4 * n * np.finfo(float).eps * scale
    # blocked is a fixed order: four partial sums, then (s0 + s1) + (s2 + s3)
    m = n - n % 4
    parts = [0.0, 0.0, 0.0, 0.0]
    for i in range(m):
        parts[i % 4] += a[i] * b[i]
    for i in range(m, n):
        parts[0] += a[i] * b[i]
    assert dot(a, b, True) == (parts[0] + parts[1]) + (parts[2] + parts[3])


@pytest.mark.parametrize("n", [5, 40, 123])
def test_blocked_gmres_matches_numpy_solve(n):
    rng = np.random.default_rng(n)
    A = rng.normal(size=(n, n)) / np.sqrt(n) + 2.0 * np.eye(n)
    b = rng.normal(size=n)
    x, _, _ = gmres_dense(A, b, np.zeros(n), n, 1e-13, True)
    np.testing.assert_allclose(x, np.linalg.solve(A, b), rtol=1e-9, atol=1e-10)
