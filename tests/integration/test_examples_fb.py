"""Closed loops with Fischer-Burmeister constraints: AutoGenU's mobile robot among two
obstacles, input bounds imposed by FB instead of dummy inputs, and AutoGenU's pendubot
swing-up (plant: RK4 at the sampling time, input held)."""

from __future__ import annotations

import numpy as np
import pytest

from ccmpc.examples import cartpole, mobilerobot, pendubot, solver_for
from ccmpc.ocp import OCP, compile_ocp
from ccmpc.ocp.closed_loop import rk4_step, simulate

pytestmark = pytest.mark.integration


def clearance(x, params):
    """Distance (m) from the robot to each obstacle's rim; negative inside. NumPy only."""
    return np.stack(
        [np.hypot(x[:, 0] - cx, x[:, 1] - cy) - r for cx, cy, r in params.obstacles], axis=-1
    )


def run_mobilerobot(params, bound_method):
    s = mobilerobot.SETTINGS
    solver = solver_for(compile_ocp(mobilerobot.problem(params, bound_method=bound_method)), s)
    result = simulate(solver, np.array(s.x0), s.duration, u_guess=list(s.u_guess))
    return solver, result


def test_mobilerobot_reaches_the_goal_and_keeps_off_both_obstacles():
    params = mobilerobot.MobileRobotParameters()
    # Driving straight along the reference (Y = 0) would cross obstacle 1:
    assert mobilerobot.obstacle_constraints(np.array([1.0, 0.0, 0.0]), params)[0] > 0.1
    solver, result = run_mobilerobot(params, "dummy")
    assert np.all(np.isfinite(result.residual))
    gap = clearance(result.x, params)
    # Measured: min clearance +1.1 mm (obstacle 1) and +0.8 mm (obstacle 2); no
    # penetration at any sampling instant. Tolerance: 1 mm penetration.
    assert gap.min() >= -1e-3
    assert np.all(gap.min(axis=0) < 0.02), "both obstacle constraints should become active"
    # the same in the constraint's own units, by the generated kernel: h = R^2 - d^2
    # is about 2 R (R - d), so 1 mm of penetration is h = 1e-3 m^2
    h = np.empty(2)
    for x in result.x[::50]:
        solver.compiled.module.constraint_values(0.0, x, np.zeros(2), np.zeros(0), h)
        assert h.max() <= 2 * 0.5 * 1e-3
    # Goal: the reference X = v_ref t = 4 m, Y = 0 at t = 10 s. Measured final
    # (4.0009, -0.0147) m; tracking error after 8 s below 1 mm in X and 17 mm in Y.
    final = result.x[-1]
    assert abs(final[0] - 4.0) < 0.05
    assert abs(final[1]) < 0.05
    assert np.all(result.u >= -1.0 - 1e-3) and np.all(result.u <= 1.0 + 1e-3)
    assert solver.constraint_multipliers.min() > -1e-6


def test_mobilerobot_with_fb_input_bounds_keeps_bounds_and_obstacles():
    # AutoGenU's notebook declares these tighter limits (v in +-0.5 m/s, omega in
    # +-0.75 rad/s) but does not use them; with +-1 the inputs reach 0.60 m/s and
    # 0.79 rad/s, so here both bounds bite.
    params = mobilerobot.MobileRobotParameters(
        speed_bounds=(-0.5, 0.5), turn_rate_bounds=(-0.75, 0.75)
    )
    solver, result = run_mobilerobot(params, "fb")
    assert solver.ocp.n_constraints == 6 and solver.ocp.n_bounds == 0
    # FB keeps u strictly inside (mu (hi - u) = eps / 2): measured max V 0.484 m/s,
    # max |omega| 0.708 rad/s. Tolerance: 0.1 % of the bound.
    assert np.abs(result.u[:, 0]).max() <= 0.5 * 1.001
    assert np.abs(result.u[:, 1]).max() <= 0.75 * 1.001
    assert result.u[:, 0].max() > 0.45
    # measured min clearance +1.8 mm and +0.02 mm
    assert clearance(result.x, params).min() >= -1e-3
    assert np.linalg.norm(result.x[-1, :2] - [4.0, 0.0]) < 0.05


