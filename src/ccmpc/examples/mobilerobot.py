"""AutoGenU's mobile robot among two circular obstacles, as a time-varying :class:`~ccmpc.ocp.OCP`.

Kinematic unicycle: state x = [X (m), Y (m), theta (rad)], input u = [V (m/s),
omega (rad/s)], dynamics dX = V cos(theta), dY = V sin(theta), dtheta = omega.
The robot tracks the reference X_ref(t) = v_ref t, Y_ref = 0, theta_ref = 0
(v_ref = 0.4 m/s) past two circular obstacles, centres (1, 0.25) m and
(2, -0.25) m, radius 0.5 m each, imposed as

    h_i = R_i^2 - (X - X_i)^2 - (Y - Y_i)^2 <= 0   (m^2)

by the semi-smooth Fischer-Burmeister function with eps = 0.01 for both rows.
Cost (AutoGenU's ``mobilerobot.ipynb``): terminal phi = 1/2 [q_1 (X - v_ref t)^2
+ q_2 Y^2 + q_3 theta^2] and stage L = phi + 1/2 [r_1 (V cos(theta) - v_ref)^2
+ r_2 omega^2] with q = [10, 1, 0.01], r = [0.1, 0.1]; -1 <= V <= 1 m/s and
-1 <= omega <= 1 rad/s by dummy inputs (weight 0.1) as in AutoGenU. (The
notebook also declares v_min, v_max = -0.5, 0.5 and w_min, w_max = -0.75, 0.75
but never uses them; its bounds are the +-1 ones used here.)

Solver settings of the notebook: T_f = 1.5 s fixed (alpha = 0), N = 50,
T_s = 1 ms, zeta = 1000 1/s, kmax = 10, initial guess [V, omega, mu_1, mu_2] =
[0.1, 0.1, 0.01, 0.01], x0 = 0, 10 s. AutoGenU runs this example with its
multiple-shooting solver; ccmpc's C/GMRES is single shooting.

Source: ohtsukalab/autogenu-jupyter, ``mobilerobot.ipynb`` and
``examples/cpp/mobilerobot`` (main.cpp, ocp.hpp).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from ccmpc.ocp import OCP

__all__ = [
    "SETTINGS",
    "MobileRobotParameters",
    "MobileRobotSettings",
    "obstacle_constraints",
    "problem",
    "reference",
]


@dataclass(frozen=True)
class MobileRobotParameters:
    """Problem data of AutoGenU's mobile-robot example (units in the comments)."""

    reference_speed: float = 0.4  # v_ref, m/s
    obstacles: tuple[tuple[float, float, float], ...] = (
        (1.0, 0.25, 0.5),  # (X_1, Y_1, R_1), m
        (2.0, -0.25, 0.5),  # (X_2, Y_2, R_2), m
    )
    q: tuple[float, float, float] = (10.0, 1.0, 0.01)  # weights on X (1/m^2), Y, theta
    r: tuple[float, float] = (0.1, 0.1)  # weights on V cos(theta) - v_ref and omega
    speed_bounds: tuple[float, float] = (-1.0, 1.0)  # V, m/s
    turn_rate_bounds: tuple[float, float] = (-1.0, 1.0)  # omega, rad/s
    dummy_weight: float = 0.1
    fb_epsilon: float = 0.01  # FB smoothing of both obstacle rows (AutoGenU fb_eps)


@dataclass(frozen=True)
class MobileRobotSettings:
    """AutoGenU's solver and simulation settings for this example."""

    horizon: float = 1.5  # s
    alpha: float = 0.0  # 1/s (fixed horizon)
    steps: int = 50
    sampling_time: float = 1e-3  # s
    zeta: float = 1000.0  # 1/s
    kmax: int = 10
    fd_epsilon: float = 1e-8
    u_guess: tuple[float, float] = (0.1, 0.1)  # [V (m/s), omega (rad/s)]
    multiplier_guess: tuple[float, float] = (0.01, 0.01)  # mu_1, mu_2 (1/m^2)
    init_tol: float = 1e-6
    init_max_iter: int = 50
    x0: tuple[float, float, float] = (0.0, 0.0, 0.0)
    duration: float = 10.0  # s


SETTINGS = MobileRobotSettings()


def reference(t: float, params: MobileRobotParameters = MobileRobotParameters()) -> np.ndarray:
    """The tracked state [v_ref t, 0, 0] at time t (s)."""
    return np.array([params.reference_speed * t, 0.0, 0.0])


def obstacle_constraints(
    x: np.ndarray, params: MobileRobotParameters = MobileRobotParameters()
) -> np.ndarray:
    """h_i = R_i^2 - |(X, Y) - c_i|^2 (m^2) of each obstacle; <= 0 is collision-free.

    ``x`` may be one state (3,) or a trajectory (K, 3); the result is (n_obs,) or (K, n_obs).
    """
    x = np.asarray(x, dtype=np.float64)
    pos = x[..., :2]
    return np.stack(
        [
            r * r - ((pos[..., 0] - cx) ** 2 + (pos[..., 1] - cy) ** 2)
            for cx, cy, r in params.obstacles
        ],
        axis=-1,
    )


def problem(
    params: MobileRobotParameters = MobileRobotParameters(), *, bound_method: str = "dummy"
) -> OCP:
    """The tracking OCP with the obstacle constraints; time enters through the reference.

    Args:
        params: the problem data.
        bound_method: how the input bounds are imposed: ``"dummy"`` (AutoGenU's
            dummy inputs) or ``"fb"`` (four more FB constraint rows, same eps).
    """
    X, Y, th = sp.symbols("X Y theta")
    V, w = sp.symbols("V omega")
    t = sp.Symbol("t")
    vref = sp.Float(params.reference_speed)
    q1, q2, q3 = (sp.Float(v) for v in params.q)
    r1, r2 = (sp.Float(v) for v in params.r)
    f = sp.Matrix([V * sp.cos(th), V * sp.sin(th), w])
    half = sp.Rational(1, 2)
    terminal = half * (q1 * (X - vref * t) ** 2 + q2 * Y**2 + q3 * th**2)
    stage = terminal + half * (r1 * (V * sp.cos(th) - vref) ** 2 + r2 * w**2)
    h = [
        sp.Float(r) ** 2 - (X - sp.Float(cx)) ** 2 - (Y - sp.Float(cy)) ** 2
        for cx, cy, r in params.obstacles
    ]
    return OCP(
        state=[X, Y, th],
        input=[V, w],
        params=[],
        dynamics=f,
        stage_cost=stage,
        terminal_cost=terminal,
        time=t,
        input_bounds=[params.speed_bounds, params.turn_rate_bounds],
        dummy_weight=params.dummy_weight,
        constraints=h,
        fb_epsilon=params.fb_epsilon,
        bound_method=bound_method,
        name="mobilerobot" if bound_method == "dummy" else f"mobilerobot_{bound_method}",
    )
