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

With *slots* (:mod:`ccmpc.avoidance.neighbourhood`, docs/explanation/neighbourhoods.md)
each body block also carries the body itself: an activity ``weight`` (1: the
slot holds a body, 0: it is empty and adds exactly 0 to the cost and to every
derivative), and for obstacle slots its semi-axes ``axes`` (m) and rotation
``rotation`` (world -> body, 3 x 3 row-major), for UAV slots its ``radius``
(m). The generated code then takes any obstacle and any UAV in any slot, and
its size depends on the slot counts only, not on the team.

The collision terms are the avoidance method's
(:class:`~ccmpc.avoidance.terms.CollisionTerms`); both the relaxed barrier
l2 sum B(g) and the smooth penalty l1 sum P(g^P) of the safety ellipsoids are
shared by every MPC method. SymPy differentiates everything.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from typing import Any, cast

import numpy as np
import sympy as sp

from ccmpc.avoidance.barrier import penalty, raw_inverse_square, relaxed_inverse_square
from ccmpc.avoidance.config import AvoidanceSettings, ControllerConfig, CostWeights
from ccmpc.avoidance.parameter_packing import (
    NO_SHAPES,
    OWN_BLOCKS,
    PackingIndex,
    stacked_bodies,
    write_parameters,
)
from ccmpc.avoidance.registry import get_method
from ccmpc.avoidance.terms import CollisionTerms, constant
from ccmpc.errors import ProblemDefinitionError
from ccmpc.estimation.covariance import cubic_covariance
from ccmpc.estimation.predictor import BodyPrediction, StackedPredictions
from ccmpc.ocp import OCP
from ccmpc.ocp.eager import kernel_array
from ccmpc.vehicles import AttitudeMultirotor, VehicleModel
from ccmpc.vehicles.layout import Block, NamedLayout
from ccmpc.world.shapes import euler_to_world_to_body

__all__ = ["INACTIVE_SLOT", "FormationParameters", "Slot", "build_uav_ocp", "formation_parameters"]

_OWN = (("t_now", 1, "s"), ("p_ref", 3, "m"), ("v_ref", 3, "m/s"),
        ("own_covariance", 24, "m^2 (cubic in tau)"), ("kappa", 1, "-"))  # fmt: skip
#: the paper's vehicle (eq. 1 with the Bebop 2 parameters), the default everywhere
PAPER_VEHICLE = AttitudeMultirotor()
_BODY = (("position", 3, "m"), ("velocity", 3, "m/s"), ("covariance", 24, "m^2 (cubic in tau)"))
#: the extra blocks of a slot (an obstacle slot, a UAV slot)
_OBSTACLE_SLOT = (("weight", 1, "-"), ("axes", 3, "m"), ("rotation", 9, "-"))
_NEIGHBOUR_SLOT = (("weight", 1, "-"), ("radius", 1, "m"))


@dataclass(frozen=True)
class Slot:
    """What one slot of a slotted OCP holds (see the module docs).

    Attributes:
        body: the body's prediction.
        weight: 1 (active) or 0 (empty slot).
        axes: (3,) semi-axes (m), obstacle slots.
        rotation: (3, 3) world -> body rotation, obstacle slots.
        radius: the UAV's radius (m), UAV slots.
    """

    body: BodyPrediction
    weight: float = 1.0
    axes: np.ndarray = dataclass_field(default_factory=lambda: np.ones(3))
    rotation: np.ndarray = dataclass_field(default_factory=lambda: np.eye(3))
    radius: float = 0.1


#: an empty slot: weight 0, a unit body 1 km away at rest with a small covariance (only
#: the weight matters: the numbers merely keep the term finite, so that 0 x term is 0)
INACTIVE_SLOT = Slot(
    BodyPrediction(np.full(3, 1e3), np.zeros(3), np.pad(np.full((1, 3), 1e-4), ((0, 3), (0, 3)))),
    weight=0.0,
)
#: an empty slot's values (INACTIVE_SLOT's) as :func:`write_parameters` reads them:
#: position (3), velocity (3), covariance cubic (24), axes (3), rotation (9, row-major),
#: radius (1)
_EMPTY_SLOT = np.concatenate([
    np.ravel(INACTIVE_SLOT.body.position), np.ravel(INACTIVE_SLOT.body.velocity),
    np.ravel(INACTIVE_SLOT.body.covariance_poly), np.ravel(INACTIVE_SLOT.axes),
    np.ravel(INACTIVE_SLOT.rotation), [INACTIVE_SLOT.radius],
]).astype(float)  # fmt: skip


