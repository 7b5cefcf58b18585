"""Per-step encounter records: for every UAV and each body its OCP holds, what the
chance constraint predicts and what happened.

Each step, for UAV i and each body b its OCP holds then (b indexes the obstacles
first, then the other UAVs in index order, the controllers' order; a slotted OCP
holds the bodies in its slots, an unslotted one every body), on the estimate and
whatever the method, one record of:

* ``chance_g``: the chance constraint's g at stage 0 (eqs. 9-10; dimensionless
  for obstacles, in the space where the enlarged ellipsoid is the unit ball;
  metres for UAV pairs), with the run's delta;
* ``violation_probability`` (2,): the linearised probability that the relative
  position lies in the violating half-space, Phi(-m / s) with m the mean distance
  beyond the half-space's boundary and s its standard deviation along the normal,
  at stage 0 and at the last stage (the UAV's planned position there; a reactive
  method's is its constant-velocity extrapolation);
* ``in_violating_halfspace``: whether the *true* relative position lay in the
  half-space the estimate predicted at stage 0 (the event whose probability is
  ``violation_probability[0]``; the calibration curve compares the two);
* ``clearance``: the true surface gap (m), added after the run
  (:func:`ccmpc.analysis.encounters.record_clearance`).

The records are kept as coordinate lists, (step, UAV, body) and the values per
record, in that order (:mod:`ccmpc.analysis.pair_records`), so that their size
grows with the UAVs times their slots, not with the pairs of the team.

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

from ccmpc.analysis.pair_records import COMPACT_NAMES, PairRecords, dense_arrays
from ccmpc.errors import InvalidArgumentError
from ccmpc.estimation.predictor import BodyPrediction, Estimate, StackedPredictions
from ccmpc.ocp.eager import compile_calls
from ccmpc.sim.encounter_kernels import (
    halfspace,
    kept_bodies,
    record_step,
    record_team_step,
    truth_step,
    violation_probabilities,
)

__all__ = ["EncounterRecorder", "slot_assignments"]


def slot_assignments(controllers: Sequence[object]) -> list[np.ndarray | None]:
    """Per controller, the slot assignment its OCP fills every step (the
    :attr:`~ccmpc.avoidance.neighbourhood.Neighbourhood.assignment` array, updated in
    place), or None for a controller without slots (its OCP holds every body): the
    ``kept`` argument of :class:`EncounterRecorder`."""
    out = []
    for c in controllers:
        neighbourhood = getattr(c, "neighbourhood", None)
        out.append(None if neighbourhood is None else neighbourhood.assignment)
    return out


class EncounterRecorder:
    """Computes and stores the records above for a run of K steps.

    Args:
        K, n: steps and vehicles; n_o obstacles (B = n_o + n - 1 bodies per UAV).
        transforms: per obstacle, Omega^(1/2) without the UAV's radius is not
            enough (it depends on it): a callable radius -> (3, 3) matrix.
        radii: (n,) UAV radii (m).
        kappa: erfinv(1 - 2 delta); horizon: T (s).
        kept: per UAV, None (every body is recorded) or the integer array of its
            OCP's slots (body indices b, -1: empty), read at every record: only the
            bodies in the slots then are recorded (:func:`slot_assignments`).
            Default: every body of every UAV.
    """

    def __init__(self, K, n, transforms, radii, kappa, horizon, kept=None) -> None:
        self.n, self.n_o = n, len(transforms)
        B = self.n_o + n - 1
        self.shape = (K, n, B)
        self.radii = np.asarray(radii, dtype=float)
        self.kappa, self.horizon = float(kappa), float(horizon)
        self._set_bodies(transforms)
        self._set_kept([None] * n if kept is None else list(kept), B)
        capacity = K * self._slots.shape[1] * n
        self.index = np.zeros((capacity, 3), dtype=np.int32)  # (step, UAV, body)
        self.values = np.full((capacity, 5), np.nan)  # g, (mean, std) at both stages
        self.inside = np.zeros(capacity, dtype=bool)
        self.halfspaces = np.full((n * self._slots.shape[1], 4), np.nan)  # this step's
        self.count = 0  # records so far
        self._step, self._first = -1, 0  # the step being recorded and its first record
        self._nan3 = np.full(3, np.nan)
        self._lasts = np.empty((n, 3))
        self._compile_kernels()

    def _set_bodies(self, transforms) -> None:
        """Per UAV i and body b: Omega^(1/2) (of obstacle b for UAV i's radius, the
        identity for a UAV), the half-space's offset, the body's row in the stacked
        body arrays of the team (the obstacles, then the UAVs)."""
        n, n_o, B = self.n, self.n_o, self.shape[2]
        self.omegas = np.empty((n, B, 3, 3))
        self.offsets = np.empty((n, B))
        self.rows = np.empty((n, B), dtype=np.int64)
        for i, r in enumerate(self.radii):
            others = [j for j in range(n) if j != i]
            omegas = [f(r) for f in transforms] + [np.eye(3)] * (n - 1)
            self.omegas[i] = np.array(omegas, dtype=float).reshape(B, 3, 3)
            self.offsets[i] = [1.0] * n_o + [r + self.radii[j] for j in others]
            self.rows[i] = [*range(n_o), *(n_o + j for j in others)]
        self._all_rows = np.arange(B, dtype=np.int64)

    def _set_kept(self, kept: list, B: int) -> None:
        """The slots matrix (n, C) the team kernel reads (-1: no body), refreshed from
        the slot assignments before each team record."""
        if len(kept) != self.n:
            raise InvalidArgumentError(f"kept: {len(kept)} entries for {self.n} UAVs")
        self._assignments = kept
        width = max([B if a is None else min(len(a), B) for a in kept], default=0)
        self._slots = np.full((self.n, width), -1, dtype=np.int64)
        for i, a in enumerate(kept):
            if a is None:
                self._slots[i, :B] = self._all_rows

    def _kept(self, i: int) -> np.ndarray:
        a = self._assignments[i]
        return self._all_rows if a is None else kept_bodies(np.asarray(a, dtype=np.int64))

    def _compile_kernels(self) -> None:
        """Compile (or load) the kernels for the types the records pass."""
        n = self.n
        v3, v33, poly = np.zeros(3), np.zeros((n + self.n_o, 3)), np.zeros((4, 6))
        polys = np.zeros((n + self.n_o, 4, 6))
        out = (self.index, self.values, self.halfspaces)
        compile_calls(
            [
                (record_step, (0, 0, poly, v3, v3, v33, v33, polys, self.rows[0],
                               self.omegas[0], self.offsets[0], self._all_rows[:0],
                               self.kappa, self.horizon, *out, 0, 0)),
                (record_team_step, (0, np.zeros((n, 4, 6)), self._lasts, self._lasts, v33,
                                    v33, polys, self.rows, self.omegas, self.offsets,
                                    self._slots, self.kappa, self.horizon, *out, 0)),
                (kept_bodies, (self._slots[0],)),
                (truth_step, (self._lasts, np.zeros((self.n_o, 3)), self.rows, self.index,
                              self.halfspaces, self.inside, 0, 0)),
            ]
        )  # fmt: skip

    def _start_step(self, k: int) -> None:
        if k != self._step:
            self._step, self._first = k, self.count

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
        position, m) and the predictions of the other bodies (all of them, the
        obstacles first, then the other UAVs; the kept ones are recorded)."""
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
        self._start_step(k)
        self.count = record_step(
            k, i, _array(estimate.position_covariance_poly), _array(position),
            _array(planned_last), _array(positions), _array(velocities), _array(polys),
            self._all_rows, self.omegas[i], self.offsets[i], self._kept(i), self.kappa,
            self.horizon, self.index, self.values, self.halfspaces, self.count, self._first,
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
        for i, a in enumerate(self._assignments):
            if a is not None:
                self._slots[i, : len(a)] = a
        self._start_step(k)
        self.count = record_team_step(
            k, own_polys, _array(own_positions), lasts, positions, velocities, polys, self.rows,
            self.omegas, self.offsets, self._slots, self.kappa, self.horizon, self.index,
            self.values, self.halfspaces, self.count,
        )  # fmt: skip

    def truth(self, k: int, p_true: np.ndarray, obstacle_true: np.ndarray) -> None:
        """Whether the true relative positions at step k lay in the predicted
        half-spaces (p_true (n, 3) of the UAVs, obstacle_true (n_o, 3))."""
        self._start_step(k)
        truth_step(_array(p_true), _array(obstacle_true), self.rows, self.index,
                   self.halfspaces, self.inside, self._first, self.count)  # fmt: skip

    def truncate(self, steps: int) -> None:
        """Keep the records of the first ``steps`` steps."""
        self.count = int(np.searchsorted(self.index[: self.count, 0], steps))

    def arrays(self) -> dict[str, np.ndarray]:
        """The records as trajectory.npz stores them
        (:mod:`ccmpc.analysis.pair_records`; the clearance is added after the run)."""
        c = self.count
        index, stats = self.index[:c], self.values[:c, 1:].reshape(c, 2, 2)
        names = COMPACT_NAMES
        return {
            names["step"]: index[:, 0].copy(),
            names["uav"]: index[:, 1].copy(),
            names["body"]: index[:, 2].copy(),
            names["chance_g"]: self.values[:c, 0].copy(),
            names["violation_probability"]: violation_probabilities(stats),
            names["in_violating_halfspace"]: self.inside[:c].copy(),
        }

    def records(self) -> PairRecords:
        """The records so far as :class:`~ccmpc.analysis.pair_records.PairRecords`."""
        a = self.arrays()
        return PairRecords(self.shape, *(a[COMPACT_NAMES[f]] for f in _FIELDS))

    def dense(self) -> dict[str, np.ndarray]:
        """The records so far dense over (K, n, B) (NaN and False without a record):
        :func:`~ccmpc.analysis.pair_records.dense_arrays`."""
        return dense_arrays(self.records())


_FIELDS = ("step", "uav", "body", "chance_g", "violation_probability", "in_violating_halfspace")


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
