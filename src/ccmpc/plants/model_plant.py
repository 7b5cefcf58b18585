"""The paper's attitude-command model (eq. 1) as the true plant, integrated by RK4.

The plant compiles the model's dynamics on its own (through :mod:`ccmpc.ocp`'s
code generator, a problem with no cost), so that it never depends on how a
controller states its OCP: the controller may, for example, hold the yaw
command at zero and leave it out of its inputs, while the plant always takes
the full input ``[phi_c, theta_c, psi_c (rad), w_c (m/s)]``.
"""

from __future__ import annotations

import functools

import numpy as np
import sympy as sp

from ccmpc.ocp import OCP, compile_ocp
from ccmpc.uav.model import UAVParameters, uav_dynamics

__all__ = ["ModelPlant"]


@functools.lru_cache(maxsize=8)
def _compiled_model(params: UAVParameters):
    x = sp.symbols("ax ay az vx vy vz px py pz sx sy")
    u = sp.symbols("phi_c theta_c psi_c w_c")
    ocp = OCP(x, u, [], uav_dynamics(x, u, params), sp.Integer(0), sp.Integer(0), name="uav_plant")
    return compile_ocp(ocp)


class ModelPlant:
    """RK4 integration of eq. 1 with the input held (states and inputs as in the model)."""

    def __init__(self, params: UAVParameters = UAVParameters()) -> None:
        self.params = params
        self._dynamics = _compiled_model(params).module.dynamics
        self._out = np.empty(11)
        self._no_params = np.zeros(0)
        self._zero_state = np.zeros(11)

    def derivative(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """dx/dt = f(x, u) (a new array)."""
        self._dynamics(0.0, x, u, self._no_params, self._out)
        return self._out.copy()

    def forcing(self, u: np.ndarray) -> np.ndarray:
        """f(0, u): the input's contribution to dx/dt of the model (linear in x)."""
        return self.derivative(self._zero_state, u)

    def step(self, x: np.ndarray, u: np.ndarray, h: float) -> np.ndarray:
        """One classical Runge-Kutta step of length h (s), u held."""
        k1 = self.derivative(x, u)
        k2 = self.derivative(x + 0.5 * h * k1, u)
        k3 = self.derivative(x + 0.5 * h * k2, u)
        k4 = self.derivative(x + h * k3, u)
        return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
