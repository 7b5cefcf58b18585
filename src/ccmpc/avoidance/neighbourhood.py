"""Fixed-size neighbourhoods: which bodies fill a UAV's OCP slots at each step.

A slotted OCP (:func:`~ccmpc.avoidance.formation_ocp.build_uav_ocp` with
``slots``) has K obstacle slots and K' UAV slots. :class:`Neighbourhood` fills
them every control step from the predictions the controller receives (all
obstacles, then all other UAVs), each kind separately:

* distance: the *surface distance* (m) of the body from the UAV, at constant
  velocity of both; for an obstacle the lower bound ``(s - 1) min(a + r)`` with
  s = ||Omega^(1/2) d|| in the space of the ellipsoid enlarged by the UAV's
  radius (exact for a sphere, never more than the true distance); for a UAV
  ``||d|| - r_i - r_j``;
* eligible: distance *now* within ``sensing_radius`` (a body holding a slot:
  within ``sensing_radius + slot_hysteresis``);
* ranked by the *closest approach* over the horizon [0, T] (the smallest
  distance of the straight-line relative motion), a body holding a slot
  counted ``slot_hysteresis`` nearer, so that two bodies at nearly the same
  distance do not swap slots every step;
* a body that keeps its slot keeps its slot *index* (its parameters move
  continuously); a new body takes a freed index; empty slots get
  :data:`~ccmpc.avoidance.formation_ocp.INACTIVE_SLOT` (weight 0).

Only the UAVs within :attr:`Neighbourhood.candidate_radius` of the UAV (centre
to centre) can be eligible, so a neighbour search over the team (the compiled
step's k-d tree, :func:`ccmpc.sim.fast_loop.nearby_uavs`) may hand
:meth:`Neighbourhood.assign` those alone: the slots are the same, and the cost
per UAV grows with its neighbours, not with the team.

docs/explanation/neighbourhoods.md says what a body outside the slots can do.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from ccmpc.avoidance.config import NeighbourhoodSettings
from ccmpc.avoidance.formation_ocp import INACTIVE_SLOT, Slot
from ccmpc.errors import ProblemDefinitionError
from ccmpc.estimation.predictor import BodyPrediction
from ccmpc.world.shapes import euler_to_world_to_body

__all__ = ["Neighbourhood", "closest_approach"]

#: the axes and rotation a UAV slot carries (unused: UAV slots have a radius)
_UNIT_AXES = np.ones(3)
_IDENTITY = np.eye(3)
_UNIT_AXES.flags.writeable = False
_IDENTITY.flags.writeable = False


def closest_approach(d0: np.ndarray, v: np.ndarray, horizon: float) -> np.ndarray:
    """min over tau in [0, horizon] of ||d0 + v tau|| for each row of d0 (n, 3)
    and v (n, 3): the closest approach of a straight-line relative motion."""
    vv = np.einsum("ij,ij->i", v, v)
    with np.errstate(divide="ignore", invalid="ignore"):
        tau = np.where(vv > 0.0, -np.einsum("ij,ij->i", d0, v) / vv, 0.0)
    tau = np.clip(tau, 0.0, horizon)
    return np.linalg.norm(d0 + v * tau[:, None], axis=1)


@njit(cache=True, error_model="numpy")
def _ranked_bodies(d, dv, maps, scale, offset, obstacles, held, reach, hysteresis, horizon, slots):
    """The bodies of one kind chosen for its slots: their indices, best first.

    Per body (rows of d, dv: relative position (m) and velocity (m/s)): map both
    by ``maps`` (the unit-ball space of an enlarged obstacle, or the identity),
    the distance now, ``(||M d|| - 1) scale`` for ``obstacles``, else
    ``||d|| - offset``, and the closest approach over [0, horizon] likewise;
    eligible when now <= reach; ranked by the closest approach, less
    ``hysteresis`` for a held body (a stable sort). The arithmetic is
    :func:`closest_approach`'s and :meth:`Neighbourhood._distances`' operation by
    operation (the tests check the choices against them).
    """
    n = d.shape[0]
    score = np.empty(n)
    eligible = np.zeros(n, dtype=np.bool_)
    for b in range(n):
        m = maps[b]
        x = np.empty(3)
        w = np.empty(3)
        for i in range(3):
            x[i] = m[i, 0] * d[b, 0] + m[i, 1] * d[b, 1] + m[i, 2] * d[b, 2]
            w[i] = m[i, 0] * dv[b, 0] + m[i, 1] * dv[b, 1] + m[i, 2] * dv[b, 2]
        now = np.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2])
        vv = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
        tau = -(x[0] * w[0] + x[1] * w[1] + x[2] * w[2]) / vv if vv > 0.0 else 0.0
        tau = min(max(tau, 0.0), horizon)
        y0, y1, y2 = x[0] + w[0] * tau, x[1] + w[1] * tau, x[2] + w[2] * tau
        ahead = np.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
        if obstacles:
            now = (now - 1.0) * scale[b]
            ahead = (ahead - 1.0) * scale[b]
        else:
            now = now - offset[b]
            ahead = ahead - offset[b]
        eligible[b] = now <= reach[b]
        score[b] = ahead - hysteresis if held[b] else ahead
    candidates = np.flatnonzero(eligible)
    order = np.argsort(score[candidates], kind="mergesort")
    return candidates[order[:slots]]


@njit(cache=True, error_model="numpy")
def _fill_slots(d, dv, maps, scale, offset, obstacles, sensing, hysteresis, horizon, current,
                first_body, rows):  # fmt: skip
    """One kind's slots after this step, in place in ``current`` (each slot's body
    index in the controller's list of predictions, -1: empty; this kind's bodies
    are that list's entries from ``first_body`` on); returns how many slots took a
    new body. ``rows`` (ascending): the bodies of this kind that may be eligible
    (their indices within the kind), d, dv, maps, scale and offset their rows
    alone; a body not in ``rows`` must be out of reach (``sensing + hysteresis``),
    so that the choice is the one over every body. The choice is
    :func:`_ranked_bodies`' (a held body may stay within ``sensing +
    hysteresis``); a chosen body that holds a slot keeps it, the others fill the
    freed slots, both in ascending order (:meth:`Neighbourhood.select`)."""
    n = d.shape[0]
    held = np.zeros(n, dtype=np.bool_)
    for j in range(current.shape[0]):
        if current[j] >= 0:
            r = np.searchsorted(rows, current[j] - first_body)
            if r < n and rows[r] == current[j] - first_body:
                held[r] = True
    reach = np.empty(n)
    for b in range(n):
        reach[b] = sensing + hysteresis if held[b] else sensing
    ranked = _ranked_bodies(
        d, dv, maps, scale, offset, obstacles, held, reach, hysteresis, horizon, current.shape[0]
    )
    chosen = np.zeros(n, dtype=np.bool_)
    for b in ranked:
        chosen[b] = True
    placed = np.zeros(n, dtype=np.bool_)
    for j in range(current.shape[0]):
        r = np.searchsorted(rows, current[j] - first_body) if current[j] >= 0 else n
        if r < n and rows[r] == current[j] - first_body and chosen[r]:
            placed[r] = True
        else:
            current[j] = -1
    switches = 0
    slot = 0
    for b in range(n):  # the entering bodies in ascending order into the free slots
        if chosen[b] and not placed[b]:
            while current[slot] >= 0:
                slot += 1
            current[slot] = rows[b] + first_body
            switches += 1
    return switches


@njit(cache=True, error_model="numpy", nogil=True)  # threads: see sim/command_pool.py
def _assign_slots(position, velocity, positions, velocities, obstacle_maps, obstacle_scale,
                  uav_offset, sensing, hysteresis, horizon, assignment, obstacle_slots,
                  obstacle_rows, uav_rows):  # fmt: skip
    """Both kinds' slots after this step, in place in ``assignment`` (the obstacle
    slots first, ``obstacle_slots`` of them); returns how many slots took a new body.
    ``positions``, ``velocities`` (n, 3): every body, the obstacles first (their
    count: ``obstacle_rows.size``); ``uav_rows`` (ascending): the UAVs that may be
    within reach, as indices among the UAVs. :func:`_fill_slots` per kind on the
    rows of the UAV's relative position and velocity ``position - positions``."""
    n_o = obstacle_rows.size
    switches = 0
    if obstacle_slots > 0:
        d = np.empty((n_o, 3))
        dv = np.empty((n_o, 3))
        for b in range(n_o):
            for i in range(3):
                d[b, i] = position[i] - positions[b, i]
                dv[b, i] = velocity[i] - velocities[b, i]
        switches += _fill_slots(d, dv, obstacle_maps, obstacle_scale, np.zeros(n_o), True,
                                sensing, hysteresis, horizon, assignment[:obstacle_slots], 0,
                                obstacle_rows)  # fmt: skip
    if assignment.shape[0] > obstacle_slots:
        m = uav_rows.size
        d = np.empty((m, 3))
        dv = np.empty((m, 3))
        maps = np.zeros((m, 3, 3))
        offset = np.empty(m)
        for c in range(m):
            body = n_o + uav_rows[c]
            for i in range(3):
                d[c, i] = position[i] - positions[body, i]
                dv[c, i] = velocity[i] - velocities[body, i]
                maps[c, i, i] = 1.0
            offset[c] = uav_offset[uav_rows[c]]
        switches += _fill_slots(d, dv, maps, np.ones(m), offset, False, sensing, hysteresis,
                                horizon, assignment[obstacle_slots:], n_o, uav_rows)  # fmt: skip
    return switches


