"""The per-UAV OCP and controller: parameter layout, input bounds in the OCP, the chance
term against its numeric form, and the safe fallback."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ccmpc.avoidance.brake import evasion_push
from ccmpc.avoidance.chance import chance_constraint_obstacle
from ccmpc.avoidance.command_map import INPUT_BOUND_SLACK, CommandMap
from ccmpc.avoidance.config import ControllerConfig
from ccmpc.avoidance.formation_ocp import build_uav_ocp
from ccmpc.avoidance.mpc_controller import ControlMode, FormationMPC
from ccmpc.errors import ConfigError, SolverError
from ccmpc.estimation.predictor import BodyPrediction
from ccmpc.vehicles import AttitudeMultirotor
from ccmpc.world.obstacles import Ellipsoid

pytestmark = pytest.mark.unit

OBSTACLE = Ellipsoid([2.0, 0.0, 0.0], [0.0, 0.2, 0.0], [0.3, 0.6, 0.4], [0.4, 0.0, 0.7])


@pytest.fixture(scope="module")
def single_obstacle():
    cfg = ControllerConfig(steps=20)
    ocp, layout = build_uav_ocp(0.1, [], [OBSTACLE], cfg)
    return ocp, layout, cfg


def test_layout_and_bounds(single_obstacle):
    ocp, layout, _ = single_obstacle
    assert layout.size == 32 + 30 and ocp.n_p == layout.size
    # yaw is held at 0 (yaw_mode "hold"): the OCP's inputs are roll, pitch, climb rate,
    # and their limits are inside the OCP (dummy inputs)
    assert [str(s) for s in ocp.input] == ["phi_c", "theta_c", "w_c"]
    assert ocp.n_bounds == 3
    assert [b.upper for b in ocp.input_bounds] == [0.35, 0.35, 1.0]
    bounded, _ = build_uav_ocp(0.1, [], [OBSTACLE], ControllerConfig(steps=20, yaw_mode="bounded"))
    assert bounded.n_u == 4 and [b.upper for b in bounded.input_bounds] == [0.35, 0.35, 0.05, 1.0]
    cov = np.arange(24.0).reshape(4, 6)
    p = layout.pack(
        1.5, np.ones(3), 2 * np.ones(3), cov, [BodyPrediction(3 * np.ones(3), 4 * np.ones(3), cov)],
        kappa=2.5,
    )  # fmt: skip
    assert (
        p[0] == 1.5
        and p[layout.slice("kappa")] == 2.5
        and np.all(p[layout.slice("p_ref")] == 1)
        and np.all(p[layout.slice("v_ref")] == 2)
    )
    assert np.array_equal(p[layout.slice("own_covariance")], cov.ravel())
    assert np.all(p[layout.slice("body0.position")] == 3)
    assert np.all(p[layout.slice("body0.velocity")] == 4)
    assert np.array_equal(p[layout.slice("body0.covariance")], cov.ravel())
    # the symbols come from the same declaration: body 0's position is q32..q34
    assert [str(s) for s in ocp.params[layout.slice("body0.position")]] == ["q32", "q33", "q34"]
    with pytest.raises(Exception, match="body slots"):
        layout.pack(0.0, np.ones(3), np.ones(3), cov, [])


def _named_values(t_now, p_ref, v_ref, own_covariance, bodies, kappa) -> dict:
    """The blocks of a layout by name, for the generic named-block route."""
    values = {"t_now": t_now, "p_ref": p_ref, "v_ref": v_ref,
              "own_covariance": own_covariance, "kappa": kappa}  # fmt: skip
    for k, body in enumerate(bodies):
        values[f"body{k}.position"] = body.position
        values[f"body{k}.velocity"] = body.velocity
        values[f"body{k}.covariance"] = body.covariance_poly
    return values


def test_slice_packing_equals_the_named_blocks():
    """FormationParameters.pack writes through the compiled kernel; it must give the
    vector the generic named-block route gives, for every block of a 2 + 2 body layout."""
    from ccmpc.avoidance.formation_ocp import formation_parameters

    layout = formation_parameters(2, 2)
    rng = np.random.default_rng(7)
    bodies = [
        BodyPrediction(rng.normal(size=3), rng.normal(size=3), rng.normal(size=(4, 6)))
        for _ in range(4)
    ]
    args = (1.5, rng.normal(size=3), rng.normal(size=3), rng.normal(size=(4, 6)), bodies, 2.1)
    assert np.array_equal(layout.pack(*args), layout.layout.pack(_named_values(*args)))


def _numpy_margins(position, centres, polys, own, kappa, horizon):
    """The chance margins in plain NumPy, an independent reference for the compiled ones."""
    from ccmpc.estimation.covariance import cubic_covariance

    d = position - centres
    nd = np.linalg.norm(d, axis=1)
    keep = nd > 0
    n = d[keep] / nd[keep, None]
    rows = np.swapaxes(polys[keep] + own[None], 0, 1)
    x, y, z = n.T
    quadratic = np.stack([x * x, y * y, z * z, 2 * x * y, 2 * x * z, 2 * y * z], axis=1)
    return np.stack(
        [kappa * np.sqrt(2.0 * np.sum(quadratic * cubic_covariance(rows, tau), axis=1))
         for tau in (0.0, horizon)], axis=1,
    )  # fmt: skip


def test_compiled_chance_margins_are_the_numpy_margins_bit_for_bit():
    from ccmpc.avoidance.diagnostics import chance_margins
    from ccmpc.estimation.covariance import sym6

    rng = np.random.default_rng(12)
    for n in (1, 4, 23):
        position = rng.normal(size=3)
        centres = rng.normal(size=(n, 3)) * 2
        centres[0] = position  # a body at the UAV itself is left out by both

        def psd_rows():  # every power's coefficient positive semi-definite
            g = rng.normal(size=(4, 3, 3)) * 0.1
            return np.array([sym6(m @ m.T) for m in g])

        polys = np.array([psd_rows() for _ in range(n)])
        own = psd_rows()
        got = chance_margins(position, centres, polys, own, 2.3, 1.0)
        want = _numpy_margins(position, centres, polys, own, 2.3, 1.0)
        assert got.shape == (n - 1, 2)
        assert np.array_equal(got, want)


def test_slot_packing_equals_the_named_blocks():
    """pack_slots writes through the kernel too; the same vector as the named-block route
    with every slot's weight, axes, rotation and radius, empty slots included."""
    from ccmpc.avoidance.formation_ocp import INACTIVE_SLOT, Slot, formation_parameters

    layout = formation_parameters(2, 3, slotted=True)
    rng = np.random.default_rng(8)

    def body():
        return BodyPrediction(rng.normal(size=3), rng.normal(size=3), rng.normal(size=(4, 6)))

    slots = [
        Slot(body(), 1.0, axes=rng.uniform(0.2, 1, 3), rotation=rng.normal(size=(3, 3))),
        INACTIVE_SLOT,
        Slot(body(), 1.0, radius=0.13),
        INACTIVE_SLOT,
        Slot(body(), 1.0, radius=0.2),
    ]
    args = (1.5, rng.normal(size=3), rng.normal(size=3), rng.normal(size=(4, 6)))
    values = _named_values(*args, [s.body for s in slots], 2.1)
    for k, slot in enumerate(slots):
        values[f"body{k}.weight"] = slot.weight
        if k < 2:
            values[f"body{k}.axes"] = slot.axes
            values[f"body{k}.rotation"] = slot.rotation
        else:
            values[f"body{k}.radius"] = slot.radius
    assert np.array_equal(layout.pack_slots(*args, slots, 2.1), layout.layout.pack(values))


