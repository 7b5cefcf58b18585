"""The per-UAV formation OCP (cost eqs. 6-8 + barrier + penalty) and its parameters.

Each UAV solves its own OCP (decentralised) over its vehicle model's dynamics.
Its run-time parameters form a declared, named layout
(:func:`formation_parameters`): ``t_now`` (s); the target ``p_ref`` (m) and its
velocity ``v_ref`` (m/s) at t_now, extrapolated linearly over the horizon; the
cubic coefficients of the UAV's own position covariance over the horizon
(``own_covariance``, 4 x 6); ``kappa`` = erfinv(1 - 2 delta) (a parameter, so
that a sweep over delta reuses one compiled problem); and for every obstacle
and every other UAV (``body<k>.*``, obstacles first): its estimated position
(m) and velocity (m/s) at t_now (predicted at constant velocity) and the cubic
of its position covariance (4 x 6). Inside the OCP the stage time is the OCP's
time symbol t, so ``tau = t - t_now`` and a body's predicted position is
``c + v tau``. The symbols and the packing both come from the one layout.

The collision terms are the avoidance method's
(:class:`~ccmpc.avoidance.terms.CollisionTerms`); both the relaxed barrier
l2 sum B(g) and the smooth penalty l1 sum P(g^P) of the safety ellipsoids are
shared by every MPC method. SymPy differentiates everything.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import sympy as sp

from ccmpc.avoidance.barrier import penalty, raw_inverse_square, relaxed_inverse_square
from ccmpc.avoidance.config import AvoidanceSettings, ControllerConfig
from ccmpc.avoidance.registry import get_method
from ccmpc.avoidance.terms import CollisionTerms
from ccmpc.errors import ProblemDefinitionError
from ccmpc.estimation.covariance import cubic_covariance
from ccmpc.estimation.predictor import BodyPrediction
from ccmpc.ocp import OCP
from ccmpc.vehicles import AttitudeMultirotor, VehicleModel
from ccmpc.vehicles.layout import Block, NamedLayout
from ccmpc.world.shapes import euler_to_world_to_body

__all__ = ["FormationParameters", "build_uav_ocp", "formation_parameters"]

_OWN = (("t_now", 1, "s"), ("p_ref", 3, "m"), ("v_ref", 3, "m/s"),
        ("own_covariance", 24, "m^2 (cubic in tau)"), ("kappa", 1, "-"))  # fmt: skip
#: the paper's vehicle (eq. 1 with the Bebop 2 parameters), the default everywhere
PAPER_VEHICLE = AttitudeMultirotor()
_BODY = (("position", 3, "m"), ("velocity", 3, "m/s"), ("covariance", 24, "m^2 (cubic in tau)"))


@dataclass(frozen=True)
class FormationParameters:
    """The named parameter layout of one UAV's OCP (obstacles first, then neighbours)."""

    n_obstacles: int
    n_neighbours: int
    layout: NamedLayout

    @property
    def size(self) -> int:
        return self.layout.size

    @property
    def n_bodies(self) -> int:
        return self.n_obstacles + self.n_neighbours

    def slice(self, name: str) -> slice:
        """Slice of a block: ``"p_ref"``, ``"kappa"``, ``"body0.position"``, ..."""
        return self.layout.slice(name)

    def pack(
        self,
        t_now: float,
        p_ref: np.ndarray,
        v_ref: np.ndarray,
        own_covariance: np.ndarray,
        bodies: Sequence[BodyPrediction],
        kappa: float = 0.0,
        out: np.ndarray | None = None,
    ) -> np.ndarray:
        """The parameter vector; ``kappa`` = erfinv(1 - 2 delta) (unused by methods
        that ignore the covariance)."""
        if len(bodies) != self.n_bodies:
            raise ProblemDefinitionError(
                f"{len(bodies)} bodies given, the OCP has {self.n_bodies} body slots"
            )
        values = {"t_now": t_now, "p_ref": p_ref, "v_ref": v_ref,
                  "own_covariance": own_covariance, "kappa": kappa}  # fmt: skip
        for k, body in enumerate(bodies):
            values[f"body{k}.position"] = body.position
            values[f"body{k}.velocity"] = body.velocity
            values[f"body{k}.covariance"] = body.covariance_poly
        return self.layout.pack(values, out)


