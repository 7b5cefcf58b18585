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
from ccmpc.avoidance.risk_relaxation import RiskRelaxation, feasible_kappa, kappa_to_delta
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


@pytest.mark.parametrize(("distance", "variance"), [(0.6, 0.01), (0.9, 0.04), (0.35, 0.002)])
def test_the_feasible_kappa_leaves_the_clearance_by_eq_9(distance, variance):
    """At the delta of the feasible kappa, eq. 9's g (NumPy) equals the clearance."""
    clearance = 0.05
    bodies = _body([distance, 0.0, 0.0], variance)
    kappa = feasible_kappa(np.zeros(3), bodies.positions, bodies.covariance_polys,
                           _own(variance), bodies.sizes, R, clearance)  # fmt: skip
    sigma = variance * np.eye(3)
    g = chance_constraint_uav(np.zeros(3), bodies.positions[0], sigma, sigma, R, R,
                              kappa_to_delta(kappa))  # fmt: skip
    assert g == pytest.approx(clearance, abs=1e-9)


def test_kappa_to_delta_inverts_erfinv():
    for delta in (1e-4, 0.003, 0.1, 0.3):
        assert kappa_to_delta(float(erfinv(1 - 2 * delta))) == pytest.approx(delta, rel=1e-9)


def test_relaxation_only_where_needed_and_never_past_the_ceiling():
    kappa = float(erfinv(1 - 2 * 0.003))
    relax = RiskRelaxation(kappa, 0.25, 0.05, R)
    own = _own(0.01)
    far = relax.kappa_for(np.zeros(3), own, _body([5.0, 0, 0], 0.01), recovering=False)
    assert far == kappa  # room enough: the configured delta, exactly
    near = relax.kappa_for(np.zeros(3), own, _body([0.5, 0, 0], 0.01), recovering=False)
    floor = float(erfinv(1 - 2 * 0.25))
    assert floor < near < kappa
    touching = relax.kappa_for(np.zeros(3), own, _body([0.21, 0, 0], 0.01), recovering=False)
    assert touching == pytest.approx(floor)  # out of reach: the ceiling, not beyond
    assert relax.kappa_for(np.zeros(3), own, _body([5.0, 0, 0], 0.01), recovering=True) == floor
    off = RiskRelaxation(kappa, 0.0, 0.05, R)
    assert off.kappa_for(np.zeros(3), own, _body([0.21, 0, 0], 0.01), recovering=True) == kappa


def test_an_obstacle_counts_with_its_smallest_semi_axis():
    """An elongated obstacle (largest semi-axis 0.8 m, smallest 0.2 m) 0.6 m away: its
    bounding ball would call for relaxation, its inscribed ball does not."""
    kappa = float(erfinv(1 - 2 * 0.003))
    body = _body([0.6, 0.0, 0.0], 1e-4, size=0.8)
    inner = RiskRelaxation(kappa, 0.25, 0.05, R, obstacle_inner_radii=[0.2])
    assert inner.kappa_for(np.zeros(3), _own(1e-4), body, recovering=False) == kappa
    bounding = RiskRelaxation(kappa, 0.25, 0.05, R)
    assert bounding.kappa_for(np.zeros(3), _own(1e-4), body, recovering=False) < kappa


@pytest.mark.parametrize("ceiling", [0.003, 0.001, 0.5])
def test_a_ceiling_not_above_delta_or_at_one_half_is_refused(ceiling):
    with pytest.raises(ConfigError) as error:
        AvoidanceSettings(delta=0.003, delta_ceiling=ceiling)
    assert error.value.field == "delta_ceiling"


def test_the_default_is_off():
    assert AvoidanceSettings().delta_ceiling == 0.0
    assert dataclasses.replace(AvoidanceSettings(), delta_ceiling=0.2).delta_ceiling == 0.2
    assert math.isclose(kappa_to_delta(0.0), 0.5)
