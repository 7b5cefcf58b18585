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

The arithmetic is that of the kernels in :mod:`ccmpc.sim.encounter_kernels`: the
recorder calls them per UAV (:meth:`EncounterRecorder.record`) or for the whole team
(:meth:`EncounterRecorder.record_team`, the compiled simulation step).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ccmpc.errors import InvalidArgumentError
from ccmpc.estimation.predictor import BodyPrediction, Estimate, StackedPredictions
from ccmpc.ocp.eager import compile_calls
from ccmpc.sim.encounter_kernels import (
    halfspace,
    record_step,
    record_team_step,
    truth_step,
    violation_probabilities,
)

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
        self.kappa, self.horizon = float(kappa), float(horizon)
        # per UAV i and body b: Omega^(1/2) (of obstacle b for UAV i's radius, the
        # identity for a UAV), the half-space's offset, the body's row in the stacked
        # body arrays of the team (the obstacles, then the UAVs)
        self.omegas = np.empty((n, B, 3, 3))
        self.offsets = np.empty((n, B))
        self.rows = np.empty((n, B), dtype=np.int64)
        for i, r in enumerate(self.radii):
            others = [j for j in range(n) if j != i]
            omegas = [f(r) for f in transforms] + [np.eye(3)] * (n - 1)
            self.omegas[i] = np.array(omegas, dtype=float).reshape(B, 3, 3)
            self.offsets[i] = [1.0] * self.n_o + [r + self.radii[j] for j in others]
            self.rows[i] = [*range(self.n_o), *(self.n_o + j for j in others)]
        self.chance_g = np.full((K, n, B), np.nan)
        self.stats = np.full((K, n, B, 2, 2), np.nan)  # (mean, std) per stage
        self.in_violating_halfspace = np.zeros((K, n, B), dtype=bool)
        self.halfspaces = np.full((n, B, 4), np.nan)  # normal (world), offset, this step
        self._all_rows = np.arange(B, dtype=np.int64)
        self._nan3 = np.full(3, np.nan)
        self._lasts = np.empty((n, 3))
        self._compile_kernels()

    def _compile_kernels(self) -> None:
        """Compile (or load) the kernels for the types the records pass."""
        n = self.n
        v3, v33, poly = np.zeros(3), np.zeros((n + self.n_o, 3)), np.zeros((4, 6))
        polys = np.zeros((n + self.n_o, 4, 6))
        shared = (self.kappa, self.horizon, self.chance_g, self.stats, self.halfspaces)
        compile_calls(
            [
                (record_step, (0, 0, poly, v3, v3, v33, v33, polys, self.rows[0],
                               self.omegas[0], self.offsets[0], *shared)),
                (record_team_step, (0, np.zeros((n, 4, 6)), self._lasts, self._lasts, v33,
                                    v33, polys, self.rows, self.omegas, self.offsets,
                                    *shared)),
                (truth_step, (0, self._lasts, np.zeros((self.n_o, 3)), self.halfspaces,
                              self.in_violating_halfspace)),
            ]
        )  # fmt: skip

    @property
    def violation_probability(self) -> np.ndarray:
        """(K, n, B, 2) Phi(-m / s) of the recorded stages (NaN where none)."""
        return violation_probabilities(self.stats)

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
        if len(bodies) != self._all_rows.size:
            raise InvalidArgumentError(
                f"UAV {i} records {self._all_rows.size} bodies (the obstacles, then the "
                f"other UAVs), got {len(bodies)}"
            )
        if type(bodies) is StackedPredictions:
            positions, velocities = bodies.positions, bodies.velocities
            polys = bodies.covariance_polys
        else:
            B = len(bodies)
            positions = np.array([b.position for b in bodies], dtype=float).reshape(B, 3)
            velocities = np.array([b.velocity for b in bodies], dtype=float).reshape(B, 3)
            polys = np.array([b.covariance_poly for b in bodies], dtype=float)
            polys = polys.reshape(B, 4, 6)
        record_step(
            k, i, _array(estimate.position_covariance_poly), _array(position),
            _array(planned_last), _array(positions), _array(velocities), _array(polys),
            self._all_rows, self.omegas[i], self.offsets[i], self.kappa, self.horizon,
            self.chance_g, self.stats, self.halfspaces,
        )  # fmt: skip

    def record_team(
        self,
        k: int,
        own_polys: np.ndarray,
        own_positions: np.ndarray,
        planned_lasts: Sequence[np.ndarray | None],
        positions: np.ndarray,
        velocities: np.ndarray,
        polys: np.ndarray,
    ) -> None:
        """Every UAV's records at step k in one kernel call: own_polys (n, 4, 6) and
        own_positions (n, 3) as the controllers received them, each plan's end
        (None where there is none), and the team's stacked bodies (the obstacles,
        then the UAVs: positions, velocities (n_o + n, 3), polys (n_o + n, 4, 6))."""
        lasts = self._lasts
        for i, last in enumerate(planned_lasts):
            lasts[i] = self._nan3 if last is None else last
        record_team_step(
            k, own_polys, _array(own_positions), lasts, positions, velocities, polys, self.rows,
            self.omegas, self.offsets, self.kappa, self.horizon, self.chance_g, self.stats,
            self.halfspaces,
        )  # fmt: skip

    def truth(self, k: int, p_true: np.ndarray, obstacle_true: np.ndarray) -> None:
        """Whether the true relative positions at step k lay in the predicted
        half-spaces (p_true (n, 3) of the UAVs, obstacle_true (n_o, 3))."""
        truth_step(k, _array(p_true), _array(obstacle_true), self.halfspaces,
                   self.in_violating_halfspace)  # fmt: skip

    def truncate(self, steps: int) -> None:
        for name in ("chance_g", "stats", "in_violating_halfspace"):
            setattr(self, name, getattr(self, name)[:steps])

    def arrays(self) -> dict[str, np.ndarray]:
        return {
            "chance_g": self.chance_g,
            "violation_probability": self.violation_probability,
            "in_violating_halfspace": self.in_violating_halfspace,
        }


def _array(a) -> np.ndarray:
    """a as a C-contiguous float64 array (the type the kernels are compiled for)."""
    return np.ascontiguousarray(a, dtype=float)


def _halfspace(
    omega: np.ndarray, relative: np.ndarray, covariance: np.ndarray, offset: float, kappa: float
) -> tuple[float, float, np.ndarray]:
    """(g, violation probability, world-frame normal) of the half-space
    a^T Omega r <= offset for r ~ N(relative, covariance) (:func:`halfspace`)."""
    out = np.empty(6)
    halfspace(_array(omega), _array(relative), _array(covariance), float(offset),
              float(kappa), out)  # fmt: skip
    probability = violation_probabilities(out[1:3])
    return float(out[0]), float(probability), out[3:6].copy()
