"""The paper's 11-state attitude-command multirotor (eq. 1).

State x = [a (3), v (3), p (3), s (2)]: acceleration (m/s^2), velocity (m/s),
position (m), all in the world frame, and the sensor velocity s (m/s), the
horizontal velocity as a lagged sensor reports it. Input
u = [phi_c, theta_c (rad), psi_c (rad), w_c (m/s)]: roll and pitch attitude
commands (block ``tilt``), the yaw command (``yaw``) and the vertical-velocity
command (``climb_rate``). The attitude loop is closed on board, so the model is
a set of first-order responses:

* commanded horizontal acceleration, with attitude gains k_phi, k_theta:
  ``a*_x = g (cos psi tan theta / cos phi + sin psi tan phi)``,
  ``a*_y = g (sin psi tan theta / cos phi - cos psi tan phi)``,
  phi = k_phi phi_c, theta = k_theta theta_c, psi = psi_c;
* ``da_xy/dt = (a*_xy - k_D v_xy - a_xy) / tau_att`` (lag and linear drag);
* ``da_z/dt = ((k_w w_c - v_z) / tau_w - a_z) / tau_att``;
* ``dv/dt = a``, ``dp/dt = v``, ``ds/dt = (v_xy - s) / tau_s``.

The sensor reports [p (3), s_x, s_y, v_z]: position, the *lagged* horizontal
velocity and the vertical velocity. The model is stated once here,
symbolically, and serves as the controller's prediction model, the plant and
the Kalman filter's model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from ccmpc.vehicles.base import VehicleModel
from ccmpc.vehicles.layout import Block, NamedLayout

__all__ = ["AttitudeMultirotor"]

_STATE = NamedLayout.of(
    Block("acceleration", ("ax", "ay", "az"), "m/s^2", "world-frame acceleration"),
    Block("velocity", ("vx", "vy", "vz"), "m/s", "world-frame velocity"),
    Block("position", ("px", "py", "pz"), "m", "world-frame position"),
    Block(
        "sensor_velocity", ("sx", "sy"), "m/s", "horizontal velocity as the lagged sensor sees it"
    ),
)
_INPUT = NamedLayout.of(
    Block("tilt", ("phi_c", "theta_c"), "rad", "roll and pitch attitude commands"),
    Block("yaw", ("psi_c",), "rad", "yaw attitude command"),
    Block("climb_rate", ("w_c",), "m/s", "vertical-velocity command"),
)


@dataclass(frozen=True)
class AttitudeMultirotor(VehicleModel):
    """Parameters of the attitude-command model.

    The paper flies Liberaware's IBIS and publishes none of its parameters; the
    defaults are the Parrot Bebop 2 identification of Zhu & Alonso-Mora,
    "Chance-constrained collision avoidance for MAVs in dynamic environments",
    RA-L 2019 (g, k_D, k_w, tau_w, k_phi, k_theta, tau_att). tau_s and the input
    limits are ccmpc's choices, documented here.
    """

    gravity: float = 9.81  # m/s^2
    drag_x: float = 0.25  # k_D,x, 1/s
    drag_y: float = 0.33  # k_D,y, 1/s
    vertical_gain: float = 1.227  # k_w, -
    vertical_time_constant: float = 0.3367  # tau_w, s
    roll_gain: float = 1.126  # k_phi, -
    pitch_gain: float = 1.1075  # k_theta, -
    attitude_time_constant: float = 0.23  # tau_att, s
    sensor_time_constant: float = 0.1  # tau_s, s (our choice: a 0.1 s velocity-sensor lag)
    max_tilt: float = 0.35  # rad, |phi_c|, |theta_c| (our choice, about 20 deg)
    max_yaw: float = 0.05  # rad, |psi_c|: yaw is no spare actuator
    max_vertical_speed: float = 1.0  # m/s, |w_c|
    radius: float = 0.1  # m, paper 4.1

    name = "attitude-multirotor"
    state = _STATE
    input = _INPUT
    measured = (
        ("position", 0, "position"),
        ("position", 1, "position"),
        ("position", 2, "position"),
        ("sensor_velocity", 0, "velocity"),
        ("sensor_velocity", 1, "velocity"),
        ("velocity", 2, "velocity"),
    )
    input_weights = {"tilt": "r_tilt", "yaw": "r_yaw", "climb_rate": "r_vertical"}  # noqa: RUF012
    holdable_inputs = ("yaw",)
    process_noise_block = "acceleration"
    zero_allowed = ("drag_x", "drag_y")

    def __post_init__(self) -> None:
        self.check_parameters()

    def input_bounds(self) -> list[tuple[float, float]]:
        """(lo, hi) per input [phi_c, theta_c, psi_c, w_c]."""
        t, y, w = self.max_tilt, self.max_yaw, self.max_vertical_speed
        return [(-t, t), (-t, t), (-y, y), (-w, w)]

    def dynamics(self, x, u) -> sp.Matrix:
        """f(x, u) of eq. 1 as an 11 x 1 SymPy matrix (see module docs)."""
        ax, ay, az, vx, vy, vz, _px, _py, _pz, sx, sy = list(x)
        phi_c, theta_c, psi_c, w_c = list(u)
        g = self.gravity
        phi = self.roll_gain * phi_c
        theta = self.pitch_gain * theta_c
        psi = psi_c
        ax_cmd = g * (sp.cos(psi) * sp.tan(theta) / sp.cos(phi) + sp.sin(psi) * sp.tan(phi))
        ay_cmd = g * (sp.sin(psi) * sp.tan(theta) / sp.cos(phi) - sp.cos(psi) * sp.tan(phi))
        tau = self.attitude_time_constant
        tau_s = self.sensor_time_constant
        return sp.Matrix(
            [
                (ax_cmd - self.drag_x * vx - ax) / tau,
                (ay_cmd - self.drag_y * vy - ay) / tau,
                ((self.vertical_gain * w_c - vz) / self.vertical_time_constant - az) / tau,
                ax,
                ay,
                az,
                vx,
                vy,
                vz,
                (vx - sx) / tau_s,
                (vy - sy) / tau_s,
            ]
        )

    def safe_command(self, velocity: np.ndarray, push: np.ndarray | None = None) -> np.ndarray:
        """Tilt for the acceleration a = -v (1/s) + push (m/s^2), zero yaw, climb rate
        -v_z + push_z (m/s)."""
        g = self.gravity
        tilt = self.max_tilt
        a = -np.asarray(velocity, dtype=float)
        if push is not None:
            a = a + push
        phi = np.clip(np.arctan(-a[1] / g) / self.roll_gain, -tilt, tilt)
        theta = np.clip(np.arctan(a[0] / g) / self.pitch_gain, -tilt, tilt)
        w = np.clip(a[2], -self.max_vertical_speed, self.max_vertical_speed)
        return np.array([phi, theta, 0.0, w])

    def track_velocity(
        self, velocity: np.ndarray, velocity_command: np.ndarray, gain: float
    ) -> np.ndarray:
        """Tilt for the horizontal acceleration gain (v_cmd - v) (as the brake does),
        zero yaw, and the climb-rate command whose steady state is v_cmd,z
        (w_c = v_z / k_w)."""
        a = gain * (np.asarray(velocity_command, dtype=float) - np.asarray(velocity, dtype=float))
        g, tilt = self.gravity, self.max_tilt
        phi = np.clip(np.arctan(-a[1] / g) / self.roll_gain, -tilt, tilt)
        theta = np.clip(np.arctan(a[0] / g) / self.pitch_gain, -tilt, tilt)
        w = np.clip(velocity_command[2] / self.vertical_gain, -self.max_vertical_speed,
                    self.max_vertical_speed)  # fmt: skip
        return np.array([phi, theta, 0.0, w])