@dataclass(frozen=True)
class FormationParameters:
    """The named parameter layout of one UAV's OCP (obstacles first, then neighbours)."""

    n_obstacles: int
    n_neighbours: int
    layout: NamedLayout
    slotted: bool = False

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
        """The parameter vector of the full layout (a new one, or ``out``): ``bodies``
        one per body block, a list or a StackedPredictions; ``kappa`` =
        erfinv(1 - 2 delta) (unused by methods that ignore the covariance).

        Raises:
            ProblemDefinitionError: a slotted layout (use :meth:`pack_slots`), or a
                body count that is not the layout's.
        """
        if self.slotted:
            raise ProblemDefinitionError("a slotted layout is packed by pack_slots")
        stacked = stacked_bodies(bodies)
        self._check_count(stacked)
        return self.write(t_now, p_ref, v_ref, own_covariance, stacked, self._identity,
                          kappa, self._unit_weights, NO_SHAPES, out)  # fmt: skip

    def pack_slots(
        self,
        t_now: float,
        p_ref: np.ndarray,
        v_ref: np.ndarray,
        own_covariance: np.ndarray,
        slots: Sequence[Slot],
        kappa: float = 0.0,
        out: np.ndarray | None = None,
    ) -> np.ndarray:
        """The parameter vector of a slotted layout: ``slots`` holds one :class:`Slot`
        per body slot (obstacle slots first; :data:`INACTIVE_SLOT` for empty ones)."""
        if not self.slotted:
            raise ProblemDefinitionError("pack_slots needs a slotted layout")
        self._check_count(slots)
        n_o = self.n_obstacles
        shapes = (
            np.array([s.axes for s in slots[:n_o]], dtype=float).reshape(n_o, 3),
            np.array([s.rotation for s in slots[:n_o]], dtype=float).reshape(n_o, 9),
            np.array([s.radius for s in slots[n_o:]], dtype=float).reshape(-1),
        )
        weights = np.array([s.weight for s in slots], dtype=float).reshape(-1)
        bodies = stacked_bodies([s.body for s in slots])
        return self.write(t_now, p_ref, v_ref, own_covariance, bodies, self._identity, kappa,
                          weights, shapes, out)  # fmt: skip

    def write(
        self,
        t_now: float,
        p_ref: np.ndarray,
        v_ref: np.ndarray,
        own_covariance: np.ndarray,
        bodies: StackedPredictions,
        assignment: np.ndarray,
        kappa: float,
        weights: np.ndarray,
        shapes: tuple[np.ndarray, np.ndarray, np.ndarray],
        out: np.ndarray | None = None,
    ) -> np.ndarray:
        """The one packing route (a new vector, or ``out``): every body block k takes
        the body ``assignment[k]`` (-1: an empty slot) of ``bodies`` (as
        :func:`~ccmpc.avoidance.parameter_packing.stacked_bodies` gives them); a
        slotted layout also its weight (``weights`` (n,)) and its shape (``shapes``:
        axes (n_o, 3) m, rotations (n_o, 9) row-major, UAV radii (n_u,) m, in the
        bodies' order; :data:`~ccmpc.avoidance.parameter_packing.NO_SHAPES` for the
        full layout). p_ref (m), v_ref (m/s): the reference at t_now (s)."""
        index = self.index
        vector = np.empty(index.size) if out is None else out
        axes, rotations, radii = shapes
        n = bodies.positions.shape[0]
        write_parameters(
            vector, index.own, index.bodies, index.n_obstacle_blocks, axes.shape[0],
            float(t_now), kernel_array(p_ref), kernel_array(v_ref),
            kernel_array(own_covariance).reshape(-1), float(kappa), bodies.positions,
            bodies.velocities, bodies.covariance_polys.reshape(n, 24), weights, assignment,
            axes, rotations, radii, _EMPTY_SLOT,
        )  # fmt: skip
        return vector

    def write_call(
        self, assignment: np.ndarray | None = None, n_bodies: int | None = None
    ) -> tuple[object, tuple]:
        """The compiled kernel :meth:`write` calls, with arguments of the types it passes
        (placeholder values) for ``n_bodies`` bodies (default: one per block) and an
        ``assignment`` (default: body k in block k), for
        :func:`~ccmpc.ocp.eager.compile_calls`."""
        assignment = self._identity if assignment is None else assignment
        n_bodies = self.n_bodies if n_bodies is None else n_bodies
        index, three, rows = self.index, np.zeros(3), np.zeros((n_bodies, 3))
        return (write_parameters, (
            np.empty(index.size), index.own, index.bodies, index.n_obstacle_blocks, 0, 0.0,
            three, three, np.zeros(24), 0.0, rows, rows, np.zeros((n_bodies, 24)),
            np.ones(n_bodies), assignment, *NO_SHAPES, _EMPTY_SLOT,
        ))  # fmt: skip

    @functools.cached_property
    def index(self) -> PackingIndex:
        """Where :meth:`write` puts each block (first indices, -1 for absent blocks)."""
        start = self.layout.index
        own = np.array([start(name) for name in OWN_BLOCKS], dtype=np.int64)
        bodies = np.full((self.n_bodies, 6), -1, dtype=np.int64)
        for k in range(self.n_bodies):
            names = ["position", "velocity", "covariance"]
            if self.slotted:
                extra = _OBSTACLE_SLOT if k < self.n_obstacles else _NEIGHBOUR_SLOT
                names += [name for name, _, _ in extra]
            bodies[k, : len(names)] = [start(f"body{k}.{name}") for name in names]
        return PackingIndex(own, bodies, self.n_obstacles, self.layout.size)

    @functools.cached_property
    def _identity(self) -> np.ndarray:
        """Body k in block k."""
        return np.arange(self.n_bodies, dtype=np.int64)

    @functools.cached_property
    def _unit_weights(self) -> np.ndarray:
        return np.ones(self.n_bodies)

    def _check_count(self, bodies: Sequence[object]) -> None:
        if len(bodies) != self.n_bodies:
            raise ProblemDefinitionError(
                f"{len(bodies)} bodies given, the OCP has {self.n_bodies} body slots"
            )


