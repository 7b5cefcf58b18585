"""The speed-aware chance constraint: the control-barrier form h + T dh/dt of eq. 10,
checked against finite differences of the distance term along the relative motion and
against eq. 10 evaluated by NumPy at the extrapolated position."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

from ccmpc.avoidance.chance import chance_constraint_obstacle
from ccmpc.avoidance.config import AvoidanceSettings
from ccmpc.avoidance.methods.ccmpc import ChanceConstraints
from ccmpc.avoidance.methods.ccmpc_speed_aware import SpeedAwareChanceConstraints
from ccmpc.avoidance.registry import get_method
from ccmpc.world.obstacles import Ellipsoid
from ccmpc.world.shapes import euler_to_world_to_body

pytestmark = pytest.mark.unit

AXES = (0.4, 0.2, 0.3)
EULER = (0.3, -0.2, 0.9)
RADIUS = 0.1
KAPPA = 1.9


def _numbers(expr: sp.Expr) -> float:
    return float(sp.N(expr))


def _term(d, w, sigma_at, lookahead):
    settings = AvoidanceSettings(method="ccmpc-speed-aware", speed_lookahead=lookahead)
    rotation = sp.Matrix(euler_to_world_to_body(EULER))
    return _numbers(
        SpeedAwareChanceConstraints().obstacle_in_motion(
            sp.Matrix(d), sp.Matrix(w), rotation, AXES, RADIUS,
            lambda s: sp.Matrix(sigma_at(s)), sp.Float(KAPPA), settings,
        )
    )  # fmt: skip


def _distance(d: np.ndarray) -> float:
    """h = ||Omega d|| - 1, the distance term of eq. 10 (units of the enlarged ellipsoid)."""
    omega = np.diag(1 / (np.array(AXES) + RADIUS)) @ euler_to_world_to_body(EULER)
    return float(np.linalg.norm(omega @ d) - 1.0)


RNG = np.random.default_rng(3)
CASES = [(RNG.normal(size=3) * 1.5, RNG.normal(size=3) * 3.0) for _ in range(5)]


@pytest.mark.parametrize(("d", "w"), CASES)
def test_without_uncertainty_the_term_is_h_plus_lookahead_times_dh_dt(d, w):
    """With no covariance, g = h + T dh/dt, dh/dt by central differences of h along the
    straight relative motion d + s w."""
    T, eps = 0.25, 1e-6
    dh = (_distance(d + eps * w) - _distance(d - eps * w)) / (2 * eps)
    g = _term(d, w, lambda s: np.zeros((3, 3)), T)
    assert g == pytest.approx(_distance(d) + T * dh, abs=1e-6)


@pytest.mark.parametrize(("d", "w"), CASES)
def test_the_margin_is_eq_10s_with_the_covariance_predicted_ahead(d, w):
    """g - (its value without covariance) is minus eq. 10's chance margin with the
    covariance at tau + T and the normal at the stage, as NumPy computes eq. 10."""
    T = 0.25
    sigma_at = lambda s: np.diag([0.01, 0.02, 0.015]) * (1 + 4 * s)  # noqa: E731
    g = _term(d, w, sigma_at, T)
    bare = _term(d, w, lambda s: np.zeros((3, 3)), T)
    obstacle = Ellipsoid(np.zeros(3), np.zeros(3), np.array(AXES), np.array(EULER))
    # eq. 10 at the stage position: its margin = distance term - g
    eq10 = chance_constraint_obstacle(d, sigma_at(T), obstacle, np.zeros((3, 3)), 0.0,
                                      RADIUS, 0.5 * (1 - math.erf(KAPPA)))  # fmt: skip
    margin = _distance(d) - eq10
    assert bare - g == pytest.approx(margin, rel=1e-6)


def test_a_closing_obstacle_tightens_and_an_opening_one_relaxes():
    d = np.array([1.5, 0.0, 0.0])
    static = _term(d, np.zeros(3), lambda s: np.zeros((3, 3)), 0.25)
    closing = _term(d, np.array([-4.0, 0.0, 0.0]), lambda s: np.zeros((3, 3)), 0.25)
    opening = _term(d, np.array([4.0, 0.0, 0.0]), lambda s: np.zeros((3, 3)), 0.25)
    assert closing < static < opening
    # at rest the term is eq. 10's: the method differs from CCMPC only in motion
    plain = ChanceConstraints().obstacle(
        sp.Matrix(d), sp.Matrix(euler_to_world_to_body(EULER)), AXES, RADIUS,
        sp.zeros(3, 3), sp.Float(KAPPA), AvoidanceSettings(),
    )  # fmt: skip
    assert static == pytest.approx(_numbers(plain), abs=1e-9)


def test_the_method_brings_the_adaptive_tracker():
    method = get_method("ccmpc-speed-aware")
    assert method.obstacle_tracker == "adaptive" and method.uses_covariance
    assert get_method("ccmpc").obstacle_tracker is None
