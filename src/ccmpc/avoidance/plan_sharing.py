"""The plan a UAV shares with the others (``[communication] neighbours = "plan"``).

A plan is shared only when the UAV flies it: after a nominal C/GMRES step,
not after a brake and not while recovering (the UAV then flies its last good
plan, not the solver's). :class:`PlanSharing` keeps the states of the last
such plan and builds the :class:`~ccmpc.estimation.predictor.SharedPlan`
when asked for (most runs never share a plan).
"""

from __future__ import annotations

import numpy as np

from ccmpc.estimation.predictor import SharedPlan
from ccmpc.ocp import CGMRES
from ccmpc.vehicles import VehicleModel

__all__ = ["PlanSharing"]


class PlanSharing:
    """The last flown plan of one controller.

    Args:
        vehicle: the vehicle model (where its position and velocity lie in the state).
        solver: the controller's solver (its horizon at a time sets the stage time).
        steps: the stages N of the horizon.
    """

    def __init__(self, vehicle: VehicleModel, solver: CGMRES, steps: int) -> None:
        self.vehicle = vehicle
        self.solver = solver
        self.steps = steps
        self._states: tuple[float, np.ndarray] | None = None

    def record(self, t: float, states: np.ndarray | None) -> None:
        """The plan of the command at time t (s): its states (N+1, n_x), or None when
        the command did not fly the solver's plan."""
        self._states = None if states is None else (t, states)

    @property
    def plan(self) -> SharedPlan | None:
        """The last recorded plan as shared (None: the last command flew none)."""
        if self._states is None:
            return None
        t, states = self._states
        return SharedPlan(
            t,
            self.solver.horizon_at(t) / self.steps,
            self.vehicle.position(states).copy(),
            self.vehicle.velocity(states).copy(),
        )