def test_symbolic_chance_term_matches_the_numeric_bound(single_obstacle):
    """The barrier's g inside the OCP equals chance.py's g (checked through the cost)."""
    import sympy as sp

    ocp, layout, cfg = single_obstacle
    no_barrier, _ = build_uav_ocp(0.1, [], [OBSTACLE], dataclasses.replace(cfg, barrier_weight=0.0))
    # the symbolic stage costs, evaluated by mpmath (as evalf would, much faster): the
    # same state, parameter and input symbols in both problems, each its own time
    symbols = [*ocp.state, *ocp.params, *ocp.input]
    cost = sp.lambdify([*symbols, ocp.time], ocp.stage_cost, modules="mpmath")
    cost0 = sp.lambdify([*symbols, no_barrier.time], no_barrier.stage_cost, modules="mpmath")
    rng = np.random.default_rng(0)
    t_sym = ocp.time
    for _ in range(5):
        x = np.zeros(11)
        x[6:9] = OBSTACLE.center + rng.normal(size=3) * 0.8 + [0, 0, 0]
        own = np.zeros((4, 6))
        own[0, :3] = rng.uniform(1e-4, 4e-3, 3)
        obs = np.zeros((4, 6))
        obs[0, :3] = rng.uniform(1e-4, 4e-3, 3)
        p = layout.pack(
            0.0,
            x[6:9],
            np.zeros(3),
            own,
            [BodyPrediction(OBSTACLE.center, OBSTACLE.velocity, obs)],
            kappa=cfg.erfinv_term,
        )
        g_num = chance_constraint_obstacle(
            x[6:9], np.diag(own[0, :3]), OBSTACLE, np.diag(obs[0, :3]), 0.0, 0.1, cfg.delta
        )
        # isolate the barrier: L at the same point with barrier_weight set to 0 differs by
        # l2 * B(g); compare with B evaluated at the numeric g
        values = [*x, *p, *np.zeros(len(ocp.input)), 0.0]
        assert (len(x), len(p)) == (len(ocp.state), len(ocp.params))
        L = float(cost(*values))
        L0 = float(cost0(*values))
        barrier_value = (L - L0) / cfg.barrier_weight
        gm = cfg.barrier_g_min
        expected = (
            1 / g_num**2
            if g_num >= gm
            else (1 / gm**2 - 2 / gm**3 * (g_num - gm) + 3 / gm**4 * (g_num - gm) ** 2)
        )
        assert barrier_value == pytest.approx(expected, rel=1e-6)
    assert t_sym == sp.Symbol("t")


