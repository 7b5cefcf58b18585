"""Deterministic MPC (eq. 17, distance form): a fixed safety distance d_safe.

Between UAVs g = ||d|| - d_safe; for an obstacle g = ||Omega_det (p - p_o)|| - 1
with the obstacle's semi-axes enlarged by d_safe, so that the constraint never
admits overlap with the true extent. The covariance is not used.
"""

from __future__ import annotations

import sympy as sp

from ccmpc.avoidance.registry import AvoidanceMethod
from ccmpc.avoidance.terms import norm, transform

ORDER = 10


class SafetyDistance:
    """Collision terms of eq. 17 in distance form (see the module docs)."""

    def obstacle(self, d, rotation, axes, radius, covariance, kappa, settings) -> sp.Expr:
        return norm(transform(rotation, axes, settings.d_safe) * d) - 1

    def neighbour(self, d, radius_sum, covariance, kappa, settings) -> sp.Expr:
        return norm(d) - sp.Float(settings.d_safe)


METHOD = AvoidanceMethod(
    name="deterministic",
    summary="deterministic MPC: a fixed safety distance d_safe (eq. 17, distance form)",
    collision=SafetyDistance(),
)
