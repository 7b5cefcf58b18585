"""An 11-state, 4-input UAV tracking problem (the solver benchmark's "UAV-sized" case).

The paper's attitude-command model (:mod:`ccmpc.vehicles.multirotor`) tracking a target
position given as a run-time parameter, with quadratic state and input weights
and the model's input bounds (4 dummy inputs). It has the size of the formation
controller's OCP without its collision terms.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from ccmpc.ocp import OCP
from ccmpc.vehicles import AttitudeMultirotor

__all__ = ["SETTINGS", "problem"]


@dataclass(frozen=True)
class UAVTrackingSettings:
    """Solver settings of the paper (4.1): T = 1 s, N = 100, Ts = 10 ms."""

    horizon: float = 1.0  # s
    # 1/s: the horizon grows from 0 (alpha = 0 diverged, see docs/explanation/solver.md)
    alpha: float = 1.0
    steps: int = 100
    sampling_time: float = 0.01  # s
    zeta: float = 100.0  # 1/s
    kmax: int = 10


SETTINGS = UAVTrackingSettings()
Q_POSITION = 1.0
Q_VELOCITY = 0.5
Q_ACCELERATION = 0.01
R_INPUT = (1.0, 1.0, 50.0, 0.5)  # phi_c, theta_c, psi_c (heavy: no spare actuator), w_c


def problem(params: AttitudeMultirotor | None = None) -> OCP:
    """Tracking OCP; the params are the target position (3, m)."""
    params = AttitudeMultirotor() if params is None else params
    x = params.state_symbols()
    u = params.input_symbols()
    blocks = params.state.split(x)
    target = sp.symbols("target_x target_y target_z")
    f = params.dynamics(x, u)
    e_p = [p - target[k] for k, p in enumerate(blocks["position"])]
    terminal = (
        Q_POSITION * sum(e**2 for e in e_p)
        + Q_VELOCITY * sum(v**2 for v in blocks["velocity"])
        + Q_ACCELERATION * sum(a**2 for a in blocks["acceleration"])
    ) / 2
    stage = terminal + sum(r * ui**2 for r, ui in zip(R_INPUT, u, strict=True)) / 2
    return OCP(
        state=x,
        input=u,
        params=target,
        dynamics=f,
        stage_cost=stage,
        terminal_cost=terminal,
        input_bounds=params.input_bounds(),
        dummy_weight=0.01,
        name="uav_tracking",
    )