def _pack_single(layout, x_obstacle=None):
    center = OBSTACLE.center if x_obstacle is None else x_obstacle
    return layout.pack(
        0.0,
        np.zeros(3),
        np.zeros(3),
        np.zeros((4, 6)),
        [BodyPrediction(center, OBSTACLE.velocity, np.zeros((4, 6)), 0.6)],
    )


def test_commands_put_the_ocp_inputs_in_place_and_refuse_only_beyond_the_slack(single_obstacle):
    """The OCP's inputs (roll, pitch, climb rate; yaw held) land in their places of the
    vehicle command with yaw 0, and the bound check refuses an input only once it lies
    beyond its bound by more than the slack, at either end of every input."""
    ocp, _, _ = single_obstacle
    commands = CommandMap(AttitudeMultirotor(), ocp)
    assert np.array_equal(commands.command_of(np.array([0.1, -0.2, 0.3])), [0.1, -0.2, 0.0, 0.3])
    lo, hi = np.array(AttitudeMultirotor().input_bounds()).T
    slack = INPUT_BOUND_SLACK * (hi - lo)
    commands.check(0.0, lo - 0.99 * slack)
    commands.check(0.0, hi + 0.99 * slack)
    for j in range(lo.size):
        for beyond in (lo[j] - 1.01 * slack[j], hi[j] + 1.01 * slack[j]):
            u = (lo + hi) / 2
            u[j] = beyond
            with pytest.raises(SolverError, match="outside the input bounds"):
                commands.check(0.0, u)


