"""AutoGenU's hexacopter trajectory tracking, as a time-varying :class:`~ccmpc.ocp.OCP`.

State x = [X, Y, Z (m), phi, theta, psi (rad), and their six rates], input
u = six rotor thrusts (N). Parameters: m = 1.44 kg, l = 0.23 m, k = 1.6e-9,
Ixx = 0.0348, Iyy = 0.0459, Izz = 0.0977 kg m^2, gamma = 0.01, g = 9.80665
(AutoGenU's ``hexacopter`` example). Reference p_ref(t) = [sin 2t,
1 - cos 2t, 5 + 2 sin t] m with its derivative as velocity reference, zero
angles and rates; q = [1, 1, 1, 0.01, 0.01, 0, 0.01, 0.01, 0.01, 0.1, 0.1,
0.001], r = 0.01 on (u_i - m g / 6); 0.144 <= u_i <= 6 N (dummy weight 0.1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from ccmpc.ocp import OCP

__all__ = ["SETTINGS", "HexacopterParameters", "position_reference", "problem"]


@dataclass(frozen=True)
class HexacopterParameters:
    """Physical parameters (AutoGenU hexacopter example)."""

    mass: float = 1.44  # kg
    arm_length: float = 0.23  # m
    drag_coefficient: float = 1.6e-9  # k, N m / N
    ixx: float = 0.0348  # kg m^2
    iyy: float = 0.0459  # kg m^2
    izz: float = 0.0977  # kg m^2
    yaw_damping: float = 0.01  # gamma, N m s
    gravity: float = 9.80665  # m/s^2

    @property
    def hover_thrust(self) -> float:
        """Per-rotor thrust in hover, m g / 6 (N)."""
        return self.mass * self.gravity / 6.0


@dataclass(frozen=True)
class HexacopterSettings:
    """AutoGenU's solver settings for this example."""

    horizon: float = 1.0  # s
    alpha: float = 1.0  # 1/s (horizon grows from 0)
    steps: int = 50
    sampling_time: float = 1e-3  # s
    zeta: float = 1000.0  # 1/s
    kmax: int = 5
    duration: float = 10.0  # s


SETTINGS = HexacopterSettings()
Q = (1, 1, 1, 0.01, 0.01, 0, 0.01, 0.01, 0.01, 0.1, 0.1, 0.001)
R = 0.01
U_MIN, U_MAX = 0.144, 6.0  # N


def position_reference(t: float) -> tuple[np.ndarray, np.ndarray]:
    """Reference position (m) and velocity (m/s) at time t (s)."""
    p = np.array([np.sin(2 * t), 1 - np.cos(2 * t), 5 + 2 * np.sin(t)])
    v = np.array([2 * np.cos(2 * t), 2 * np.sin(2 * t), 2 * np.cos(t)])
    return p, v


def problem(params: HexacopterParameters = HexacopterParameters()) -> OCP:
    """The tracking OCP; time enters through the reference."""
    X, Y, Z, phi, theta, psi = sp.symbols("X Y Z phi theta psi")
    dX, dY, dZ, dphi, dtheta, dpsi = sp.symbols("dX dY dZ dphi dtheta dpsi")
    u = sp.symbols("u0:6")
    t = sp.Symbol("t")
    m, l, k = params.mass, params.arm_length, params.drag_coefficient
    ixx, iyy, izz, gam, g = params.ixx, params.iyy, params.izz, params.yaw_damping, params.gravity
    U1 = sum(u)
    U2 = l * (-u[0] / 2 - u[1] - u[2] / 2 + u[3] / 2 + u[4] + u[5] / 2)
    U3 = l * (sp.sqrt(3) / 2) * (-u[0] + u[2] + u[3] - u[5])
    U4 = k * (-u[0] + u[1] - u[2] + u[3] - u[4] + u[5]) - gam * dpsi
    cph, sph, cth, sth, cps, sps = (
        sp.cos(phi),
        sp.sin(phi),
        sp.cos(theta),
        sp.sin(theta),
        sp.cos(psi),
        sp.sin(psi),
    )
    f = sp.Matrix(
        [
            dX,
            dY,
            dZ,
            dphi,
            dtheta,
            dpsi,
            (cps * sth * cph + sps * sph) * U1 / m,
            (sps * sth * cph - cps * sph) * U1 / m,
            -g + cph * cth * U1 / m,
            ((iyy - izz) / ixx) * dtheta * dpsi + U2 / ixx,
            ((izz - ixx) / iyy) * dphi * dpsi + U3 / iyy,
            ((ixx - iyy) / izz) * dphi * dtheta + U4 / izz,
        ]
    )
    x = [X, Y, Z, phi, theta, psi, dX, dY, dZ, dphi, dtheta, dpsi]
    p_ref = [sp.sin(2 * t), 1 - sp.cos(2 * t), 5 + 2 * sp.sin(t)]
    v_ref = [sp.diff(e, t) for e in p_ref]
    x_ref = [*p_ref, 0, 0, 0, *v_ref, 0, 0, 0]
    err = [xi - ri for xi, ri in zip(x, x_ref, strict=True)]
    terminal = sum(sp.Rational(1, 2) * sp.Float(q) * e**2 for q, e in zip(Q, err, strict=True))
    hover = params.hover_thrust
    stage = terminal + sum(sp.Rational(1, 2) * R * (ui - hover) ** 2 for ui in u)
    return OCP(
        state=x,
        input=list(u),
        params=[],
        dynamics=f,
        stage_cost=stage,
        terminal_cost=terminal,
        time=t,
        input_bounds=[(U_MIN, U_MAX)] * 6,
        dummy_weight=0.1,
        name="hexacopter",
    )
