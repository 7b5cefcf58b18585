"""RotorPy's rigid-body multirotor as the true plant (optional dependency ``rotorpy``).

The controller keeps the paper's eq. 1 (:class:`~ccmpc.vehicles.AttitudeMultirotor`);
the true vehicle is RotorPy's 6-DOF quadrotor (``rotorpy.vehicles.multirotor.Multirotor``,
by default the AscTec Hummingbird parameters, 0.5 kg like the Bebop 2 whose
identification the model uses) with rotor dynamics and aerodynamic drag relative
to the air velocity, driven through RotorPy's collective-thrust-and-attitude
interface (``cmd_ctatt``, its own on-board attitude loop).

Command mapping, per control period (u = [phi_c, theta_c, psi_c, w_c] held):

* attitude: the quaternion of ``R = Rz(psi) Rx(phi) Ry(theta)`` with
  ``phi = k_phi phi_c``, ``theta = k_theta theta_c``, ``psi = psi_c``: the
  rotation for which a thrust holding altitude gives exactly the model's
  commanded acceleration ``a*_xy`` (eq. 1), so that the gains and the
  convention are not themselves a mismatch; what differs is the rigid body;
* thrust: a vertical-velocity PI loop with the model's own proportional
  response, ``e = k_w w_c - v_z``, ``a_z* = e / tau_w + k_i integral(e)``,
  thrust ``m (g + a_z*) / max(R_33, 0.5)`` (tilt-compensated, nominal mass,
  clipped at the rotors' maximum). The proportional part is what eq. 1 says
  the vertical channel does; the integral (k_i = :data:`VERTICAL_INTEGRAL_GAIN`)
  is what any on-board velocity loop has, without which RotorPy's vertical drag
  (induced inflow, about 1.9 (m/s^2)/(m/s) for the Hummingbird) would leave
  the climb rate 25 % short and a heavier vehicle sinking. It is recomputed at
  each of ``substeps`` sub-periods from the true vertical velocity.

State seen by the sensor and the estimator, in the 11-entry layout of
:class:`~ccmpc.vehicles.AttitudeMultirotor`: a = RotorPy's dv/dt at the end of
the period (``statedot``), v, p, and the lagged sensor velocity s, a
first-order filter of RotorPy's horizontal velocity with time constant tau_s
(integrated exactly for a velocity linear over each sub-period). No process
noise is added: the rigid body is the mismatch. Cost: see docs/explanation/uncertain-world.md.
"""

from __future__ import annotations

import numpy as np

from ccmpc.errors import ScenarioError
from ccmpc.vehicles import AttitudeMultirotor

__all__ = [
    "ROTORPY_PERTURBED",
    "VERTICAL_INTEGRAL_GAIN",
    "RotorPyPlant",
    "perturbed_quad_params",
    "require_rotorpy",
]

#: RotorPy parameters that ``parameter_perturbation`` scales (the on-board thrust
#: loop keeps the nominal mass)
ROTORPY_PERTURBED = ("mass", "c_Dx", "c_Dy", "c_Dz", "k_d", "k_z", "tau_m")
#: integral gain k_i of the vertical-velocity loop (1/s^2): an integral time of
#: tau_w / (k_i tau_w^2) = 1 / (k_i tau_w), about 1 s
VERTICAL_INTEGRAL_GAIN = 3.0


def require_rotorpy():
    """RotorPy's Multirotor class and Hummingbird parameters, or a one-line
    ScenarioError saying how to install them."""
    try:
        from rotorpy.vehicles.hummingbird_params import quad_params
        from rotorpy.vehicles.multirotor import Multirotor
    except ImportError:
        raise ScenarioError(
            "plant 'rotorpy' needs the optional dependency rotorpy: "
            "pip install 'ccmpc[rotorpy]' (or pip install 'rotorpy>=3')"
        ) from None
    return Multirotor, quad_params


