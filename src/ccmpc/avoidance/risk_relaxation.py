"""Graceful infeasibility: the chance constraint's delta relaxed where it cannot be met.

Where the chance margin is wider than the free space (a neighbour closer than the sum
of the radii and the margins, the sensors' covariance of raw readings), no plan meets
eqs. 9-10 at the current step, and the barrier, evaluated far below its knee, pushes
hard in a direction that cannot help: the solver diverges, recovers and brakes. The
relaxation keeps the constraint meetable instead, and says so:

* before each command, for every other UAV it sees, the kappa = erfinv(1 - 2 delta)
  that leaves ``relaxation_clearance`` (m) of free distance beyond the margin now
  (tau = 0, along the line between the centres):
  kappa_j = (||p - c_j|| - r - r_j - clearance) / sqrt(2 n^T Sigma_j(0) n);
* each body's constraint uses min(kappa, max(kappa_j, kappa_ceiling)), kappa_ceiling
  = erfinv(1 - 2 delta_ceiling): its delta rises toward ``delta_ceiling`` only as far
  as the geometry needs and never past it, and falls back to delta as soon as space
  allows. The relaxation is per body: a neighbour closer than the margin allows
  weakens the constraint on that neighbour, not the one on an obstacle beside it.
  Obstacles are never relaxed: a formation can hold its neighbours closer than the
  margin allows (its own targets ask for it), while from an obstacle the safest
  thing is to move away, which the barrier's continuation below g_min already asks
  for (relaxing the obstacles too gives contacts with them on the claim grid's
  raw-reading cells, where the unrelaxed constraint gives none);
  The OCP has one kappa; a body's own kappa_j enters through the covariance it is
  given, the sum of both covariances scaled by (kappa_j / kappa)^2, which scales its
  chance margin by kappa_j / kappa exactly at every stage;
* while a recovery re-converges the solver after a refused step, every neighbour's
  margin is the one of ``delta_ceiling``: the recovery looks for a plan of the
  relaxed problem.

The largest delta in force over the bodies is logged per command (``delta_in_force``
in trajectory.npz) and the relaxed UAV-steps counted (``relaxed_steps`` in
metrics.json), so a run says where it met a weaker guarantee than the one configured.
``delta_ceiling = 0`` turns it off.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from scipy.special import erfinv

from ccmpc.avoidance.diagnostics import normal_variance, normal_weights
from ccmpc.estimation.predictor import StackedPredictions
from ccmpc.ocp.eager import kernel_array

__all__ = ["RiskRelaxation", "feasible_kappas", "kappa_to_delta"]


@njit(cache=True, error_model="numpy", nogil=True)  # threads: see sim/command_pool.py
def feasible_kappas(position, centres, polys, own, sizes, radius, clearance):
    """(n,) per body, the largest kappa (-) that leaves ``clearance`` (m) beyond its
    chance margin at tau = 0 (see the module docs); inf where nothing limits it."""
    out = np.full(centres.shape[0], np.inf)
    for b in range(centres.shape[0]):
        nd, q = normal_weights(position, centres[b])
        if not nd > 0:
            continue
        spread = np.sqrt(2.0 * normal_variance(q, polys[b], own, 0.0))
        if spread > 0:
            out[b] = (nd - radius - sizes[b] - clearance) / spread
    return out


def kappa_to_delta(kappa: float) -> float:
    """delta = (1 - erf(kappa)) / 2, the inverse of kappa = erfinv(1 - 2 delta)."""
    return 0.5 * math.erfc(kappa)


class RiskRelaxation:
    """The kappa of each command of one controller (see the module docs).

    Args:
        delta: the configured delta (its kappa is erfinv(1 - 2 delta), as the OCP's).
        delta_ceiling: the largest delta the relaxation may use (0: off).
        clearance: free distance (m) kept beyond the margin at the current step.
        radius: this UAV's radius (m).
        obstacles: how many of the bodies the controller receives are obstacles (they
            come first); their constraints are never relaxed.
    """

    def __init__(self, delta: float, delta_ceiling: float, clearance: float, radius: float,
                 obstacles: int = 0):  # fmt: skip
        self.delta = float(delta)
        self.kappa = float(erfinv(1.0 - 2.0 * delta))
        self.enabled = delta_ceiling > 0
        self.floor = float(erfinv(1.0 - 2.0 * delta_ceiling)) if self.enabled else self.kappa
        self.clearance = float(clearance)
        self.radius = float(radius)
        self.obstacles = int(obstacles)

    def relaxed(
        self, position: np.ndarray, own_poly: np.ndarray, bodies: StackedPredictions,
        recovering: bool,
    ) -> tuple[StackedPredictions, float]:  # fmt: skip
        """(the bodies as the OCP should see them, the largest delta in force) for a
        command from ``position`` (m) with the UAV's own covariance cubic ``own_poly``
        (4, 6): each body whose constraint is out of reach gets its own kappa_j, as the
        factor s_j = kappa_j / kappa on the sum of both covariances (its cubic becomes
        s_j^2 (own + body) - own, so the OCP's sum is s_j^2 times the true one); the
        other bodies and ``bodies`` itself are left as they are."""
        if not self.enabled or len(bodies) == 0:
            return bodies, self.delta
        if recovering:
            kappas = np.full(len(bodies), self.floor)
        else:
            need = feasible_kappas(
                kernel_array(position), bodies.positions, bodies.covariance_polys,
                kernel_array(own_poly), bodies.sizes, self.radius, self.clearance,
            )  # fmt: skip
            kappas = np.clip(need, self.floor, self.kappa)
        kappas[: self.obstacles] = self.kappa  # obstacles: never relaxed
        weaker = kappas < self.kappa
        if not weaker.any():
            return bodies, self.delta
        polys = bodies.covariance_polys.copy()
        factor = (kappas[weaker] / self.kappa) ** 2
        polys[weaker] = factor[:, None, None] * (polys[weaker] + own_poly) - own_poly
        relaxed = StackedPredictions(bodies.positions, bodies.velocities, polys, bodies.sizes,
                                     bodies.nearby)  # fmt: skip
        return relaxed, kappa_to_delta(float(kappas.min()))

    def call(self) -> tuple[object, tuple]:
        """:func:`feasible_kappas` with arguments of the types :meth:`relaxed` passes,
        for :func:`~ccmpc.ocp.eager.compile_calls`."""
        return (feasible_kappas, (
            np.zeros(3), np.zeros((1, 3)), np.zeros((1, 4, 6)), np.zeros((4, 6)),
            np.zeros(1), 0.0, 0.0,
        ))  # fmt: skip
