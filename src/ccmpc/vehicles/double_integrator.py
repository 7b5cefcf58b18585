"""A point mass commanded by its acceleration: the simplest vehicle model.

State x = [v (3), p (3)] (m/s, m); input u = [a_x, a_y, a_z] (m/s^2, block
``acceleration_command``), bounded per axis by ``max_acceleration``. It shows
that the formation controller, the plant, the sensor and the Kalman filter need
nothing but a model's declaration; it is also a fair stand-in for a vehicle
with a fast, well-tracked acceleration loop. The sensor reports position and
velocity; the plant's process noise enters the velocity.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from ccmpc.vehicles.base import VehicleModel
from ccmpc.vehicles.layout import Block, NamedLayout

__all__ = ["DoubleIntegrator"]

_STATE = NamedLayout.of(
    Block("velocity", ("vx", "vy", "vz"), "m/s", "world-frame velocity"),
    Block("position", ("px", "py", "pz"), "m", "world-frame position"),
)
_INPUT = NamedLayout.of(
    Block("acceleration_command", ("a_x", "a_y", "a_z"), "m/s^2", "commanded acceleration"),
)


@dataclass(frozen=True)
class DoubleIntegrator(VehicleModel):
    """dv/dt = u, dp/dt = v, |u_i| <= max_acceleration.

    Attributes:
        max_acceleration: per-axis acceleration bound (m/s^2); 3 m/s^2 is about
            the horizontal authority of the multirotor model at its 0.35 rad tilt
            limit (g tan(0.35 * 1.1) = 4 m/s^2), a little less.
        radius: collision radius (m).
    """

    max_acceleration: float = 3.0  # m/s^2
    radius: float = 0.1  # m

    name = "double-integrator"
    state = _STATE
    input = _INPUT
    measured = tuple(("position", i, "position") for i in range(3)) + tuple(
        ("velocity", i, "velocity") for i in range(3)
    )
    input_weights = {"acceleration_command": "r_acceleration"}  # noqa: RUF012
    process_noise_block = "velocity"

    def __post_init__(self) -> None:
        self.check_parameters()

    def input_bounds(self) -> list[tuple[float, float]]:
        a = self.max_acceleration
        return [(-a, a)] * 3

    def dynamics(self, x, u) -> sp.Matrix:
        vx, vy, vz, _px, _py, _pz = list(x)
        return sp.Matrix([u[0], u[1], u[2], vx, vy, vz])

    def safe_command(self, velocity: np.ndarray, push: np.ndarray | None = None) -> np.ndarray:
        """a = -v (1/s) + push, clipped to the bounds."""
        a = -np.asarray(velocity, dtype=float)
        if push is not None:
            a = a + push
        return np.clip(a, -self.max_acceleration, self.max_acceleration)

    def track_velocity(
        self, velocity: np.ndarray, velocity_command: np.ndarray, gain: float
    ) -> np.ndarray:
        """u = gain (v_cmd - v), clipped to the bounds."""
        a = gain * (np.asarray(velocity_command, dtype=float) - np.asarray(velocity, dtype=float))
        return np.clip(a, -self.max_acceleration, self.max_acceleration)