@functools.cache
def formation_parameters(n_obstacles: int, n_neighbours: int) -> FormationParameters:
    """The layout for n_obstacles obstacles and n_neighbours other UAVs; the
    parameter symbols are named q0, q1, ... in layout order."""
    entries = list(_OWN)
    for k in range(n_obstacles + n_neighbours):
        entries += [(f"body{k}.{name}", size, unit) for name, size, unit in _BODY]
    blocks, offset = [], 0
    for name, size, unit in entries:
        blocks.append(Block(name, tuple(f"q{offset + i}" for i in range(size)), unit))
        offset += size
    return FormationParameters(n_obstacles, n_neighbours, NamedLayout(tuple(blocks)))


def _covariance_matrix(coeffs: Sequence[sp.Symbol], tau: sp.Expr) -> sp.Matrix:
    rows = [sp.Matrix([list(coeffs[6 * k : 6 * k + 6])]) for k in range(4)]
    xx, yy, zz, xy, xz, yz = cubic_covariance(rows, tau)
    return sp.Matrix([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def _shape_key(obstacle) -> tuple[tuple[float, ...], tuple[float, ...]]:
    return tuple(map(float, obstacle.axes)), tuple(map(float, obstacle.euler))


def build_uav_ocp(
    radius: float,
    neighbour_radii: Sequence[float],
    obstacles: Sequence,
    config: ControllerConfig,
    vehicle: VehicleModel = PAPER_VEHICLE,
) -> tuple[OCP, FormationParameters]:
    """The OCP of one UAV of ``radius`` (m) among others of ``neighbour_radii`` and
    the ``obstacles`` (anything with ``axes`` and ``euler``: only their shapes enter
    the OCP; their motion is a run-time parameter).

    Memoised per process: building the symbolic problem takes seconds and every
    run of a sweep needs the same ones.
    """
    shapes = tuple(_shape_key(o) for o in obstacles)
    return _build_cached(float(radius), tuple(map(float, neighbour_radii)), shapes, config, vehicle)


@functools.lru_cache(maxsize=32)
def _build_cached(
    radius: float,
    neighbour_radii: tuple[float, ...],
    shapes: tuple[tuple[tuple[float, ...], tuple[float, ...]], ...],
    config: ControllerConfig,
    vehicle: VehicleModel,
) -> tuple[OCP, FormationParameters]:
    avoidance, cost = config.avoidance, config.cost
    method = get_method(avoidance.method)
    if method.collision is None:
        raise ProblemDefinitionError(f"method {method.name!r} does not run on the formation MPC")
    x = vehicle.state_symbols()
    u_model = vehicle.input_symbols()
    held = _held_inputs(vehicle, config)
    held_index = {i for b in held for i in vehicle.input.indices(b)}
    dynamics = vehicle.dynamics(sp.Matrix(x), sp.Matrix(u_model))
    dynamics = dynamics.subs({u_model[i]: 0 for i in sorted(held_index)})
    inputs = tuple(s for i, s in enumerate(u_model) if i not in held_index)
    bounds = [b for i, b in enumerate(vehicle.input_bounds()) if i not in held_index]

    t = sp.Symbol("t")
    layout = formation_parameters(len(shapes), len(neighbour_radii))
    P = layout.layout.symbols()
    named = layout.layout.split(P)
    tau = t - named["t_now"][0]
    blocks = vehicle.state.split(x)
    barrier, pen = _avoidance_terms(
        method.collision, avoidance, blocks["position"], named, tau, radius, shapes, neighbour_radii
    )
    e_p = blocks["position"] - (named["p_ref"] + named["v_ref"] * tau)
    e_v = blocks["velocity"] - (named["v_ref"] if cost.track_frame_velocity else sp.zeros(3, 1))
    tracking = cost.q_position * (e_p.T * e_p)[0] + cost.q_velocity * (e_v.T * e_v)[0]
    if "acceleration" in vehicle.state:
        a = blocks["acceleration"]
        tracking += cost.q_acceleration * (a.T * a)[0]
    effort = sp.Integer(0)
    for name in vehicle.input.names:
        if name not in held:
            entries = [u_model[i] for i in vehicle.input.indices(name)]
            effort += getattr(cost, vehicle.input_weights[name]) * sum(e**2 for e in entries)
    stage = tracking + effort + avoidance.penalty_weight * pen + avoidance.barrier_weight * barrier
    terminal = cost.s_position * (e_p.T * e_p)[0] + cost.s_velocity * (e_v.T * e_v)[0]
    ocp = OCP(
        state=x,
        input=inputs,
        params=P,
        dynamics=dynamics,
        stage_cost=stage,
        terminal_cost=terminal,
        time=t,
        input_bounds=bounds,
        bound_method=config.bound_method,
        dummy_weight=config.dummy_weight,
        # named by the collision terms, so that methods sharing them (ccmpc and
        # deterministic-matched) share one compiled problem
        name=f"formation_{type(method.collision).__name__}_{vehicle.name}",
    )
    return ocp, layout


def _held_inputs(vehicle: VehicleModel, config: ControllerConfig) -> set[str]:
    """Input blocks held at 0 and left out of the OCP: with ``yaw_mode = "hold"`` the
    yaw (psi_c only rotates the commanded acceleration: held at 0 it is no spare
    actuator, and no dummy input sits next to its singular point)."""
    if config.yaw_mode != "hold":
        return set()
    return set(vehicle.holdable_inputs) & set(vehicle.input.names)


def _avoidance_terms(
    terms: CollisionTerms,
    avoidance: AvoidanceSettings,
    p: sp.Matrix,
    named: dict[str, sp.Matrix],
    tau: sp.Expr,
    radius: float,
    shapes: tuple[tuple[tuple[float, ...], tuple[float, ...]], ...],
    neighbour_radii: tuple[float, ...],
) -> tuple[sp.Expr, sp.Expr]:
    """(sum of barriers B(g), sum of penalties P(g^P)) over the obstacles and the other
    UAVs at the stage position p, with the method's g."""
    own_cov = _covariance_matrix(list(named["own_covariance"]), tau)
    kappa = named["kappa"][0]

    def barrier_of(g: sp.Expr) -> sp.Expr:
        if avoidance.barrier_form == "raw":
            return raw_inverse_square(g)
        return relaxed_inverse_square(g, avoidance.barrier_g_min)

    def penalty_of(d: sp.Matrix, omega_safe: sp.Matrix) -> sp.Expr:
        g_p = 1 - (d.T * omega_safe * d)[0]
        return penalty(g_p, avoidance.penalty_form, avoidance.penalty_sharpness)

    def body(k: int) -> tuple[sp.Matrix, sp.Matrix]:
        c = named[f"body{k}.position"] + named[f"body{k}.velocity"] * tau
        cov = own_cov + _covariance_matrix(list(named[f"body{k}.covariance"]), tau)
        return p - c, cov

    barrier = sp.Integer(0)
    pen = sp.Integer(0)
    for k, (axes, euler) in enumerate(shapes):
        d, cov = body(k)
        R = sp.Matrix(euler_to_world_to_body(euler))
        barrier += barrier_of(terms.obstacle(d, R, np.asarray(axes), radius, cov, kappa, avoidance))
        margins = zip(np.asarray(axes), avoidance.obstacle_safety_margin, strict=True)
        pen += penalty_of(d, R.T * sp.diag(*[1 / sp.Float(radius + ax + m) ** 2
                                             for ax, m in margins]) * R)  # fmt: skip
    for j, r_j in enumerate(neighbour_radii):
        d, cov = body(len(shapes) + j)
        barrier += barrier_of(terms.neighbour(d, radius + r_j, cov, kappa, avoidance))
        pen += penalty_of(d, sp.diag(*[1 / sp.Float(radius + r_j + m) ** 2
                                       for m in avoidance.uav_safety_margin]))  # fmt: skip
    return barrier, pen