def test_cartpole_swings_up_with_fb_input_bounds():
    base = cartpole.problem()
    ocp = OCP(
        base.state,
        base.input,
        base.params,
        base.dynamics,
        base.stage_cost,
        base.terminal_cost,
        input_bounds=[(-cartpole.U_MAX, cartpole.U_MAX)],
        bound_method="fb",
        fb_epsilon=0.01,
        name="cartpole_fb",
    )
    s = cartpole.SETTINGS
    result = simulate(solver_for(compile_ocp(ocp), s), np.zeros(4), 6.0, u_guess=[s.u_guess])
    assert np.abs(result.x[result.t >= 5.0, 1] - np.pi).max() < 0.05
    # The force saturates during the swing (the bound is active) and holds to
    # 0.1 % (measured max |u| = 15.008 N, as with the dummy-input bound).
    assert np.abs(result.u).max() >= 0.99 * cartpole.U_MAX
    assert np.abs(result.u).max() <= cartpole.U_MAX * 1.001


# ------------------------------------------------------------------ pendubot
@pytest.fixture(scope="module")
def pendubot_compiled():
    return compile_ocp(pendubot.problem())


def test_pendubot_dynamics_match_the_mass_matrix_form(pendubot_compiled):
    rng = np.random.default_rng(8)
    for _ in range(10):
        x = rng.normal(size=4) * 2
        u = rng.normal() * 3
        got = pendubot_compiled.dynamics(0.0, x, [u], [])
        assert np.allclose(got, pendubot.reference_dynamics(x, u), rtol=1e-10, atol=1e-10)


def test_pendubot_conserves_energy_without_torque(pendubot_compiled):
    comp = pendubot_compiled

    def plant(t, x, u):
        return comp.dynamics(t, x, u, [])

    x = np.array([1.0, 0.5, 0.0, 0.0])
    e0 = pendubot.energy(x)
    for _ in range(2000):  # 2 s, RK4 at 1 ms
        x = rk4_step(plant, 0.0, x, np.zeros(1), 1e-3)
    assert abs(pendubot.energy(x) - e0) < 1e-6 * abs(e0)
    # and gravity pulls the hanging arm back: the upright state is an equilibrium
    assert np.allclose(comp.dynamics(0.0, np.array(pendubot.X_REF), [0.0], []), 0.0, atol=1e-12)


def test_pendubot_swings_up_and_holds(pendubot_compiled):
    # AutoGenU runs this example with multiple shooting. Single shooting with its
    # settings leaves the interior branch of the dummy input (WRONG_BRANCH at
    # 0.92 s), and none of 72 single-shooting settings tried swung it up reliably
    # (docs/explanation/solver.md).
    pytest.importorskip("ccmpc.ocp.multiple_shooting")
    s = pendubot.SETTINGS
    solver = solver_for(pendubot_compiled, s, shooting="multiple")
    result = simulate(solver, np.zeros(4), 6.0, u_guess=[s.u_guess])
    err = np.abs(result.x - np.array(pendubot.X_REF))
    # Measured: upright (all |x - x_ref| < 0.05) from 3.5 s on, max error after
    # 5 s 2e-4 rad and 6e-4 rad/s. Tolerance 1e-2 (rad, rad/s).
    assert err[result.t >= 5.0].max() < 1e-2
    # The torque bound holds to 0.1 % after the first 50 ms (measured: up to
    # 5.8 N m in the first 17 ms after the zero-horizon initialisation).
    settled = result.t[:-1] >= 0.05
    assert np.abs(result.u[settled]).max() <= 5.0 * 1.001


@pytest.mark.slow
@pytest.mark.parametrize(("eps", "min_gap"), [(0.001, -1e-3), (0.03, 2e-3)])
def test_mobilerobot_fb_epsilon_trades_margin_for_tightness(eps, min_gap):
    """Smaller eps hugs the obstacles (measured min clearance -0.6 mm at eps = 0.001),
    larger eps keeps a margin (+4.5 mm at eps = 0.03); the robot reaches the goal."""
    params = mobilerobot.MobileRobotParameters(fb_epsilon=eps)
    _, result = run_mobilerobot(params, "dummy")
    assert clearance(result.x, params).min() >= min_gap
    assert np.linalg.norm(result.x[-1, :2] - [4.0, 0.0]) < 0.05
