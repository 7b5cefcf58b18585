"""From the OCP's inputs to the vehicle command: placement, the bound check and the clip.

The OCP may leave out inputs that the vehicle model has (the yaw with
``yaw_mode = "hold"``): :class:`CommandMap` puts the OCP's inputs in their
places of the command (the held ones 0), refuses a command more than
:data:`INPUT_BOUND_SLACK` of an input's range outside its bounds (the solver
is diverging) and clips one within the slack onto the bounds (the actuator's
limits).
"""

from __future__ import annotations

import numpy as np

from ccmpc.errors import SolverError
from ccmpc.ocp import OCP
from ccmpc.vehicles import VehicleModel

__all__ = ["INPUT_BOUND_SLACK", "CommandMap"]

#: fraction of an input's range by which C/GMRES may overshoot a bound (the dummy-input
#: bound holds only up to the residual) before the step counts as a solver failure
INPUT_BOUND_SLACK = 0.05


class CommandMap:
    """The vehicle command of an OCP input vector, for one vehicle model and OCP."""

    def __init__(self, vehicle: VehicleModel, ocp: OCP) -> None:
        bounds = np.array(vehicle.input_bounds())
        self.lower, self.upper = bounds[:, 0], bounds[:, 1]
        slack = INPUT_BOUND_SLACK * (self.upper - self.lower)
        # (low, high) per input with the slack, as floats: checked every step in Python,
        # where a loop over a few floats costs a fifth of four NumPy comparisons
        self._slack_bounds = list(
            zip((self.lower - slack).tolist(), (self.upper + slack).tolist(), strict=True)
        )
        ocp_inputs = set(ocp.input)
        free = [i for i, s in enumerate(vehicle.input.symbols()) if s in ocp_inputs]
        #: where the OCP's inputs go in the command (an index array: a list would be
        #: converted at every step)
        self._free = np.array(free, dtype=np.intp)
        self._n_command = vehicle.n_u  # (a property that sums the layout's blocks)

    def command_of(self, u: np.ndarray) -> np.ndarray:
        """The vehicle command of the OCP's input vector ``u`` (held inputs are 0)."""
        command = np.zeros(self._n_command)
        command[self._free] = u
        return command

    def check(self, t: float, u: np.ndarray) -> None:
        """Raise SolverError if the command ``u`` at time t (s) lies outside the input
        bounds by more than the slack."""
        for value, (low, high) in zip(u.tolist(), self._slack_bounds, strict=True):
            if value < low or value > high:
                raise SolverError(
                    f"C/GMRES returned u = {np.round(u, 3)} at t = {t:.4f} s, outside the "
                    "input bounds by more than the dummy-input tolerance (diverging)"
                )

    def clipped(self, u: np.ndarray) -> np.ndarray:
        """u clipped to the input bounds (np.clip's result, at a third of its cost)."""
        return np.minimum(np.maximum(u, self.lower), self.upper)