@functools.cache
def formation_parameters(
    n_obstacles: int, n_neighbours: int, slotted: bool = False
) -> FormationParameters:
    """The layout for n_obstacles obstacles and n_neighbours other UAVs (or that many
    slots of each, ``slotted``); the parameter symbols are named q0, q1, ... in
    layout order."""
    entries = list(_OWN)
    for k in range(n_obstacles + n_neighbours):
        entries += [(f"body{k}.{name}", size, unit) for name, size, unit in _BODY]
        if slotted:
            extra = _OBSTACLE_SLOT if k < n_obstacles else _NEIGHBOUR_SLOT
            entries += [(f"body{k}.{name}", size, unit) for name, size, unit in extra]
    blocks, offset = [], 0
    for name, size, unit in entries:
        blocks.append(Block(name, tuple(f"q{offset + i}" for i in range(size)), unit))
        offset += size
    return FormationParameters(n_obstacles, n_neighbours, NamedLayout(tuple(blocks)), slotted)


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
    slots: tuple[int, int] | None = None,
) -> tuple[OCP, FormationParameters]:
    """The OCP of one UAV of ``radius`` (m) among others of ``neighbour_radii`` and
    the ``obstacles`` (anything with ``axes`` and ``euler``: only their shapes enter
    the OCP; their motion is a run-time parameter).

    ``slots = (K, K')``: instead, K obstacle slots and K' UAV slots whose bodies
    (shapes and radii included) are run-time parameters; ``neighbour_radii`` and
    ``obstacles`` are then not used.

    Memoised per process: building the symbolic problem takes seconds and every
    run of a sweep needs the same ones.
    """
    if slots is not None:
        n_obstacles, n_neighbours = (int(n) for n in slots)
        if n_obstacles < 0 or n_neighbours < 0:
            raise ProblemDefinitionError(f"slot counts must be >= 0, got {slots}")
        return _build_cached(float(radius), n_neighbours, n_obstacles, config, vehicle)
    shapes = tuple(_shape_key(o) for o in obstacles)
    return _build_cached(float(radius), tuple(map(float, neighbour_radii)), shapes, config, vehicle)


