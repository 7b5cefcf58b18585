"""Per-step encounter records: for every UAV and every other body, what the
chance constraint predicts and what happened.

Each step, for UAV i and each body b (obstacles first, then the other UAVs in
index order, the controllers' order), on the estimate and whatever the method:

* ``chance_g`` (K, n, B): the chance constraint's g at stage 0 (eqs. 9-10;
  dimensionless for obstacles, in the space where the enlarged ellipsoid is
  the unit ball; metres for UAV pairs), with the run's delta;
* ``violation_probability`` (K, n, B, 2): the linearised probability that the
  relative position lies in the violating half-space, Phi(-m / s) with m the
  mean distance beyond the half-space's boundary and s its standard deviation
  along the normal, at stage 0 and at the last stage (the UAV's planned
  position there; a reactive method's is its constant-velocity extrapolation);
* ``in_violating_halfspace`` (K, n, B): whether the *true* relative position
  lay in the half-space the estimate predicted at stage 0 (the event whose
  probability is ``violation_probability[..., 0]``; the calibration curve
  compares the two);
* ``clearance`` (K, n, B): the true surface gap (m), added after the run
  (:func:`ccmpc.analysis.encounters.pair_clearance`).

The half-space is the paper's: the plane tangent to the (enlarged) body at the
direction of the estimated relative position, i.e. a^T p~ <= b with
a = p~ / ||p~||. An estimated relative position of exactly zero gives NaN.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.special import erfc

from ccmpc.estimation.covariance import poly_covariance
from ccmpc.estimation.predictor import BodyPrediction, Estimate

__all__ = ["EncounterRecorder"]


class EncounterRecorder:
    """Computes and stores the records above for a run of K steps.

    Args:
        K, n: steps and vehicles; n_o obstacles (B = n_o + n - 1 bodies per UAV).
        transforms: per obstacle, Omega^(1/2) without the UAV's radius is not
            enough (it depends on it): a callable radius -> (3, 3) matrix.
        radii: (n,) UAV radii (m).
        kappa: erfinv(1 - 2 delta); horizon: T (s).
    """

    def __init__(self, K, n, transforms, radii, kappa, horizon) -> None:
        self.n, self.n_o = n, len(transforms)
        B = self.n_o + n - 1
        self.radii = np.asarray(radii, dtype=float)
        # Omega^(1/2) of each obstacle for each UAV's radius, computed once
        self.omegas = [[f(r) for f in transforms] for r in self.radii]
        self.kappa, self.horizon = float(kappa), float(horizon)
        self.chance_g = np.full((K, n, B), np.nan)
        self.violation_probability = np.full((K, n, B, 2), np.nan)
        self.in_violating_halfspace = np.zeros((K, n, B), dtype=bool)
        self._halfspaces = np.full((n, B, 4), np.nan)  # normal (world), offset, this step

    def record(
        self,
        k: int,
        i: int,
        estimate: Estimate,
        position: np.ndarray,
        bodies: Sequence[BodyPrediction],
        planned_last: np.ndarray,
    ) -> None:
        """UAV i's records at step k from its estimate (position: its estimated
        position, m) and the predictions of the other bodies."""
        T = self.horizon
        own0 = poly_covariance(estimate.position_covariance_poly, 0.0)
        ownT = poly_covariance(estimate.position_covariance_poly, T)
        for b, body in enumerate(bodies):
            if b < self.n_o:
                omega = self.omegas[i][b]
                offset = 1.0
            else:
                j = b - self.n_o + (1 if b - self.n_o >= i else 0)
                omega = np.eye(3)
                offset = self.radii[i] + self.radii[j]
            cov0 = own0 + poly_covariance(body.covariance_poly, 0.0)
            g, p0, normal = _halfspace(omega, position - body.position, cov0, offset, self.kappa)
            self.chance_g[k, i, b] = g
            self.violation_probability[k, i, b, 0] = p0
            self._halfspaces[i, b, :3] = normal
            self._halfspaces[i, b, 3] = offset
            covT = ownT + poly_covariance(body.covariance_poly, T)
            relT = planned_last - (body.position + body.velocity * T)
            self.violation_probability[k, i, b, 1] = _halfspace(omega, relT, covT, offset,
                                                                self.kappa)[1]  # fmt: skip

    def truth(self, k: int, p_true: np.ndarray, obstacle_true: np.ndarray) -> None:
        """Whether the true relative positions at step k lay in the predicted
        half-spaces (p_true (n, 3) of the UAVs, obstacle_true (n_o, 3))."""
        for i in range(self.n):
            others = [obstacle_true[o] for o in range(self.n_o)]
            others += [p_true[j] for j in range(self.n) if j != i]
            for b, c in enumerate(others):
                normal, offset = self._halfspaces[i, b, :3], self._halfspaces[i, b, 3]
                self.in_violating_halfspace[k, i, b] = bool(normal @ (p_true[i] - c) <= offset)

    def truncate(self, steps: int) -> None:
        for name in ("chance_g", "violation_probability", "in_violating_halfspace"):
            setattr(self, name, getattr(self, name)[:steps])

    def arrays(self) -> dict[str, np.ndarray]:
        return {
            "chance_g": self.chance_g,
            "violation_probability": self.violation_probability,
            "in_violating_halfspace": self.in_violating_halfspace,
        }


def _halfspace(
    omega: np.ndarray, relative: np.ndarray, covariance: np.ndarray, offset: float, kappa: float
) -> tuple[float, float, np.ndarray]:
    """(g, violation probability, world-frame normal) of the half-space
    a^T Omega r <= offset for the relative position r ~ N(relative, covariance)."""
    pt = omega @ relative
    norm = float(np.linalg.norm(pt))
    if norm == 0.0:
        return math.nan, math.nan, np.full(3, np.nan)
    a = pt / norm
    mean = norm - offset  # a^T pt - offset
    std = math.sqrt(max(float(a @ omega @ covariance @ omega.T @ a), 0.0))
    g = mean - kappa * math.sqrt(2.0) * std
    if std == 0.0:
        probability = 0.0 if mean > 0 else 1.0
    else:
        probability = 0.5 * float(erfc(mean / (std * math.sqrt(2.0))))
    return g, probability, omega.T @ a
