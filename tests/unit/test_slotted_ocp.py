"""The slotted formation OCP (docs/explanation/neighbourhoods.md) against the full one: an
obstacle in a slot gives the full OCP's optimality residual F and stage cost, a
UAV in a slot adds the numeric chance barrier and penalty (chance.py), an empty
slot changes neither F nor the cost, and a body that enters the neighbourhood in
the middle of an encounter is picked up and avoided in closed loop. Two problems
are compiled: the obstacle-only full OCP (shared with test_controller.py) and
the 2 x 1 slotted one (2 obstacle slots, 1 UAV slot)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ccmpc.avoidance.chance import chance_constraint_uav
from ccmpc.avoidance.config import ControllerConfig
from ccmpc.avoidance.factory import make_controller
from ccmpc.avoidance.formation_ocp import (
    INACTIVE_SLOT,
    Slot,
    build_uav_ocp,
    formation_parameters,
)
from ccmpc.avoidance.mpc_controller import ControlMode, FormationMPC
from ccmpc.avoidance.neighbourhood import Neighbourhood
from ccmpc.components import Reference
from ccmpc.errors import InvalidArgumentError, SolverError
from ccmpc.estimation.covariance import poly_covariance
from ccmpc.estimation.predictor import BodyPrediction, Estimate, StackedPredictions
from ccmpc.plants import ModelPlant
from ccmpc.vehicles import AttitudeMultirotor
from ccmpc.world.obstacles import Ellipsoid

pytestmark = pytest.mark.unit

OBSTACLE = Ellipsoid([1.0, 0.3, 0.0], [0.0, 0.2, 0.0], [0.3, 0.6, 0.4], [0.4, 0.0, 0.7])
CFG = ControllerConfig(steps=20)


def _cov(scale: float) -> np.ndarray:
    c = np.zeros((4, 6))
    c[0, :3] = scale * np.array([1.0, 2.0, 1.5])
    c[1, 3] = 0.3 * scale  # a correlation growing over the horizon
    c[2, :3] = scale
    return c


@pytest.fixture(scope="module")
def problems():
    full = build_uav_ocp(0.1, [], [OBSTACLE], CFG)
    slotted = build_uav_ocp(0.1, (), (), CFG, slots=(2, 1))
    return full, slotted


def _residual(ocp, layout, p, x, z):
    ctl = FormationMPC(ocp, layout, CFG) if not layout.slotted else None
    if ctl is None:
        settings = dataclasses.replace(CFG.neighbourhood, neighbour_slots=1)
        nb = Neighbourhood(settings, 0.1, [OBSTACLE] * 2, [0.1, 0.1], 1.0)
        ctl = FormationMPC(ocp, layout, CFG, neighbourhood=nb)
    ctl.solver.initialize(0.0, x, p)
    ctl.solver.set_solution(z)
    return ctl.solver.optimality_residual(0.0, x, p), ctl.compiled


def _poly(c: np.ndarray, tau: float = 0.0) -> np.ndarray:
    xx, yy, zz, xy, xz, yz = c[0]  # at tau = 0 only the constant row counts
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def test_slotted_ocp_equals_the_full_one_and_empty_slots_add_nothing(problems):
    (full, full_layout), (slotted, slot_layout) = problems
    assert slot_layout.slotted and slot_layout.n_bodies == 3 and slotted.n_p == slot_layout.size
    x = np.zeros(11)
    x[6:9] = [0.2, -0.4, 0.1]
    x[3:6] = [0.3, 0.1, 0.0]
    obstacle = BodyPrediction(OBSTACLE.center, OBSTACLE.velocity, _cov(2e-3))
    uav = BodyPrediction(np.array([0.0, -1.2, 0.2]), np.array([0.1, 0.4, 0.0]), _cov(4e-3))
    own, kappa = _cov(1e-3), CFG.erfinv_term
    args = (0.0, np.array([-1.0, 0.5, 0.0]), np.array([0.2, 0.0, 0.0]), own)
    p_full = full_layout.pack(*args, [obstacle], kappa)
    in_slot = Slot(obstacle, axes=np.array(OBSTACLE.axes), rotation=OBSTACLE.rotation)
    p_slot = slot_layout.pack_slots(*args, [INACTIVE_SLOT, in_slot, INACTIVE_SLOT], kappa)
    # a solution to evaluate at: the full problem's after a few Newton steps, perturbed
    ctl = FormationMPC(full, full_layout, CFG)
    ctl.solver.initialize(0.0, x, p_full)
    ctl.solver.refine(0.0, x, p_full, iterations=5)
    z = ctl.solver.solution + 0.01 * np.random.default_rng(1).normal(size=ctl.solver.solution.shape)
    F_full, c_full = _residual(full, full_layout, p_full, x, z)
    F_slot, c_slot = _residual(slotted, slot_layout, p_slot, x, z)
    assert np.linalg.norm(F_full) > 1.0  # a point where the bodies' terms matter
    assert np.allclose(F_slot, F_full, rtol=1e-9, atol=1e-9 * np.abs(F_full).max())
    u = z[0, : c_full.n_u]
    L_slot = c_slot.stage_cost(0.0, x, u, p_slot)
    assert L_slot == pytest.approx(c_full.stage_cost(0.0, x, u, p_full), rel=1e-12)
    # an empty slot holding another (near) body at weight 0 changes nothing, bit for bit
    near = Slot(uav, weight=0.0, radius=0.15)
    p_other = slot_layout.pack_slots(*args, [INACTIVE_SLOT, in_slot, near], kappa)
    F_other, _ = _residual(slotted, slot_layout, p_other, x, z)
    assert np.array_equal(F_other, F_slot)
    assert c_slot.stage_cost(0.0, x, u, p_other) == L_slot
    # the same UAV active adds l2 B(g) + l1 P(g^P), g from chance.py (at tau = 0)
    on = dataclasses.replace(near, weight=1.0)
    p_on = slot_layout.pack_slots(*args, [INACTIVE_SLOT, in_slot, on], kappa)
    F_on, _ = _residual(slotted, slot_layout, p_on, x, z)
    assert not np.allclose(F_on, F_slot)
    g = chance_constraint_uav(x[6:9], uav.position, _poly(own), _poly(uav.covariance_poly),
                              0.1, 0.15, CFG.delta)  # fmt: skip
    d = x[6:9] - uav.position
    g_p = 1.0 - np.sum(d**2 / (0.25 + np.array(CFG.uav_safety_margin)) ** 2)
    k = CFG.penalty_sharpness
    expected = CFG.barrier_weight / g**2 + CFG.penalty_weight * np.log1p(np.exp(k * g_p)) / k
    assert g > CFG.barrier_g_min and g_p < 0  # the 1/g^2 and the log(1 + e^kg) branches
    assert c_slot.stage_cost(0.0, x, u, p_on) - L_slot == pytest.approx(expected, rel=1e-9)


def test_factory_chooses_full_or_slotted(problems):
    """Every body has a slot: the full OCP; more bodies than slots (or slot_mode
    "always"): the slotted one, the same compiled problem for any team size."""
    cfg = dataclasses.replace(CFG, neighbourhood=dataclasses.replace(CFG.neighbourhood))
    vehicle = AttitudeMultirotor()
    small = make_controller(cfg, vehicle, 0.1, [], [OBSTACLE])
    assert small.neighbourhood is None and not small.layout.slotted
    cfg = ControllerConfig(steps=20, obstacle_slots=2, neighbour_slots=1)
    big = make_controller(cfg, vehicle, 0.1, [0.1] * 7, [OBSTACLE] * 3)
    bigger = make_controller(cfg, vehicle, 0.1, [0.1] * 19, [OBSTACLE] * 5)
    assert big.layout.slotted and big.neighbourhood.slot_counts == (2, 1)
    assert big.compiled.path == bigger.compiled.path  # one generated module for both
    always = ControllerConfig(steps=20, obstacle_slots=3, neighbour_slots=2, slot_mode="always")
    two = make_controller(always, vehicle, 0.1, [0.1], [OBSTACLE] * 2)
    assert two.layout.slotted and two.compiled.path == big.compiled.path
    with pytest.raises(SolverError, match="same slot counts"):
        FormationMPC(*build_uav_ocp(0.1, (), (), CFG, slots=(2, 1)), CFG)


def test_a_body_entering_mid_encounter_is_picked_up_and_avoided(problems):
    """Three obstacles, two slots: while a sphere passes the hovering UAV, a second
    sphere comes straight at it from beyond the sensing radius; it displaces the far
    static obstacle from its slot when it becomes nearer, and the UAV avoids both."""
    _, (ocp, layout) = problems
    cfg = dataclasses.replace(CFG, neighbourhood=dataclasses.replace(
        CFG.neighbourhood, obstacle_slots=2, neighbour_slots=1, sensing_radius=3.0))  # fmt: skip
    sphere = [0.3, 0.3, 0.3]
    passing = Ellipsoid([2.0, 0.75, 0.0], [-0.8, 0.0, 0.0], sphere)
    incoming = Ellipsoid([0.0, -4.5, 0.0], [0.0, 1.0, 0.0], sphere)
    static = Ellipsoid([0.0, 0.0, 2.6], [0.0, 0.0, 0.0], sphere)
    obstacles = [passing, incoming, static]
    nb = Neighbourhood(cfg.neighbourhood, 0.1, obstacles, [0.1, 0.1], cfg.horizon)
    ctl = FormationMPC(ocp, layout, cfg, neighbourhood=nb)
    vehicle = AttitudeMultirotor()
    plant = ModelPlant(vehicle, np.zeros(11), 2)
    far_uavs = [BodyPrediction(np.array([0.0, 30.0 + k, 0.0]), np.zeros(3), _cov(1e-3), 0.1)
                for k in range(2)]  # fmt: skip
    own = _cov(1e-3)
    taken_at, gaps = None, []
    for k in range(600):
        t = 0.01 * k
        x = plant.state.copy()
        bodies = [BodyPrediction(o.position(t), o.velocity, _cov(2e-3), 0.3) for o in obstacles]
        u, info = ctl.command(t, Estimate(x, own), Reference(np.zeros(3), np.zeros(3)),
                              bodies + far_uavs)  # fmt: skip
        if k == 0:
            assert sorted(nb.assignment[:2].tolist()) == [0, 2]  # the incoming one is too far
            # the logged chance margins cover every body, not only the slotted ones
            want = _reference_margins(x[6:9], own, bodies + far_uavs, ctl.kappa, cfg.horizon)
            assert len(info.margins) == 5
            assert np.allclose(info.margins, want, rtol=1e-12)
        if taken_at is None and 1 in nb.assignment.tolist():
            taken_at = t
        gaps.append([o.distance(x[6:9], t) - 0.1 for o in obstacles[:2]])
        plant.step(u, 0.01)
    gaps = np.array(gaps)
    assert taken_at is not None and 1.0 < taken_at < 2.5, taken_at  # entered at about 3 m
    assert gaps.min() > 0.05, gaps.min(axis=0)  # neither sphere touched
    assert ctl.fallbacks == 0 and ctl.mode is ControlMode.NOMINAL


def _reference_margins(position, own, bodies, kappa, horizon):
    """Per body, kappa sqrt(2 n^T Sigma n) at tau = 0 and at the horizon, body by body
    with the covariance matrices (an independent reference for the compiled margins)."""
    out = []
    for body in bodies:
        d = position - body.position
        n = d / np.linalg.norm(d)
        stages = []
        for tau in (0.0, horizon):
            sigma = poly_covariance(own, tau) + poly_covariance(body.covariance_poly, tau)
            stages.append(kappa * np.sqrt(2.0 * n @ sigma @ n))
        out.append(stages)
    return np.array(out)


def _stacked_bodies(bodies):
    return StackedPredictions(
        np.array([b.position for b in bodies]),
        np.array([b.velocity for b in bodies]),
        np.array([b.covariance_poly for b in bodies]),
        np.array([b.size for b in bodies]),
    )


@pytest.mark.parametrize("slotted", [False, True])
def test_stacked_predictions_give_the_lists_commands_bit_for_bit(problems, slotted):
    """What the compiled simulation step hands the controllers (StackedPredictions,
    read as arrays) and a list of the same BodyPredictions give the same commands,
    residuals and logged margins at every step of a run past a moving obstacle, in
    the full OCP and in the slotted one."""
    full, (ocp, layout) = problems
    moving = Ellipsoid([1.5, 0.2, 0.0], [-0.6, 0.0, 0.0], [0.3, 0.3, 0.3])
    if slotted:
        obstacles = [OBSTACLE, moving]
        settings = dataclasses.replace(CFG.neighbourhood, obstacle_slots=2, neighbour_slots=1)

        def make():
            nb = Neighbourhood(settings, 0.1, obstacles, [0.1], CFG.horizon)
            return FormationMPC(ocp, layout, CFG, neighbourhood=nb)
    else:
        obstacles = [OBSTACLE]

        def make():
            return FormationMPC(*full, CFG)

    as_list, as_stack = make(), make()
    own = _cov(1e-3)
    x = np.zeros(11)
    for k in range(60):
        t = 0.01 * k
        bodies = [BodyPrediction(o.position(t), o.velocity, _cov(2e-3), 0.3) for o in obstacles]
        if slotted:
            bodies.append(BodyPrediction(np.array([0.0, 1.5, 0.2]), np.zeros(3), _cov(1e-3), 0.1))
        reference = Reference(np.array([0.5, 0.0, 0.0]), np.zeros(3))
        u_list, info_list = as_list.command(t, Estimate(x, own), reference, bodies)
        u_stack, info_stack = as_stack.command(
            t, Estimate(x.copy(), own.copy()), reference, _stacked_bodies(bodies)
        )
        assert u_stack.tobytes() == u_list.tobytes(), k
        assert info_stack.residual == info_list.residual
        assert info_stack.margins == info_list.margins and len(info_list.margins) == len(bodies)
        x = x + 0.01 * np.concatenate([np.zeros(6), 0.2 * np.ones(3), np.zeros(2)])


def test_stacked_predictions_read_as_the_bodies_they_hold():
    rng = np.random.default_rng(3)
    bodies = [
        BodyPrediction(rng.normal(size=3), rng.normal(size=3), rng.normal(size=(4, 6)), s)
        for s in (0.1, 0.2, 0.3)
    ]
    stack = _stacked_bodies(bodies)
    assert len(stack) == 3
    for got, want in zip(stack, bodies, strict=True):
        assert np.array_equal(got.position, want.position)
        assert np.array_equal(got.velocity, want.velocity)
        assert np.array_equal(got.covariance_poly, want.covariance_poly)
        assert got.size == want.size
    tail = stack[1:]
    assert isinstance(tail, StackedPredictions) and len(tail) == 2
    assert np.array_equal(tail[0].position, bodies[1].position)
    assert np.array_equal(stack[-1].position, bodies[2].position)
    with pytest.raises(IndexError):
        stack[3]
    with pytest.raises(InvalidArgumentError, match="covariance"):
        StackedPredictions(stack.positions, stack.velocities, np.zeros((3, 6)), stack.sizes)


@pytest.mark.parametrize(("n_obstacles", "n_uavs"), [(2, 3), (0, 4), (3, 0)])
def test_full_layout_packs_stacked_bodies_as_it_packs_the_list(n_obstacles, n_uavs):
    """The full OCP's parameter vector from StackedPredictions (written as one block
    of rows) is the list route's, byte for byte, for several bodies of each kind."""
    rng = np.random.default_rng(n_obstacles * 10 + n_uavs)
    layout = formation_parameters(n_obstacles, n_uavs)
    bodies = [
        BodyPrediction(rng.normal(size=3), rng.normal(size=3), rng.normal(size=(4, 6)), 0.2)
        for _ in range(n_obstacles + n_uavs)
    ]
    args = (0.3, rng.normal(size=3), rng.normal(size=3), rng.normal(size=(4, 6)))
    from_list = layout.pack(*args, bodies, 1.7)
    from_stack = layout.pack(*args, _stacked_bodies(bodies), 1.7)
    assert from_stack.tobytes() == from_list.tobytes()
    # the named-block route of the generic layout: an independent reference
    values = {"t_now": args[0], "p_ref": args[1], "v_ref": args[2],
              "own_covariance": args[3], "kappa": 1.7}  # fmt: skip
    for k, body in enumerate(bodies):
        values[f"body{k}.position"] = body.position
        values[f"body{k}.velocity"] = body.velocity
        values[f"body{k}.covariance"] = body.covariance_poly
    assert from_list.tobytes() == layout.layout.pack(values).tobytes()
