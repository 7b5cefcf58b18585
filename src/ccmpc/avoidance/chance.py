"""Linearised chance constraints of the paper (eqs. 9-10), numerically.

The collision event is replaced by the half-space beyond the plane tangent to
the (enlarged, transformed) obstacle at the direction of the UAV, with normal
``a = p~ / ||p~||``. For a Gaussian relative position with covariance Sigma~,
``Pr(a^T p~ <= b) <= delta`` iff

    g = a^T p~ - b - erfinv(1 - 2 delta) sqrt(2 a^T Sigma~ a) >= 0,

and since the half-space contains the obstacle (it is convex), g >= 0 bounds
the collision probability by delta. These NumPy functions state the bound; the
controller uses the same expressions symbolically inside the OCP.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.special import erfinv

from ccmpc.errors import InvalidArgumentError
from ccmpc.world.obstacles import Ellipsoid

__all__ = ["chance_constraint_obstacle", "chance_constraint_uav", "chance_margin"]


def chance_margin(normal: np.ndarray, covariance: np.ndarray, delta: float) -> float:
    """erfinv(1 - 2 delta) sqrt(2 a^T Sigma a): the tightening of eqs. 9-10 (units of a^T p)."""
    if not 0.0 < delta < 0.5:
        raise InvalidArgumentError(f"delta must lie in (0, 0.5), got {delta}")
    a = np.asarray(normal, dtype=float)
    return float(erfinv(1.0 - 2.0 * delta) * math.sqrt(2.0 * a @ covariance @ a))


def chance_constraint_uav(
    p_i: np.ndarray,
    p_j: np.ndarray,
    sigma_i: np.ndarray,
    sigma_j: np.ndarray,
    r_i: float,
    r_j: float,
    delta: float,
) -> float:
    """g^B_ij of eq. 9 (m): >= 0 means Pr(collision of UAVs i and j) <= delta."""
    d = np.asarray(p_i, dtype=float) - np.asarray(p_j, dtype=float)
    a = d / np.linalg.norm(d)
    return float(a @ d - (r_i + r_j) - chance_margin(a, sigma_i + sigma_j, delta))


def chance_constraint_obstacle(
    p_i: np.ndarray,
    sigma_i: np.ndarray,
    obstacle: Ellipsoid,
    sigma_o: np.ndarray,
    t: float,
    radius: float,
    delta: float,
) -> float:
    """g^B_io of eq. 10 (dimensionless, transformed space): >= 0 means
    Pr(p_i inside the enlarged ellipsoid) <= delta."""
    omega = obstacle.transform(radius)
    pt = omega @ (np.asarray(p_i, dtype=float) - obstacle.position(t))
    a = pt / np.linalg.norm(pt)
    sigma_t = omega @ (sigma_i + sigma_o) @ omega.T
    return float(a @ pt - 1.0 - chance_margin(a, sigma_t, delta))