@functools.lru_cache(maxsize=32)
def _build_cached(
    radius: float,
    neighbour_radii: tuple[float, ...] | int,
    shapes: tuple[tuple[tuple[float, ...], tuple[float, ...]], ...] | int,
    config: ControllerConfig,
    vehicle: VehicleModel,
) -> tuple[OCP, FormationParameters]:
    """The OCP; ``shapes`` and ``neighbour_radii`` as numbers: that many slots."""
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
    slotted = isinstance(shapes, int)
    if isinstance(shapes, int):
        layout = formation_parameters(shapes, cast(int, neighbour_radii), slotted=True)
    else:
        layout = formation_parameters(len(shapes), len(cast(tuple, neighbour_radii)))
    P = layout.layout.symbols()
    named = layout.layout.split(P)
    tau = t - named["t_now"][0]
    blocks = vehicle.state.split(x)
    barrier, pen = _avoidance_terms(
        method.collision, avoidance, (blocks["position"], blocks["velocity"]), named, tau,
        radius, shapes, neighbour_radii,
    )  # fmt: skip
    tracking, terminal = _tracking_costs(vehicle, cost, blocks, named, tau)
    effort = _effort_cost(vehicle, cost, u_model, held)
    stage = tracking + effort + avoidance.penalty_weight * pen + avoidance.barrier_weight * barrier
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
        name=f"formation_{type(method.collision).__name__}_{vehicle.name}"
        + (f"_slots{layout.n_obstacles}x{layout.n_neighbours}" if slotted else ""),
        # the slots' shapes, rotations and covariances are parameters: their terms
        # are a fifth of the stage gradients, computed once per stage and step
        # instead of in every sweep (17 % of a 3 x 4 update, docs/explanation/solver.md); the
        # full OCP's compiled-in shapes leave too little to gain (1 %)
        precompute_parameter_terms=slotted,
    )
    return ocp, layout


def _tracking_costs(
    vehicle: VehicleModel,
    cost: CostWeights,
    blocks: dict[str, sp.Matrix],
    named: dict[str, sp.Matrix],
    tau: sp.Expr,
) -> tuple[sp.Expr, sp.Expr]:
    """(stage tracking cost, terminal cost) of the state's ``blocks`` against the
    reference of the ``named`` parameters, extrapolated over ``tau`` (s)."""
    e_p = blocks["position"] - (named["p_ref"] + named["v_ref"] * tau)
    e_v = blocks["velocity"] - (named["v_ref"] if cost.track_frame_velocity else sp.zeros(3, 1))
    tracking = cost.q_position * (e_p.T * e_p)[0] + cost.q_velocity * (e_v.T * e_v)[0]
    if "acceleration" in vehicle.state:
        a = blocks["acceleration"]
        tracking += cost.q_acceleration * (a.T * a)[0]
    terminal = cost.s_position * (e_p.T * e_p)[0] + cost.s_velocity * (e_v.T * e_v)[0]
    return tracking, terminal


