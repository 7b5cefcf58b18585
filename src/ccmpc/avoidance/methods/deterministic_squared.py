"""Deterministic MPC with eq. 17 taken literally: squared distances.

Between UAVs g = ||d||^2 - d_safe^2 (m^2); for an obstacle
g = ||Omega_det (p - p_o)||^2 - 1 with the semi-axes enlarged by d_safe. The
zero set is the distance form's (``deterministic``), but the barrier 1/g^2 and
its gradient scale differently away from it, which is what this baseline shows.
"""

from __future__ import annotations

import sympy as sp

from ccmpc.avoidance.registry import AvoidanceMethod
from ccmpc.avoidance.terms import transform

ORDER = 11


class SquaredSafetyDistance:
    """Collision terms of eq. 17 on squared distances (see the module docs)."""

    def obstacle(self, d, rotation, axes, radius, covariance, kappa, settings) -> sp.Expr:
        pt = transform(rotation, axes, settings.d_safe) * d
        return (pt.T * pt)[0] - 1

    def neighbour(self, d, radius_sum, covariance, kappa, settings) -> sp.Expr:
        return (d.T * d)[0] - sp.Float(settings.d_safe) ** 2


METHOD = AvoidanceMethod(
    name="deterministic-squared",
    summary="deterministic MPC, eq. 17 literally: squared distances against d_safe^2",
    collision=SquaredSafetyDistance(),
)
