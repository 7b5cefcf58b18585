"""The parameter vector of a slotted OCP in one compiled call.

:meth:`FormationParameters.pack_slots` writes a slotted layout from a list of
:class:`~ccmpc.avoidance.formation_ocp.Slot` objects, block by block: about 40
slice assignments per UAV and control step, plus the Slot objects
:meth:`Neighbourhood.select` builds. :class:`SlotPacker` writes the same
vector, value for value, from the stacked bodies and the slot assignment of
:meth:`Neighbourhood.assign` (what the formation controller uses; the list
route stays as the reference it is tested against, see
``tests/unit/test_slot_packing.py``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ccmpc.avoidance.formation_ocp import INACTIVE_SLOT, FormationParameters
from ccmpc.errors import ProblemDefinitionError
from ccmpc.ocp.eager import kernel_array

__all__ = ["SlotPacker"]

#: an empty slot's values (INACTIVE_SLOT's): position (3), velocity (3), covariance
#: cubic (24), axes (3), rotation (9, row-major), radius (1)
_EMPTY = np.concatenate([
    np.ravel(INACTIVE_SLOT.body.position), np.ravel(INACTIVE_SLOT.body.velocity),
    np.ravel(INACTIVE_SLOT.body.covariance_poly), np.ravel(INACTIVE_SLOT.axes),
    np.ravel(INACTIVE_SLOT.rotation), [INACTIVE_SLOT.radius],
]).astype(float)  # fmt: skip


@njit(cache=True, error_model="numpy")
def _write_slotted(out, own, slots, n_obstacle_slots, n_obstacles, t_now, p_ref, v_ref, own_cov,
                   kappa, positions, velocities, covariances, assignment, axes, rotations, radii,
                   empty):  # fmt: skip
    """Write the vector: ``own`` holds the first index of t_now, p_ref, v_ref,
    own_covariance and kappa; ``slots`` (n_slots, 6) per slot those of position,
    velocity, covariance, weight, axes (obstacle slots) or radius (UAV slots),
    and rotation (-1 for UAV slots); ``empty`` is :data:`_EMPTY`."""
    out[own[0]] = t_now
    for i in range(3):
        out[own[1] + i] = p_ref[i]
        out[own[2] + i] = v_ref[i]
    for i in range(24):
        out[own[3] + i] = own_cov[i]
    out[own[4]] = kappa
    for k in range(slots.shape[0]):
        body = assignment[k]
        filled = body >= 0
        for i in range(3):
            out[slots[k, 0] + i] = positions[body, i] if filled else empty[i]
            out[slots[k, 1] + i] = velocities[body, i] if filled else empty[3 + i]
        for i in range(24):
            out[slots[k, 2] + i] = covariances[body, i] if filled else empty[6 + i]
        out[slots[k, 3]] = 1.0 if filled else 0.0
        if k < n_obstacle_slots:
            for i in range(3):
                out[slots[k, 4] + i] = axes[body, i] if filled else empty[30 + i]
            for i in range(9):
                out[slots[k, 5] + i] = rotations[body, i] if filled else empty[33 + i]
        else:
            out[slots[k, 4]] = radii[body - n_obstacles] if filled else empty[42]


class SlotPacker:
    """Writes the parameter vector of one slotted layout from stacked bodies and a
    slot assignment: the same vector, value for value, as
    :meth:`FormationParameters.pack_slots` of the Slots of that assignment.

    Args:
        parameters: the slotted layout.
        shapes: :attr:`Neighbourhood.shapes` (obstacle axes (n_o, 3) and world-to-body
            rotations (n_o, 3, 3), UAV radii (n_u,) m), in the controller's body order.
    """

    def __init__(
        self,
        parameters: FormationParameters,
        shapes: tuple[np.ndarray, np.ndarray, np.ndarray],
    ) -> None:
        if not parameters.slotted:
            raise ProblemDefinitionError("SlotPacker needs a slotted layout")
        self.parameters = parameters
        start = parameters.layout.index
        self._own = np.array(
            [start(n) for n in ("t_now", "p_ref", "v_ref", "own_covariance", "kappa")]
        )
        self._slots = np.full((parameters.n_bodies, 6), -1, dtype=np.int64)
        for k in range(parameters.n_bodies):
            names = ["position", "velocity", "covariance", "weight"]
            names += ["axes", "rotation"] if k < parameters.n_obstacles else ["radius"]
            self._slots[k, : len(names)] = [start(f"body{k}.{n}") for n in names]
        axes, rotations, radii = shapes
        self._axes = np.ascontiguousarray(axes, dtype=float).reshape(-1, 3)
        self._rotations = np.ascontiguousarray(rotations, dtype=float).reshape(-1, 9)
        self._radii = np.ascontiguousarray(radii, dtype=float).reshape(-1)
        self._size = parameters.layout.size

    def entry_point_calls(self, assignment: np.ndarray) -> list[tuple[object, tuple]]:
        """The compiled kernel :meth:`pack` calls with arguments of the types it passes
        (placeholder values; ``assignment``: the neighbourhood's array), for
        :func:`~ccmpc.ocp.eager.compile_calls` at the controller's construction."""
        n = self._axes.shape[0] + self._radii.shape[0]
        three = np.zeros(3)
        return [(_write_slotted, (
            np.empty(self._size), self._own, self._slots, self.parameters.n_obstacles,
            self._axes.shape[0], 0.0, three, three, np.zeros(24), 0.0, np.zeros((n, 3)),
            np.zeros((n, 3)), np.zeros((n, 24)), assignment, self._axes, self._rotations,
            self._radii, _EMPTY,
        ))]  # fmt: skip

    def pack(
        self,
        t_now: float,
        p_ref: np.ndarray,
        v_ref: np.ndarray,
        own_covariance: np.ndarray,
        positions: np.ndarray,
        velocities: np.ndarray,
        covariances: np.ndarray,
        assignment: np.ndarray,
        kappa: float = 0.0,
        out: np.ndarray | None = None,
    ) -> np.ndarray:
        """The vector (a new one, or ``out``).

        Args:
            t_now: time now (s); p_ref, v_ref: (3,) reference (m, m/s).
            own_covariance: (4, 6) cubic of the UAV's position covariance.
            positions, velocities: (n, 3) C-contiguous, every body (m, m/s),
                obstacles first.
            covariances: (n, 24) C-contiguous, the bodies' covariance cubics.
            assignment: per slot the index of its body in those arrays, -1 for
                empty (:meth:`Neighbourhood.assign`).
            kappa: erfinv(1 - 2 delta).
        """
        if assignment.shape[0] != self._slots.shape[0]:
            raise ProblemDefinitionError(
                f"{assignment.shape[0]} slots assigned, the OCP has "
                f"{self._slots.shape[0]} body slots"
            )
        vector = np.empty(self._size) if out is None else out
        _write_slotted(
            vector, self._own, self._slots, self.parameters.n_obstacles, self._axes.shape[0],
            float(t_now), kernel_array(p_ref), kernel_array(v_ref),
            kernel_array(own_covariance).reshape(-1), float(kappa),
            positions, velocities, covariances, assignment, self._axes, self._rotations,
            self._radii, _EMPTY,
        )  # fmt: skip
        return vector