def _effort_cost(
    vehicle: VehicleModel, cost: CostWeights, u_model: Sequence[sp.Symbol], held: set[str]
) -> sp.Expr:
    """The weighted sum of the squared inputs, the ``held`` input blocks left out."""
    effort = sp.Integer(0)
    for name in vehicle.input.names:
        if name not in held:
            entries = [u_model[i] for i in vehicle.input.indices(name)]
            effort += getattr(cost, vehicle.input_weights[name]) * sum(e**2 for e in entries)
    return effort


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
    stage: tuple[sp.Matrix, sp.Matrix],
    named: dict[str, sp.Matrix],
    tau: sp.Expr,
    radius: float,
    shapes: tuple[tuple[tuple[float, ...], tuple[float, ...]], ...] | int,
    neighbour_radii: tuple[float, ...] | int,
) -> tuple[sp.Expr, sp.Expr]:
    """(sum of barriers B(g), sum of penalties P(g^P)) over the obstacles and the other
    UAVs at the stage position and velocity ``stage``, with the method's g (its
    ``obstacle_in_motion`` where it has one); with slots (``shapes`` and
    ``neighbour_radii`` counts), each body's terms times its slot's weight and its
    shape from the slot's parameters."""
    p, v = stage
    own_cov = _covariance_matrix(list(named["own_covariance"]), tau)
    kappa = named["kappa"][0]
    in_motion = getattr(terms, "obstacle_in_motion", None)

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

    obstacle_shapes, radii, weights = _body_shapes(named, shapes, neighbour_radii)
    n_obstacles = len(obstacle_shapes)
    barrier = sp.Integer(0)
    pen = sp.Integer(0)

    def covariance_at(k: int) -> Callable[[float], sp.Matrix]:
        own, other = list(named["own_covariance"]), list(named[f"body{k}.covariance"])
        return lambda s: _covariance_matrix(own, tau + s) + _covariance_matrix(other, tau + s)

    for k, (axes, R) in enumerate(obstacle_shapes):
        d, cov = body(k)
        w = weights[k]
        if in_motion is None:
            g = terms.obstacle(d, R, axes, radius, cov, kappa, avoidance)
        else:
            relative = v - named[f"body{k}.velocity"]
            g = in_motion(d, relative, R, axes, radius, covariance_at(k), kappa, avoidance)
        barrier += w * barrier_of(g)
        margins = zip(axes, avoidance.obstacle_safety_margin, strict=True)
        pen += w * penalty_of(d, R.T * sp.diag(*[1 / constant(radius + ax + m) ** 2
                                                 for ax, m in margins]) * R)  # fmt: skip
    for j, r_j in enumerate(radii):
        d, cov = body(n_obstacles + j)
        w = weights[n_obstacles + j]
        barrier += w * barrier_of(terms.neighbour(d, radius + r_j, cov, kappa, avoidance))
        pen += w * penalty_of(d, sp.diag(*[1 / constant(radius + r_j + m) ** 2
                                           for m in avoidance.uav_safety_margin]))  # fmt: skip
    return barrier, pen


def _body_shapes(
    named: dict[str, sp.Matrix],
    shapes: tuple[tuple[tuple[float, ...], tuple[float, ...]], ...] | int,
    neighbour_radii: tuple[float, ...] | int,
) -> tuple[list[tuple[Any, sp.Matrix]], list, list]:
    """(per obstacle (semi-axes, world-to-body rotation), per UAV its radius, per body
    its weight): compiled in for the full OCP (weights 1); with slots (``shapes`` and
    ``neighbour_radii`` counts) every body's shape from its slot's parameters, its
    terms weighted by the slot's weight."""
    if isinstance(shapes, int):
        n_uavs = cast(int, neighbour_radii)  # a count with slots, as shapes is
        obstacle_shapes: list[tuple[Any, sp.Matrix]] = [(list(named[f"body{k}.axes"]),
                            sp.Matrix(3, 3, list(named[f"body{k}.rotation"])))
                           for k in range(shapes)]  # fmt: skip
        radii = [named[f"body{shapes + j}.radius"][0] for j in range(n_uavs)]
        weights = [named[f"body{k}.weight"][0] for k in range(shapes + n_uavs)]
        return obstacle_shapes, radii, weights
    obstacle_shapes = [(np.asarray(axes), sp.Matrix(euler_to_world_to_body(euler)))
                       for axes, euler in shapes]  # fmt: skip
    radii = list(cast(tuple[float, ...], neighbour_radii))
    return obstacle_shapes, radii, [sp.Integer(1)] * (len(shapes) + len(radii))
