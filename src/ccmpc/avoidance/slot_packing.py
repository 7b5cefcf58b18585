"""The parameter vector of a slotted OCP from stacked bodies and a slot assignment.

:class:`SlotPacker` holds the bodies' shapes (obstacle axes and rotations, UAV
radii) in the controller's body order and packs a slotted layout from the
stacked bodies and the assignment of :meth:`Neighbourhood.assign` through
:meth:`FormationParameters.write`, the one packing route; the vector is the
one :meth:`FormationParameters.pack_slots` writes from the Slots of that
assignment (``tests/unit/test_slot_packing.py``).
"""

from __future__ import annotations

import numpy as np

from ccmpc.avoidance.formation_ocp import FormationParameters
from ccmpc.errors import ProblemDefinitionError
from ccmpc.estimation.predictor import StackedPredictions

__all__ = ["SlotPacker"]


class SlotPacker:
    """Writes the parameter vector of one slotted layout from stacked bodies and a
    slot assignment.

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
        axes, rotations, radii = shapes
        self._shapes = (
            np.ascontiguousarray(axes, dtype=float).reshape(-1, 3),
            np.ascontiguousarray(rotations, dtype=float).reshape(-1, 9),
            np.ascontiguousarray(radii, dtype=float).reshape(-1),
        )
        self._weights = np.ones(self._shapes[0].shape[0] + self._shapes[2].shape[0])

    def entry_point_calls(self, assignment: np.ndarray) -> list[tuple[object, tuple]]:
        """The compiled kernel :meth:`pack` calls with arguments of the types it passes
        (placeholder values; ``assignment``: the neighbourhood's array), for
        :func:`~ccmpc.ocp.eager.compile_calls` at the controller's construction."""
        return [self.parameters.write_call(assignment, self._weights.shape[0])]

    def pack(
        self,
        t_now: float,
        p_ref: np.ndarray,
        v_ref: np.ndarray,
        own_covariance: np.ndarray,
        bodies: StackedPredictions,
        assignment: np.ndarray,
        kappa: float = 0.0,
        out: np.ndarray | None = None,
    ) -> np.ndarray:
        """The vector (a new one, or ``out``).

        Args:
            t_now: time now (s); p_ref, v_ref: (3,) reference (m, m/s).
            own_covariance: (4, 6) cubic of the UAV's position covariance.
            bodies: every body, obstacles first, as
                :func:`~ccmpc.avoidance.parameter_packing.stacked_bodies` gives them.
            assignment: per slot the index of its body, -1 for empty
                (:meth:`Neighbourhood.assign`).
            kappa: erfinv(1 - 2 delta).
        """
        n_slots = self.parameters.n_bodies
        if assignment.shape[0] != n_slots:
            raise ProblemDefinitionError(
                f"{assignment.shape[0]} slots assigned, the OCP has {n_slots} body slots"
            )
        return self.parameters.write(t_now, p_ref, v_ref, own_covariance, bodies, assignment,
                                     kappa, self._weights, self._shapes, out)  # fmt: skip
