"""AutoGenU's cart-pole swing-up, as an :class:`~ccmpc.ocp.OCP`.

State x = [y (m), theta (rad), dy (m/s), dtheta (rad/s)], input u = [force (N)],
theta = 0 hanging down, pi upright. Parameters: m_c = 2 kg, m_p = 0.2 kg,
l = 0.5 m, g = 9.80665 m/s^2 (AutoGenU's ``cartpole`` example). Cost
L = 1/2 sum q_i (x_i - xref_i)^2 + 1/2 r u^2 with q = [2.5, 10, 0.01, 0.01],
r = 1, the same quadratic without u as terminal cost, xref = [0, pi, 0, 0],
and -15 <= u <= 15 N by a dummy input (weight 0.1).

Solver settings: T_f = 2 s, N = 100, T_s = 1 ms, zeta = 1000, kmax = 10 and
alpha = 1 (the horizon grows from zero), as in AutoGenU's ``cartpole.ipynb``.
With alpha = 0 (the full 2 s horizon from t = 0, starting from the zero-horizon
solution) the initial residual is ||F|| = 68 and the continuation diverged
between 1.2 s and 4 s for most kmax, even with exact linear solves; AutoGenU's
C++ loses the solution there too, and round-off decides whether the pole comes
up (docs/explanation/solver.md, "Single shooting and AutoGenU"), so alpha = 0
is not the default here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from ccmpc.ocp import OCP

__all__ = ["SETTINGS", "CartPoleParameters", "problem", "reference_dynamics"]


@dataclass(frozen=True)
class CartPoleParameters:
    """Physical parameters (AutoGenU cart-pole example)."""

    cart_mass: float = 2.0  # kg
    pole_mass: float = 0.2  # kg
    pole_length: float = 0.5  # m
    gravity: float = 9.80665  # m/s^2


@dataclass(frozen=True)
class CartPoleSettings:
    """AutoGenU's solver settings for this example."""

    horizon: float = 2.0  # s
    alpha: float = 1.0  # 1/s (horizon grows from 0, as AutoGenU's cartpole.ipynb)
    steps: int = 100
    sampling_time: float = 1e-3  # s
    zeta: float = 1000.0  # 1/s
    kmax: int = 10
    u_guess: float = 0.01  # N
    duration: float = 10.0  # s


SETTINGS = CartPoleSettings()
Q = (2.5, 10.0, 0.01, 0.01)
R = 1.0
X_REF = (0.0, np.pi, 0.0, 0.0)
U_MAX = 15.0  # N


def problem(params: CartPoleParameters = CartPoleParameters()) -> OCP:
    """The swing-up OCP (no run-time parameters)."""
    y, th, dy, dth = sp.symbols("y theta dy dtheta")
    u = sp.Symbol("u")
    mc, mp, l, g = params.cart_mass, params.pole_mass, params.pole_length, params.gravity
    s, c = sp.sin(th), sp.cos(th)
    den = mc + mp * s**2
    f = sp.Matrix(
        [
            dy,
            dth,
            (u + mp * s * (l * dth**2 + g * c)) / den,
            (-u * c - mp * l * dth**2 * c * s - (mc + mp) * g * s) / (l * den),
        ]
    )
    x = [y, th, dy, dth]
    err = [xi - ri for xi, ri in zip(x, (0, sp.pi, 0, 0), strict=True)]
    terminal = sum(sp.Rational(1, 2) * q * e**2 for q, e in zip(Q, err, strict=True))
    stage = terminal + sp.Rational(1, 2) * R * u**2
    return OCP(
        state=x,
        input=[u],
        params=[],
        dynamics=f,
        stage_cost=stage,
        terminal_cost=terminal,
        input_bounds=[(-U_MAX, U_MAX)],
        dummy_weight=0.1,
        name="cartpole",
    )


def reference_dynamics(
    x: np.ndarray, u: float, params: CartPoleParameters = CartPoleParameters()
) -> np.ndarray:
    """The same equations in NumPy, written out by hand (the tests' reference)."""
    mc, mp, l, g = params.cart_mass, params.pole_mass, params.pole_length, params.gravity
    _, th, dy, dth = x
    s, c = np.sin(th), np.cos(th)
    den = mc + mp * s * s
    return np.array(
        [
            dy,
            dth,
            (u + mp * s * (l * dth * dth + g * c)) / den,
            (-u * c - mp * l * dth * dth * c * s - (mc + mp) * g * s) / (l * den),
        ]
    )