class RotorPyPlant:
    """RotorPy's rigid body behind the :class:`~ccmpc.components.Plant` protocol.

    Args:
        model: the controller's model (its gains, tau_w, k_w, tau_s define the
            command mapping and the sensor lag; default the paper's).
        x0: initial state in the model's 11-entry layout (hover at its position
            and velocity, level, rotors at hover speed).
        substeps: sub-periods per control period (thrust loop rate).
        quad_params: RotorPy parameter dict (default: the Hummingbird).
        factors: multiplicative factors for entries of :data:`ROTORPY_PERTURBED`.

    Attributes:
        wind: air velocity (m/s, 3, world frame) held over the next step, or None.
        body: RotorPy's state dict (x, v, q, w, wind, rotor_speeds).
    """

    def __init__(
        self,
        model: AttitudeMultirotor = AttitudeMultirotor(),  # noqa: B008 - frozen
        x0: np.ndarray | None = None,
        substeps: int = 1,
        quad_params: dict | None = None,
        factors: dict[str, float] | None = None,
    ) -> None:
        Multirotor, default_params = require_rotorpy()
        if not isinstance(model, AttitudeMultirotor):
            raise ScenarioError("plant 'rotorpy' flies the attitude-multirotor vehicle model only")
        params = dict(default_params if quad_params is None else quad_params)
        self.nominal_mass = float(params["mass"])
        for name, factor in (factors or {}).items():
            params[name] = params[name] * float(factor)
        self.model = model
        self.substeps = int(substeps)
        self.vehicle = Multirotor(params, control_abstraction="cmd_ctatt", aero=True)
        self.max_thrust = params["num_rotors"] * params["k_eta"] * params["rotor_speed_max"] ** 2
        layout = model.state
        self._a, self._v = layout.slice("acceleration"), layout.slice("velocity")
        self._p, self._s = layout.slice("position"), layout.slice("sensor_velocity")
        x0 = np.zeros(model.n_x) if x0 is None else np.asarray(x0, dtype=float)
        hover = np.sqrt(self.vehicle.mass * self.vehicle.g / (4 * self.vehicle.k_eta))
        self.body = {
            "x": x0[self._p].copy(),
            "v": x0[self._v].copy(),
            "q": np.array([0.0, 0.0, 0.0, 1.0]),
            "w": np.zeros(3),
            "wind": np.zeros(3),
            "rotor_speeds": np.full(4, hover),
        }
        self.wind: np.ndarray | None = None
        self.state = np.array(x0, dtype=float)
        self._climb_integral = 0.0  # integral of the climb-rate error (m)

    def attitude_command(self, u: np.ndarray) -> np.ndarray:
        """The commanded attitude quaternion [x, y, z, w] of u (see the module docs)."""
        from scipy.spatial.transform import Rotation

        m = self.model
        phi, theta, psi = m.roll_gain * u[0], m.pitch_gain * u[1], u[2]
        return Rotation.from_euler("ZXY", [psi, phi, theta]).as_quat()

    def thrust(self, w_c: float, h: float) -> float:
        """Collective thrust (N) of the vertical-velocity loop for the climb-rate
        command w_c (m/s) at the current body state, the integral advanced by h (s)."""
        from scipy.spatial.transform import Rotation

        m = self.model
        error = m.vertical_gain * w_c - self.body["v"][2]
        self._climb_integral += error * h
        a_z = error / m.vertical_time_constant + VERTICAL_INTEGRAL_GAIN * self._climb_integral
        r33 = Rotation.from_quat(self.body["q"]).as_matrix()[2, 2]
        thrust = self.nominal_mass * (m.gravity + a_z) / max(r33, 0.5)
        return float(np.clip(thrust, 0.0, self.max_thrust))

    def step(self, u: np.ndarray, duration: float) -> None:
        """Advance the rigid body over ``duration`` (s) with u held."""
        u = np.asarray(u, dtype=float)
        q_cmd = self.attitude_command(u)
        self.body["wind"] = np.zeros(3) if self.wind is None else np.asarray(self.wind, float)
        h = duration / self.substeps
        tau_s = self.model.sensor_time_constant
        decay = np.exp(-h / tau_s)
        s = self.state[self._s].copy()
        control = {}
        for _ in range(self.substeps):
            v0 = self.body["v"][:2].copy()
            control = {"cmd_thrust": self.thrust(u[3], h), "cmd_q": q_cmd}
            wind = self.body["wind"]
            self.body = self.vehicle.step(self.body, control, h)
            self.body["wind"] = wind
            v1 = self.body["v"][:2]
            s = decay * s + (1 - decay) * v0 + (v1 - v0) * (1 - tau_s * (1 - decay) / h)
        acceleration = self.vehicle.statedot(self.body, control, h)["vdot"]
        x = np.empty(self.model.n_x)
        x[self._a], x[self._v], x[self._p], x[self._s] = (
            acceleration,
            self.body["v"],
            self.body["x"],
            s,
        )
        self.state = x


def perturbed_quad_params(fraction: float, rng: np.random.Generator) -> dict[str, float]:
    """Factors ``1 + fraction U(-1, 1)`` for :data:`ROTORPY_PERTURBED` (one fixed-size
    draw)."""
    factors = 1.0 + fraction * rng.uniform(-1.0, 1.0, size=len(ROTORPY_PERTURBED))
    return dict(zip(ROTORPY_PERTURBED, factors.tolist(), strict=True))
