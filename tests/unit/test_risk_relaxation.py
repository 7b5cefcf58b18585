"""The risk relaxation against eq. 9 evaluated by NumPy: the relaxed delta leaves exactly
the clearance asked for, never exceeds its ceiling, and is off unless asked for."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.special import erfinv

from ccmpc.avoidance.chance import chance_constraint_uav
from ccmpc.avoidance.config import AvoidanceSettings
from ccmpc.avoidance.risk_relaxation import RiskRelaxation, feasible_kappas, kappa_to_delta
from ccmpc.errors import ConfigError
from ccmpc.estimation.predictor import StackedPredictions

pytestmark = pytest.mark.unit

R = 0.1  # both UAVs' radii (m)


def _body(position, variance: float, size: float = R) -> StackedPredictions:
    poly = np.zeros((1, 4, 6))
    poly[0, 0, :3] = variance  # isotropic, constant over the horizon
    return StackedPredictions(
        np.array([position], dtype=float), np.zeros((1, 3)), poly, np.array([size])
    )


def _own(variance: float) -> np.ndarray:
    own = np.zeros((4, 6))
    own[0, :3] = variance
    return own


def _kappas(distance: float, variance: float, clearance: float = 0.05) -> float:
    bodies = _body([distance, 0.0, 0.0], variance)
    return float(feasible_kappas(np.zeros(3), bodies.positions, bodies.covariance_polys,
                                 _own(variance), bodies.sizes, R, clearance)[0])  # fmt: skip


@pytest.mark.parametrize(("distance", "variance"), [(0.6, 0.01), (0.9, 0.04), (0.35, 0.002)])
def test_the_feasible_kappa_leaves_the_clearance_by_eq_9(distance, variance):
    """At the delta of the feasible kappa, eq. 9's g (NumPy) equals the clearance."""
    kappa = _kappas(distance, variance)
    sigma = variance * np.eye(3)
    g = chance_constraint_uav(np.zeros(3), np.array([distance, 0.0, 0.0]), sigma, sigma, R, R,
                              kappa_to_delta(kappa))  # fmt: skip
    assert g == pytest.approx(0.05, abs=1e-9)


def test_kappa_to_delta_inverts_erfinv():
    for delta in (1e-4, 0.003, 0.1, 0.3):
        assert kappa_to_delta(float(erfinv(1 - 2 * delta))) == pytest.approx(delta, rel=1e-9)


def _margin(bodies: StackedPredictions, own: np.ndarray, kappa: float, tau: float) -> float:
    """kappa sqrt(2 n^T (own + body) n) at tau along x, from the cubics (eq. 9's margin)."""
    total = sum((bodies.covariance_polys[0, k, 0] + own[k, 0]) * tau**k for k in range(4))
    return kappa * np.sqrt(2 * total)


def test_a_relaxed_body_gets_its_own_kappa_through_its_covariance():
    """Two bodies, one too close: its packed covariance makes eq. 9's margin that of its
    own kappa at every stage (the sum scaled by (kappa_j / kappa)^2), the far one's is
    untouched, and the delta in force is the close body's."""
    delta = 0.003
    kappa = float(erfinv(1 - 2 * delta))
    own = _own(0.01)
    own[2, :3] = 0.05  # a covariance that grows over the horizon
    close, far = _body([0.5, 0, 0], 0.01), _body([0.0, 5.0, 0], 0.01)
    both = StackedPredictions(
        np.vstack([close.positions, far.positions]), np.zeros((2, 3)),
        np.vstack([close.covariance_polys, far.covariance_polys]), np.array([R, R]),
    )  # fmt: skip
    relax = RiskRelaxation(delta, 0.25, 0.05, R)
    packed, delta_in_force = relax.relaxed(np.zeros(3), own, both, recovering=False)
    need = _kappas(0.5, 0.01)
    assert float(erfinv(1 - 2 * 0.25)) < need < kappa
    assert delta_in_force == pytest.approx(kappa_to_delta(need))
    one = StackedPredictions(packed.positions[:1], packed.velocities[:1],
                             packed.covariance_polys[:1], packed.sizes[:1])  # fmt: skip
    for tau in (0.0, 0.4, 1.0):
        assert _margin(one, own, kappa, tau) == pytest.approx(_margin(close, own, need, tau))
    assert np.array_equal(packed.covariance_polys[1], far.covariance_polys[0])
    assert np.array_equal(both.covariance_polys[0], close.covariance_polys[0])  # not in place


def test_no_relaxation_where_there_is_room_or_when_off():
    own = _own(0.01)
    far = _body([5.0, 0, 0], 0.01)
    relax = RiskRelaxation(0.003, 0.25, 0.05, R)
    packed, delta = relax.relaxed(np.zeros(3), own, far, recovering=False)
    assert packed is far and delta == 0.003
    off = RiskRelaxation(0.003, 0.0, 0.05, R)
    touching = _body([0.21, 0, 0], 0.01)
    packed, delta = off.relaxed(np.zeros(3), own, touching, recovering=True)
    assert packed is touching and delta == 0.003


def test_never_past_the_ceiling_and_recoveries_at_it():
    own = _own(0.01)
    relax = RiskRelaxation(0.003, 0.25, 0.05, R)
    _, touching = relax.relaxed(np.zeros(3), own, _body([0.21, 0, 0], 0.01), recovering=False)
    assert touching == pytest.approx(0.25)
    _, recovering = relax.relaxed(np.zeros(3), own, _body([5.0, 0, 0], 0.01), recovering=True)
    assert recovering == pytest.approx(0.25)


def test_obstacles_are_never_relaxed():
    """An obstacle and a neighbour, both too close: only the neighbour's margin shrinks,
    also while recovering."""
    own = _own(0.01)
    close = _body([0.5, 0, 0], 0.01)
    two = StackedPredictions(
        np.vstack([close.positions, -close.positions]), np.zeros((2, 3)),
        np.vstack([close.covariance_polys] * 2), np.array([R, R]),
    )  # fmt: skip
    relax = RiskRelaxation(0.003, 0.25, 0.05, R, obstacles=1)
    for recovering in (False, True):
        packed, delta = relax.relaxed(np.zeros(3), own, two, recovering=recovering)
        assert np.array_equal(packed.covariance_polys[0], two.covariance_polys[0])
        assert not np.array_equal(packed.covariance_polys[1], two.covariance_polys[1])
        assert delta > 0.003
    only_obstacle = RiskRelaxation(0.003, 0.25, 0.05, R, obstacles=1)
    assert only_obstacle.relaxed(np.zeros(3), own, close, recovering=True) == (close, 0.003)


@pytest.mark.parametrize("ceiling", [0.003, 0.001, 0.5])
def test_a_ceiling_not_above_delta_or_at_one_half_is_refused(ceiling):
    with pytest.raises(ConfigError) as error:
        AvoidanceSettings(delta=0.003, delta_ceiling=ceiling)
    assert error.value.field == "delta_ceiling"


def test_the_default_is_off():
    assert AvoidanceSettings().delta_ceiling == 0.0
    assert dataclasses.replace(AvoidanceSettings(), delta_ceiling=0.2).delta_ceiling == 0.2
    assert math.isclose(kappa_to_delta(0.0), 0.5)
