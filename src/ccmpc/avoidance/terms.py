"""The collision terms an MPC avoidance method supplies to the formation OCP.

Each MPC method (a module in :mod:`ccmpc.avoidance.methods`) gives a
:class:`CollisionTerms`: the constraint value g (>= 0: safe, the barrier's
argument) of one obstacle and of one other UAV, as SymPy expressions of the
stage's relative position. The builder hands every method the same inputs,
the covariance included, so that methods differ only in what they do with them.

A method whose obstacle term also reads the relative motion defines, besides,
``obstacle_in_motion(d, w, rotation, axes, radius, covariance_at, kappa, settings)``
(:class:`MotionAwareTerms`); the builder then calls it instead of ``obstacle``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import sympy as sp

from ccmpc.avoidance.config import AvoidanceSettings

__all__ = ["SQRT_FLOOR", "CollisionTerms", "MotionAwareTerms", "constant", "norm", "transform"]

#: added under the square root of a chance margin so that a zero covariance (a body
#: known exactly) keeps the term differentiable; 1e-12 m^2 changes no margin visibly
SQRT_FLOOR = sp.Float(1e-12)


class CollisionTerms(Protocol):
    """What an MPC method adds to the OCP (see the module docs)."""

    def obstacle(
        self,
        d: sp.Matrix,
        rotation: sp.Matrix,
        axes: tuple[float, float, float],
        radius: float,
        covariance: sp.Matrix,
        kappa: sp.Expr,
        settings: AvoidanceSettings,
    ) -> sp.Expr:
        """g of an ellipsoidal obstacle.

        Args:
            d: p - p_o (3x1), the UAV's predicted position relative to the
                obstacle's centre at the stage (m).
            rotation: R_o (world -> body), axes: its semi-axes (m); numbers, or
                SymPy symbols when the OCP's slots take any obstacle (run-time
                parameters, docs/explanation/neighbourhoods.md),
            radius: this UAV's radius (m).
            covariance: 3x3 sum of the UAV's and the obstacle's predicted position
                covariances at the stage (m^2).
            kappa: erfinv(1 - 2 delta) (a run-time parameter).
        """
        ...

    def neighbour(
        self,
        d: sp.Matrix,
        radius_sum: float,
        covariance: sp.Matrix,
        kappa: sp.Expr,
        settings: AvoidanceSettings,
    ) -> sp.Expr:
        """g of another UAV: d = p_i - p_j (m), radius_sum = r_i + r_j (m, a number or
        a SymPy expression of a slot's radius parameter), the rest as for
        :meth:`obstacle`."""
        ...


class MotionAwareTerms(CollisionTerms, Protocol):
    """Collision terms whose obstacle term also reads the relative motion."""

    def obstacle_in_motion(
        self,
        d: sp.Matrix,
        w: sp.Matrix,
        rotation: sp.Matrix,
        axes: tuple[float, float, float],
        radius: float,
        covariance_at: Callable[[float], sp.Matrix],
        kappa: sp.Expr,
        settings: AvoidanceSettings,
    ) -> sp.Expr:
        """g of an ellipsoidal obstacle from the stage's relative motion.

        Args:
            d: p - p_o (3x1) at the stage (m), as for :meth:`CollisionTerms.obstacle`.
            w: v - v_o (3x1), the UAV's predicted velocity at the stage relative to the
                obstacle's (m/s).
            covariance_at: s -> the 3x3 sum of the UAV's and the obstacle's position
                covariances predicted s seconds past the stage (m^2); s = 0 gives the
                ``covariance`` of :meth:`CollisionTerms.obstacle`.
            rotation, axes, radius, kappa, settings: as for :meth:`CollisionTerms.obstacle`.
        """
        ...


def norm(v: sp.Matrix) -> sp.Expr:
    """Euclidean norm of a column matrix."""
    return sp.sqrt((v.T * v)[0])


def constant(value) -> sp.Expr:
    """A length (m) as SymPy sees it: a number becomes a Float (so that the
    compiled-in shapes give the same code as ever), an expression stays."""
    return value if isinstance(value, sp.Basic) else sp.Float(value)


def transform(rotation: sp.Matrix, axes, enlargement: float) -> sp.Matrix:
    """Omega^(1/2) = diag(1 / (axes + enlargement)) R_o: maps the enlarged ellipsoid
    to the unit sphere (eq. 3)."""
    return sp.diag(*[1 / constant(ax + enlargement) for ax in axes]) * rotation