@dataclass(frozen=True)
class _Kind:
    """The bodies of one kind: the slot count, and per body the map M to the space
    where its enlarged shape is the unit ball and the length that turns distances
    there into metres (the smallest enlarged semi-axis), or for UAVs identity and
    the radius sum subtracted."""

    slots: int
    maps: np.ndarray  # (n, 3, 3)
    scale: np.ndarray  # (n,) m
    offset: np.ndarray  # (n,) m, subtracted


class Neighbourhood:
    """The slot assignment of one UAV (see the module docs).

    Args:
        settings: the slot counts, sensing radius and hysteresis.
        radius: this UAV's radius (m).
        obstacles: the obstacles in the controller's body order (anything with
            ``axes`` and ``euler``).
        neighbour_radii: the other UAVs' radii (m), in the body order.
        horizon: the OCP's horizon (s), over which the closest approach is taken.

    Attributes:
        assignment: per slot, the index of its body in the controller's list of
            predictions (obstacles first, then UAVs), or -1 for an empty slot.
        switches: how many times a slot took a new body.
    """

    def __init__(
        self,
        settings: NeighbourhoodSettings,
        radius: float,
        obstacles: Sequence,
        neighbour_radii: Sequence[float],
        horizon: float,
    ):
        self.settings = settings
        self.radius = float(radius)
        self.horizon = float(horizon)
        axes = np.array([np.asarray(o.axes, dtype=float) for o in obstacles]).reshape(-1, 3)
        rotations = np.array([euler_to_world_to_body(o.euler) for o in obstacles]).reshape(-1, 3, 3)
        self._axes, self._rotations = axes, rotations
        enlarged = axes + self.radius
        radii = np.asarray(neighbour_radii, dtype=float)
        self._radii = radii
        self.n_obstacles, self.n_neighbours = len(axes), len(radii)
        self._kinds = (
            _Kind(
                min(settings.obstacle_slots, self.n_obstacles),
                (1.0 / enlarged)[:, :, None] * rotations,
                enlarged.min(axis=1) if len(axes) else np.zeros(0),
                np.zeros(len(axes)),
            ),
            _Kind(
                min(settings.neighbour_slots, self.n_neighbours),
                np.repeat(np.eye(3)[None], len(radii), axis=0),
                np.ones(len(radii)),
                radii + self.radius,
            ),
        )
        self.assignment = np.full(self._kinds[0].slots + self._kinds[1].slots, -1)
        self.switches = 0
        self._reach = (float(settings.sensing_radius), float(settings.slot_hysteresis))
        #: per kind, the rows of every body of it (the candidates without a search)
        self._all_rows = (np.arange(self.n_obstacles), np.arange(self.n_neighbours))

    @property
    def slot_counts(self) -> tuple[int, int]:
        """(obstacle slots, UAV slots) of the OCP."""
        return self._kinds[0].slots, self._kinds[1].slots

    def distances(
        self,
        position: np.ndarray,
        velocity: np.ndarray,
        bodies: Sequence[BodyPrediction],
        kind: int,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(surface distance now, closest approach over the horizon) (m) of the bodies
        of ``kind`` (0: obstacles, 1: UAVs), all at constant velocity."""
        if not bodies:
            return np.zeros(0), np.zeros(0)
        c = np.array([b.position for b in bodies])
        v = np.array([b.velocity for b in bodies])
        return self._distances(np.asarray(position) - c, np.asarray(velocity) - v, kind)

    def _distances(self, d: np.ndarray, dv: np.ndarray, kind: int) -> tuple[np.ndarray, np.ndarray]:
        spec = self._kinds[kind]
        if kind == 0:
            d0 = np.einsum("nij,nj->ni", spec.maps, d)
            dv = np.einsum("nij,nj->ni", spec.maps, dv)
            now = (np.linalg.norm(d0, axis=1) - 1.0) * spec.scale
            ahead = (closest_approach(d0, dv, self.horizon) - 1.0) * spec.scale
        else:  # UAVs: the map is the identity
            now = np.linalg.norm(d, axis=1) - spec.offset
            ahead = closest_approach(d, dv, self.horizon) - spec.offset
        return now, ahead

    def select(
        self, position: np.ndarray, velocity: np.ndarray, predictions: Sequence[BodyPrediction]
    ) -> list[Slot]:
        """The slots' contents for a UAV at ``position`` (m) moving at ``velocity``
        (m/s) among ``predictions`` (obstacles first, then the other UAVs)."""
        self._check_count(len(predictions))
        self.assign(
            position,
            velocity,
            np.array([b.position for b in predictions]).reshape(-1, 3),
            np.array([b.velocity for b in predictions]).reshape(-1, 3),
        )
        slots: list[Slot] = []
        first_slot = 0
        for kind, spec in enumerate(self._kinds):
            current = self.assignment[first_slot : first_slot + spec.slots]
            slots += [self._slot(kind, index, predictions) for index in current.tolist()]
            first_slot += spec.slots
        return slots

    def assign(
        self,
        position: np.ndarray,
        velocity: np.ndarray,
        positions: np.ndarray,
        velocities: np.ndarray,
        nearby: np.ndarray | None = None,
    ) -> np.ndarray:
        """:meth:`select` on stacked bodies: ``positions`` and ``velocities`` (n, 3)
        (m, m/s; obstacles first, then the other UAVs). ``nearby``: the UAVs (their
        indices among the UAVs, ascending) that may be within reach, a superset of
        those whose centre is within :attr:`candidate_radius` (a neighbour search's
        answer), or None: every UAV; the slots are the same either way. Updates and
        returns :attr:`assignment` (per slot, the index of its body, -1: empty; the
        array itself, not a copy: read it, do not keep or change it)."""
        self._check_count(positions.shape[0])
        obstacles, uavs = self._kinds
        self.switches += _assign_slots(
            np.asarray(position, dtype=float), np.asarray(velocity, dtype=float),
            np.ascontiguousarray(positions, dtype=float),
            np.ascontiguousarray(velocities, dtype=float), obstacles.maps, obstacles.scale,
            uavs.offset, *self._reach, self.horizon, self.assignment, obstacles.slots,
            self._all_rows[0], self._all_rows[1] if nearby is None else nearby,
        )  # fmt: skip
        return self.assignment

    @property
    def candidate_radius(self) -> float:
        """The distance between centres (m) beyond which no other UAV can take or keep
        a slot: the sensing radius, the hysteresis, this UAV's radius and the largest
        of the others' radii (for a neighbour search; 0 without UAV slots)."""
        if self._kinds[1].slots == 0:
            return 0.0
        return float(sum(self._reach) + self.radius + self._radii.max())

    def entry_point_calls(self) -> list[tuple[object, tuple]]:
        """The compiled kernel :meth:`assign` calls with arguments of the types it
        passes (placeholder values), for :func:`~ccmpc.ocp.eager.compile_calls` at
        the controller's construction."""
        obstacles, uavs = self._kinds
        rows = np.zeros((self.n_obstacles + self.n_neighbours, 3))
        return [(_assign_slots, (
            np.zeros(3), np.zeros(3), rows, rows, obstacles.maps, obstacles.scale,
            uavs.offset, *self._reach, self.horizon, self.assignment, obstacles.slots,
            *self._all_rows,
        ))]  # fmt: skip

    def _check_count(self, n_bodies: int) -> None:
        if n_bodies != self.n_obstacles + self.n_neighbours:
            raise ProblemDefinitionError(
                f"{n_bodies} bodies given, expected {self.n_obstacles} obstacles "
                f"and {self.n_neighbours} UAVs"
            )

    @property
    def shapes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(axes (n_obstacles, 3) m, world-to-body rotations (n_obstacles, 3, 3),
        UAV radii (n_neighbours,) m) of the bodies, in the controller's order."""
        return self._axes, self._rotations, self._radii

    def _slot(self, kind: int, index: int, predictions: Sequence[BodyPrediction]) -> Slot:
        if index < 0:
            return INACTIVE_SLOT
        body = predictions[index]
        if kind == 0:
            return Slot(body, 1.0, axes=self._axes[index], rotation=self._rotations[index])
        # a UAV slot has no shape: the shared placeholders spare Slot's default factories
        # (two small arrays per slot and step)
        return Slot(body, 1.0, _UNIT_AXES, _IDENTITY, float(self._radii[index - self.n_obstacles]))
