"""Graceful infeasibility: the chance constraint's delta relaxed where it cannot be met.

Where the chance margin is wider than the free space (a neighbour closer than the sum
of the radii and the margins, the sensors' covariance of raw readings), no plan meets
eqs. 9-10 at the current step, and the barrier, evaluated far below its knee, pushes
hard in a direction that cannot help: the solver diverges, recovers and brakes. The
relaxation keeps the constraint meetable instead, and says so:

* before each command, for every body it sees, the kappa = erfinv(1 - 2 delta) that
  leaves ``relaxation_clearance`` (m) of free distance beyond the margin now (tau = 0,
  along the line between the centres):
  kappa_j = (||p - c_j|| - r - r_j - clearance) / sqrt(2 n^T Sigma_j(0) n), with r_j
  another UAV's radius and, for an obstacle, its smallest semi-axis. The ball of that
  radius lies inside the ellipsoid, so the free distance it gives is at least the
  true one: the relaxation starts only where the constraint is certainly out of
  reach, never because an elongated obstacle's bounding ball is;
* the command uses min(kappa, max(kappa_j, kappa_ceiling)) over the bodies, kappa_ceiling
  = erfinv(1 - 2 delta_ceiling): delta rises toward ``delta_ceiling`` only as far as the
  geometry needs and never past it, and falls back to delta as soon as space allows;
* while a recovery re-converges the solver after a refused step, the margin is the
  one of ``delta_ceiling``: the recovery looks for a plan of the relaxed problem.

The delta in force is logged per command (``delta_in_force`` in trajectory.npz) and the
relaxed UAV-steps counted (``relaxed_steps`` in metrics.json), so a run says where it
met a weaker guarantee than the one configured. ``delta_ceiling = 0`` turns it off.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit
from scipy.special import erfinv

from ccmpc.estimation.predictor import StackedPredictions
from ccmpc.ocp.eager import kernel_array

__all__ = ["RiskRelaxation", "feasible_kappa", "kappa_to_delta"]


@njit(cache=True, error_model="numpy", nogil=True)  # threads: see sim/command_pool.py
def feasible_kappa(position, centres, polys, own, sizes, radius, clearance):
    """The largest kappa (-) that leaves ``clearance`` (m) beyond every body's chance
    margin at tau = 0 (see the module docs); inf without a body that limits it."""
    best = np.inf
    for b in range(centres.shape[0]):
        d0 = position[0] - centres[b, 0]
        d1 = position[1] - centres[b, 1]
        d2 = position[2] - centres[b, 2]
        nd = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        if not nd > 0:
            continue
        x, y, z = d0 / nd, d1 / nd, d2 / nd
        q = (x * x, y * y, z * z, 2 * x * y, 2 * x * z, 2 * y * z)
        total = 0.0
        for e in range(6):
            total += q[e] * (polys[b, 0, e] + own[0, e])
        spread = np.sqrt(2.0 * total)
        if spread > 0:
            best = min(best, (nd - radius - sizes[b] - clearance) / spread)
    return best


def kappa_to_delta(kappa: float) -> float:
    """delta = (1 - erf(kappa)) / 2, the inverse of kappa = erfinv(1 - 2 delta)."""
    return 0.5 * math.erfc(kappa)


class RiskRelaxation:
    """The kappa of each command of one controller (see the module docs).

    Args:
        kappa: erfinv(1 - 2 delta) of the configured delta.
        delta_ceiling: the largest delta the relaxation may use (0: off).
        clearance: free distance (m) kept beyond the margin at the current step.
        radius: this UAV's radius (m).
        obstacle_inner_radii: each obstacle's smallest semi-axis (m), in the order of
            the bodies the controller receives (the obstacles come first); the other
            bodies' sizes are their own (UAV radii).
    """

    def __init__(self, kappa: float, delta_ceiling: float, clearance: float, radius: float,
                 obstacle_inner_radii: Sequence[float] = ()):  # fmt: skip
        self.kappa = float(kappa)
        self.enabled = delta_ceiling > 0
        self.floor = float(erfinv(1.0 - 2.0 * delta_ceiling)) if self.enabled else self.kappa
        self.clearance = float(clearance)
        self.radius = float(radius)
        self.inner = np.asarray(obstacle_inner_radii, dtype=float)

    def kappa_for(self, position: np.ndarray, own_poly: np.ndarray,
                  bodies: StackedPredictions, recovering: bool) -> float:  # fmt: skip
        """kappa for a command from ``position`` (m) with the UAV's own covariance cubic
        ``own_poly`` (4, 6) among ``bodies``; the floor's while ``recovering``."""
        if not self.enabled:
            return self.kappa
        if recovering:
            return min(self.kappa, self.floor)
        if len(bodies) == 0:
            return self.kappa
        sizes = bodies.sizes
        if self.inner.size:
            sizes = sizes.copy()
            sizes[: self.inner.size] = self.inner
        need = feasible_kappa(
            kernel_array(position), bodies.positions, bodies.covariance_polys,
            kernel_array(own_poly), sizes, self.radius, self.clearance,
        )  # fmt: skip
        return min(self.kappa, max(need, self.floor))

    def call(self) -> tuple[object, tuple]:
        """:func:`feasible_kappa` with arguments of the types :meth:`kappa_for` passes,
        for :func:`~ccmpc.ocp.eager.compile_calls`."""
        return (feasible_kappa, (
            np.zeros(3), np.zeros((1, 3)), np.zeros((1, 4, 6)), np.zeros((4, 6)),
            np.zeros(1), 0.0, 0.0,
        ))  # fmt: skip