def test_failure_without_a_good_plan_brakes_and_reinitialises(single_obstacle):
    ocp, layout, cfg = single_obstacle
    ctl = FormationMPC(ocp, layout, cfg)
    ctl.solver.configure(max_residual=1e-12)  # every update now counts as diverging
    x = np.zeros(11)
    x[3:6] = [0.5, -0.2, 0.1]  # moving: the brake must oppose the velocity
    p = _pack_single(layout)
    u = ctl.command_from_parameters(0.0, x, p)
    assert ctl.fallbacks == 1 and "max_residual" in ctl.events[0][1]
    assert ctl.mode is ControlMode.BRAKE
    assert ctl.status_counts["DIVERGED"] == 1
    assert np.array_equal(u, AttitudeMultirotor().safe_command(x[3:6]))  # nothing near
    assert u[1] < 0 and u[0] < 0 and u[3] < 0  # pitch against +vx, roll against -vy, descend
    ctl.command_from_parameters(0.01, x, p)
    assert ctl.fallbacks == 2  # re-initialised and failed again, still counted


def test_forced_failure_recovers_on_the_shifted_plan(single_obstacle):
    ocp, layout, cfg = single_obstacle
    ctl = FormationMPC(ocp, layout, cfg)
    x = np.zeros(11)
    p = _pack_single(layout)
    for k in range(20):
        ctl.command_from_parameters(0.01 * k, x, p)
    assert ctl.mode is ControlMode.NOMINAL and ctl.fallbacks == 0
    plan = ctl.solver.inputs.copy()
    ctl.solver.configure(max_residual=1e-12)  # the next update is refused
    u = ctl.command_from_parameters(0.2, x, p)
    assert ctl.recoveries == 1 and ctl.fallbacks == 0
    assert ctl.mode is ControlMode.RECOVERY
    # the command is the last good plan (computed at t = 0.19 s) at the stage of t = 0.2 s
    stage = round(0.01 / (cfg.horizon / cfg.steps))
    expected = np.array([plan[stage, 0], plan[stage, 1], 0.0, plan[stage, 2]])  # yaw held at 0
    assert np.allclose(u, np.clip(expected, *np.array(AttitudeMultirotor().input_bounds()).T))
    ctl.solver.configure(max_residual=1e8)  # the solver can converge again
    for k in range(21, 30):
        ctl.command_from_parameters(0.01 * k, x, p)
        if ctl.mode is ControlMode.NOMINAL:
            break
    assert ctl.mode is ControlMode.NOMINAL, ctl.events
    assert ctl.fallbacks == 0 and any("recovered" in m for _, m in ctl.events)


def test_a_lost_continuation_recovers_from_the_last_plan_below_the_threshold(single_obstacle):
    """Steps that are all taken but whose ||F|| stays above unconverged_residual for
    unconverged_steps in a row (UNCONVERGED) are a failure to the controller: it
    recovers from the last plan whose ||F|| was below the threshold, not from the
    plans of the unconverged steps, and none of those becomes the "good" plan."""
    ocp, layout, cfg = single_obstacle
    # a re-convergence target this easy problem cannot meet within one step, so that
    # the recovery's command (the shifted good plan) can be checked
    cfg = dataclasses.replace(cfg, recovery_residual=1e-12, recovery_factor=1e-12)
    x = np.zeros(11)
    p = _pack_single(layout)
    ctl = FormationMPC(ocp, layout, cfg)
    for k in range(20):
        ctl.command_from_parameters(0.01 * k, x, p)
    assert ctl.mode is ControlMode.NOMINAL and ctl.recoveries == 0
    assert ctl.solver.unconverged_residual == cfg.unconverged_residual == 1e3
    good_t, good_plan = ctl._session.good
    assert good_t == pytest.approx(0.19)
    # from here on every ||F|| counts as unconverged, to the controller and the solver
    ctl._session._good_residual = 0.0
    ctl.solver.unconverged_residual = 1e-300
    for k in range(20, 20 + cfg.unconverged_steps - 1):
        ctl.command_from_parameters(0.01 * k, x, p)
        assert ctl.mode is ControlMode.NOMINAL and ctl.recoveries == 0
        assert ctl._session.good[0] == good_t  # a plan with ||F|| above the threshold is not good
    t = 0.01 * (20 + cfg.unconverged_steps - 1)
    u = ctl.command_from_parameters(t, x, p)
    assert ctl.status_counts["UNCONVERGED"] == 1 and ctl.recoveries == 1
    assert ctl.fallbacks == 0 and "lost the solution" in ctl.events[-1][1]
    assert ctl.mode is ControlMode.RECOVERY
    stage = round((t - good_t) / (cfg.horizon / cfg.steps))
    n_u = ctl.compiled.n_u
    plan_u = good_plan[stage, :n_u]
    expected = np.array([plan_u[0], plan_u[1], 0.0, plan_u[2]])  # yaw held at 0
    assert np.allclose(u, np.clip(expected, *np.array(AttitudeMultirotor().input_bounds()).T))


