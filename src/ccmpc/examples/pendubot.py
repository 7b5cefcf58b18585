"""AutoGenU's pendubot swing-up, as an :class:`~ccmpc.ocp.OCP`.

A two-link arm with a motor at the shoulder only. State x = [theta_1, theta_2
(rad), dtheta_1, dtheta_2 (rad/s)], theta_1 the shoulder angle from the
hanging-down position, theta_2 the elbow angle relative to link 1; input
u = [shoulder torque (N m)]. Parameters (AutoGenU's ``pendubot`` example):
m_1 = 0.2 kg, m_2 = 0.7 kg, l_1 = 0.3 m (shoulder to elbow), d_1 = 0.15 m,
d_2 = 0.257 m (joint to centre of mass), J_1 = 0.006 kg m^2, J_2 = 0.051 kg m^2
(about the centres of mass), g = 9.80665 m/s^2 (l_2 = 0.3 m only draws the arm).

Goal x_ref = [pi, 0, 0, 0] (both links upright). Cost
L = 1/2 sum q_i (x_i - xref_i)^2 + 1/2 r u^2 with q = [1, 1, 0.1, 0.1],
r = 0.1, terminal cost with q_terminal = q, and -5 <= u <= 5 N m by a dummy
input (weight 0.1). Solver settings of ``pendubot.ipynb``: T_f = 1 s fixed
(alpha = 0), N = 50, T_s = 1 ms, zeta = 1000 1/s, kmax = 5, u_guess = 0.01,
x0 = 0, 10 s (AutoGenU runs it with its multiple-shooting solver).

The equations of motion are derived here from the Lagrangian by SymPy
(M(q) ddq + dM/dt dq - dT/dq + dV/dq = [u, 0]). They are *not* AutoGenU's
typed-in expressions: those do not conserve the energy of this arm at u = 0
(in a check of ours it rose from -1.40 J to +1.53 J within 5 s from
x = [1, 0.5, 0, 0]), and the first row, ddtheta_1 = (u - c_1 - g_1) / M_11,
leaves out the coupling -M_12 ddtheta_2 / M_11. Parameters, cost, bounds and
settings are AutoGenU's.

Source: ohtsukalab/autogenu-jupyter, ``pendubot.ipynb`` and
``examples/cpp/pendubot`` (main.cpp, ocp.hpp).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from ccmpc.ocp import OCP

__all__ = [
    "SETTINGS",
    "X_REF",
    "PendubotParameters",
    "PendubotSettings",
    "energy",
    "problem",
    "reference_dynamics",
]


@dataclass(frozen=True)
class PendubotParameters:
    """Physical parameters and cost weights (AutoGenU pendubot example)."""

    m1: float = 0.2  # kg, link 1
    m2: float = 0.7  # kg, link 2
    l1: float = 0.3  # m, shoulder to elbow
    l2: float = 0.3  # m, length of link 2 (drawing only)
    d1: float = 0.15  # m, shoulder to centre of mass of link 1
    d2: float = 0.257  # m, elbow to centre of mass of link 2
    J1: float = 0.006  # kg m^2, link 1 about its centre of mass
    J2: float = 0.051  # kg m^2, link 2 about its centre of mass
    gravity: float = 9.80665  # m/s^2
    q: tuple[float, float, float, float] = (1.0, 1.0, 0.1, 0.1)
    q_terminal: tuple[float, float, float, float] = (1.0, 1.0, 0.1, 0.1)
    r: float = 0.1
    torque_bounds: tuple[float, float] = (-5.0, 5.0)  # N m
    dummy_weight: float = 0.1


@dataclass(frozen=True)
class PendubotSettings:
    """AutoGenU's solver and simulation settings for this example."""

    horizon: float = 1.0  # s
    alpha: float = 0.0  # 1/s (fixed horizon)
    steps: int = 50
    sampling_time: float = 1e-3  # s
    zeta: float = 1000.0  # 1/s
    kmax: int = 5
    fd_epsilon: float = 1e-8
    u_guess: float = 0.01  # N m
    init_tol: float = 1e-6
    init_max_iter: int = 50
    duration: float = 10.0  # s


SETTINGS = PendubotSettings()
X_REF = (np.pi, 0.0, 0.0, 0.0)


def _mass_terms(q1, q2, p: PendubotParameters, cos):
    """M_11, M_12, M_22 of the arm (kg m^2); ``cos`` is sympy's or numpy's."""
    m1, m2, l1, d1, d2, J1, J2 = p.m1, p.m2, p.l1, p.d1, p.d2, p.J1, p.J2
    c2 = cos(q2)
    m11 = m1 * d1**2 + J1 + m2 * (l1**2 + d2**2 + 2 * l1 * d2 * c2) + J2
    m12 = m2 * (d2**2 + l1 * d2 * c2) + J2
    m22 = m2 * d2**2 + J2
    return m11, m12, m22


