"""CCMPC: the paper's linearised chance constraints (eqs. 9-10) in the shared MPC.

g = a^T p~ - b - erfinv(1 - 2 delta) sqrt(2 a^T Sigma~ a), with the normal
a = p~ / ||p~|| evaluated at the predicted positions inside the optimisation
(not frozen before it): for an obstacle in the space where its enlarged
ellipsoid is the unit ball (b = 1), for another UAV in metres (b = r_i + r_j).
"""

from __future__ import annotations

import sympy as sp

from ccmpc.avoidance.registry import AvoidanceMethod
from ccmpc.avoidance.terms import SQRT_FLOOR, constant, norm, transform

ORDER = 0


class ChanceConstraints:
    """Collision terms of eqs. 9-10 (see the module docs)."""

    def obstacle(self, d, rotation, axes, radius, covariance, kappa, settings) -> sp.Expr:
        omega = transform(rotation, axes, radius)
        pt = omega * d
        n = norm(pt)
        # pt^T (Omega Sigma Omega^T) pt written as y^T Sigma y with y = Omega^T pt: the
        # same number, but the generated code forms y (nine products) instead of
        # expanding every entry of Omega Sigma Omega^T into the covariance's entries
        y = omega.T * pt
        return n - 1 - kappa * sp.sqrt(2 * (y.T * covariance * y)[0] + SQRT_FLOOR) / n

    def neighbour(self, d, radius_sum, covariance, kappa, settings) -> sp.Expr:
        n = norm(d)
        return (
            n
            - constant(radius_sum)
            - kappa * sp.sqrt(2 * (d.T * covariance * d)[0] + SQRT_FLOOR) / n
        )


METHOD = AvoidanceMethod(
    name="ccmpc",
    summary="chance-constrained MPC: margins from the predicted covariances (eqs. 9-10)",
    collision=ChanceConstraints(),
    uses_covariance=True,
    chance_margin=True,
)