def test_unconverged_residual_zero_turns_the_monitor_off(single_obstacle):
    ocp, layout, cfg = single_obstacle
    ctl = FormationMPC(ocp, layout, dataclasses.replace(cfg, unconverged_residual=0.0))
    assert ctl.solver.unconverged_residual == np.inf and ctl._session._good_residual == np.inf
    x, p = np.zeros(11), _pack_single(layout)
    for k in range(3):  # off: every taken step's plan is the good one, as before
        ctl.command_from_parameters(0.01 * k, x, p)
        assert ctl._session.good[0] == 0.01 * k


@pytest.mark.parametrize(
    ("changes", "key"),
    [
        ({"unconverged_residual": 1e4}, "unconverged_residual"),  # = max_residual: never
        ({"unconverged_steps": 100}, "unconverged_steps"),  # the good plan would run out
    ],
)
def test_unconverged_settings_that_cannot_work_are_refused(changes, key):
    with pytest.raises(ConfigError) as info:
        ControllerConfig(**changes)
    assert info.value.field == key
    ControllerConfig(unconverged_residual=0.0, unconverged_steps=100)  # off: not checked


def test_recovery_that_never_converges_ends_in_a_brake(single_obstacle):
    ocp, layout, cfg = single_obstacle
    cfg = dataclasses.replace(cfg, recovery_max_steps=5)
    ctl = FormationMPC(ocp, layout, cfg)
    x = np.zeros(11)
    p = _pack_single(layout)
    for k in range(5):
        ctl.command_from_parameters(0.01 * k, x, p)
    ctl.solver.configure(max_residual=1e-12)
    modes = [
        ctl.command_from_parameters(0.01 * k, x, p) is not None and ctl.mode for k in range(5, 12)
    ]
    assert ControlMode.RECOVERY in modes and modes[-1] is not ControlMode.NOMINAL
    assert ctl.recoveries >= 1 and ctl.fallbacks >= 1
    assert any("no re-convergence" in m for _, m in ctl.events)


def test_brake_pushes_away_from_an_approaching_body():
    params = AttitudeMultirotor()
    position = np.zeros(3)
    velocity = np.zeros(3)
    # a body 0.6 m away along +x, coming towards the UAV at 1 m/s
    body = (np.array([0.6, 0.0, 0.0]), np.array([-1.0, 0.0, 0.0]), 0.3)
    push = evasion_push(position, velocity, [body])
    assert push[0] < 0 and abs(push[1]) < 1e-12
    u = params.safe_command(velocity, push)
    assert u[1] < 0  # pitch so as to accelerate towards -x, away from the body
    far = evasion_push(position, velocity, [(np.array([5.0, 0, 0]), np.zeros(3), 0.3)])
    assert np.all(far == 0.0)
