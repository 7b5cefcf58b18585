"""A vehicle model's dynamics f(x, u) as compiled code (through :mod:`ccmpc.ocp`'s
code generator, as a problem with no cost), for the plant and the Kalman filter.

It depends only on the model: whatever a controller does with its own OCP (for
example holding the yaw command at zero and leaving it out of its inputs), the
plant and the filter take the model's full input vector.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np
import sympy as sp

from ccmpc.vehicles.base import VehicleModel

__all__ = ["compiled_dynamics"]


@functools.lru_cache(maxsize=8)
def _module(model: VehicleModel):
    from ccmpc.ocp import OCP, compile_ocp

    x = model.state_symbols()
    u = model.input_symbols()
    f = model.dynamics(sp.Matrix(x), sp.Matrix(u))
    name = "uav_plant" if model.name == "attitude-multirotor" else model.name.replace("-", "_")
    ocp = OCP(x, u, [], f, sp.Integer(0), sp.Integer(0), name=name)
    return compile_ocp(ocp).module


def compiled_dynamics(model: VehicleModel) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """u, x -> dx/dt = f(x, u) (a new array each call)."""
    kernel = _module(model).dynamics
    out = np.empty(model.n_x)
    no_params = np.zeros(0)

    def derivative(x: np.ndarray, u: np.ndarray) -> np.ndarray:
        kernel(0.0, x, u, no_params, out)
        return out.copy()

    return derivative