def problem(params: PendubotParameters = PendubotParameters()) -> OCP:
    """The swing-up OCP (no run-time parameters); dynamics from the Lagrangian."""
    q1, q2, w1, w2 = sp.symbols("theta1 theta2 dtheta1 dtheta2")
    u = sp.Symbol("tau")
    p = params
    q = sp.Matrix([q1, q2])
    dq = sp.Matrix([w1, w2])
    # centres of mass, theta_1 = 0 hanging down
    c1 = p.d1 * sp.Matrix([sp.sin(q1), -sp.cos(q1)])
    c2 = p.l1 * sp.Matrix([sp.sin(q1), -sp.cos(q1)]) + p.d2 * sp.Matrix(
        [sp.sin(q1 + q2), -sp.cos(q1 + q2)]
    )
    v1, v2 = c1.jacobian(q) * dq, c2.jacobian(q) * dq
    kinetic_cartesian = sp.Rational(1, 2) * (
        p.m1 * v1.dot(v1) + p.J1 * w1**2 + p.m2 * v2.dot(v2) + p.J2 * (w1 + w2) ** 2
    )
    potential = p.gravity * (p.m1 * c1[1] + p.m2 * c2[1])
    mass = sp.hessian(kinetic_cartesian, dq).applyfunc(lambda e: sp.trigsimp(sp.expand(e)))
    # T = 1/2 dq^T M(q) dq with the simplified M (depends on cos(theta_2) only)
    kinetic = sp.expand((dq.T * mass * dq)[0, 0] / 2)
    mass_dot = sum((sp.diff(mass, qk) * wk for qk, wk in zip(q, dq, strict=True)), sp.zeros(2, 2))
    grad_t = sp.Matrix([sp.diff(kinetic, qk) for qk in q])
    grad_v = sp.Matrix([sp.diff(potential, qk) for qk in q])
    rhs = sp.Matrix([u, 0]) - mass_dot * dq + grad_t - grad_v
    det = sp.expand(mass.det())
    ddq = (mass.adjugate() * rhs) / det
    f = sp.Matrix([w1, w2, ddq[0], ddq[1]])

    x = [q1, q2, w1, w2]
    err = [xi - ri for xi, ri in zip(x, (sp.pi, 0, 0, 0), strict=True)]
    half = sp.Rational(1, 2)
    terminal = sum(
        (half * sp.Float(qi) * e**2 for qi, e in zip(p.q_terminal, err, strict=True)),
        sp.Integer(0),
    )
    stage = (
        sum((half * sp.Float(qi) * e**2 for qi, e in zip(p.q, err, strict=True)), sp.Integer(0))
        + half * sp.Float(p.r) * u**2
    )
    return OCP(
        state=x,
        input=[u],
        params=[],
        dynamics=f,
        stage_cost=stage,
        terminal_cost=terminal,
        input_bounds=[p.torque_bounds],
        dummy_weight=p.dummy_weight,
        name="pendubot",
    )


def reference_dynamics(
    x: np.ndarray, u: float, params: PendubotParameters = PendubotParameters()
) -> np.ndarray:
    """The arm's equations in NumPy, written out in mass-matrix form (test reference).

    M(q) ddq + h(q, dq) + G(q) = [u, 0] with h_1 = -m_2 l_1 d_2 sin(q_2)
    (2 dq_1 dq_2 + dq_2^2), h_2 = m_2 l_1 d_2 sin(q_2) dq_1^2,
    G_1 = g (m_1 d_1 + m_2 l_1) sin q_1 + g m_2 d_2 sin(q_1 + q_2),
    G_2 = g m_2 d_2 sin(q_1 + q_2).
    """
    p = params
    q1, q2, w1, w2 = x
    m11, m12, m22 = _mass_terms(q1, q2, p, np.cos)
    k = p.m2 * p.l1 * p.d2 * np.sin(q2)
    g = p.gravity
    h1 = -k * (2 * w1 * w2 + w2 * w2)
    h2 = k * w1 * w1
    g1 = g * (p.m1 * p.d1 + p.m2 * p.l1) * np.sin(q1) + g * p.m2 * p.d2 * np.sin(q1 + q2)
    g2 = g * p.m2 * p.d2 * np.sin(q1 + q2)
    ddq = np.linalg.solve(np.array([[m11, m12], [m12, m22]]), [u - h1 - g1, -h2 - g2])
    return np.array([w1, w2, ddq[0], ddq[1]])


def energy(x: np.ndarray, params: PendubotParameters = PendubotParameters()) -> float:
    """Kinetic plus potential energy (J), zero potential at the shoulder height."""
    p = params
    q1, q2, w1, w2 = x
    m11, m12, m22 = _mass_terms(q1, q2, p, np.cos)
    kinetic = 0.5 * (m11 * w1 * w1 + 2 * m12 * w1 * w2 + m22 * w2 * w2)
    potential = -p.gravity * (
        (p.m1 * p.d1 + p.m2 * p.l1) * np.cos(q1) + p.m2 * p.d2 * np.cos(q1 + q2)
    )
    return float(kinetic + potential)
