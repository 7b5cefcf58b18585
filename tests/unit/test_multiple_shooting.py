"""Multiple-shooting C/GMRES core against independent references.

* the exact step of the full multiple-shooting system (u, mu_c, v, mu_b, x and
  lam all unknowns), from numpy.linalg.solve on its finite-difference Jacobian;
* the single-shooting solver's step when states and costates are consistent;
* the finite-horizon Riccati feedback of the discretised LQ problem;
* AutoGenU's cart-pole swing-up with AutoGenU's multiple-shooting settings;
* the bound safeguards and the refusal statuses.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
import pytest
import sympy as sp

from ccmpc.errors import ProblemDefinitionError
from ccmpc.examples import cartpole
from ccmpc.ocp import CGMRES, OCP, compile_ocp
from ccmpc.ocp.closed_loop import rk4_step
from ccmpc.ocp.multiple_shooting import MultipleShootingCore
from ccmpc.ocp.status import (
    FIRST_FAILURE,
    STAT_GMRES_RESIDUAL,
    STAT_ITERATIONS,
    STAT_MIN_DUMMY,
    STAT_MIN_MULTIPLIER,
    STAT_RESIDUAL,
    STAT_RESIDUAL_AFTER,
    STAT_STATUS,
    STAT_STEP_FRACTION,
    STATUS_DIVERGED,
    STATUS_NONFINITE_RESIDUAL,
    STATUS_OK,
    STATUS_STEP_LIMITED,
    STATUS_WRONG_BRANCH,
)

pytestmark = pytest.mark.unit

A = np.array([[0.0, 1.0], [-1.0, -0.2]])
B = np.array([[0.0], [1.0]])
Q = np.diag([1.0, 0.5])
R = np.array([[0.1]])
S = np.diag([2.0, 1.0])


def lq_problem() -> OCP:
    x = sp.symbols("x0 x1")
    u = sp.Symbol("u0")
    X, U = sp.Matrix(x), sp.Matrix([u])
    f = sp.Matrix(A) * X + sp.Matrix(B) * U
    L = ((X.T * sp.Matrix(Q) * X)[0] + (U.T * sp.Matrix(R) * U)[0]) / 2
    phi = (X.T * sp.Matrix(S) * X)[0] / 2
    # the statement and name of test_cgmres.py's LQ problem: one generated module for both
    return OCP(x, [u], [], f, L, phi, name="lq_oscillator")


def bounded_problem() -> OCP:
    """Nonlinear, time-varying, with a parameter and an asymmetric input bound."""
    x0, x1, u, t, a = sp.symbols("x0 x1 u t a")
    f = [x1, -x0 - 0.2 * x1 + u + 0.1 * sp.sin(x0)]
    L = (x0 - a * sp.sin(t)) ** 2 / 2 + x1**2 / 4 + u**2 / 20
    phi = x0**2 + x1**2 / 2
    return OCP([x0, x1], [u], [a], f, L, phi, time=t, input_bounds=[(-1.0, 1.5)], name="ms_bounded")


@pytest.fixture(scope="module")
def lq_compiled():
    return compile_ocp(lq_problem())


@pytest.fixture(scope="module")
def bounded_compiled():
    return compile_ocp(bounded_problem())


class FullSystem:
    """The multiple-shooting equations F(w; t, x0) = 0 with every variable explicit,
    w = [z (N*NZ), x_1..x_N (N*NX), lam (N*NX)]; derivatives by central differences."""

    def __init__(self, core, t, elapsed, x0, p):
        self.core, self.t, self.elapsed = core, t, elapsed
        self.x0, self.p = np.asarray(x0, float), np.asarray(p, float)
        self.n, self.nz, self.nx = core.steps, core.n_stage, core.n_x

    def pack(self, z, states, costates):
        return np.concatenate([z.ravel(), states[1:].ravel(), costates.ravel()])

    def current(self):
        c = self.core
        return self.pack(c.solution, c.states, c.costates)

    def unpack(self, w):
        a = self.n * self.nz
        b = a + self.n * self.nx
        states = np.vstack([self.x0, w[a:b].reshape(self.n, self.nx)])
        return w[:a].reshape(self.n, self.nz), states, w[b:].reshape(self.n, self.nx)

    def set(self, w):
        self.core.set_solution(*self.unpack(w))

    def F(self, w, dt=0.0):
        """F at (t + dt, x0 + dt f(x0, u0)) (the drift the continuation assumes)."""
        self.set(w)
        z = self.unpack(w)[0]
        f0 = self.core.compiled.dynamics(self.t, self.x0, z[0, : self.core.n_u], self.p)
        x = self.x0 + dt * f0
        return self.core.residual_vector(self.t + dt, self.elapsed + dt, x, self.p)

    def exact_rate(self, w, zeta, newton, d=1e-6):
        """w' from J w' = -zeta F - dF/dt (without the time term for Newton)."""
        eye = np.eye(w.size)
        J = np.column_stack([(self.F(w + d * e) - self.F(w - d * e)) / (2 * d) for e in eye])
        rhs = -zeta * self.F(w)
        if not newton:
            rhs -= (self.F(w, d) - self.F(w, -d)) / (2 * d)
        return np.linalg.solve(J, rhs)

    def step(self, w, sampling_time, zeta, newton):
        """The core's step from w; returns (stats, w_new)."""
        self.set(w)
        stats = self.core.step(
            self.t, self.elapsed, self.x0, self.p, sampling_time, zeta, newton=newton
        )
        return stats, self.current()


def perturbed_point(core, t, elapsed, x0, p, rng, *, bounded):
    """A solution with random inputs, consistent-ish bounds and inconsistent
    states/costates (every residual block nonzero)."""
    n, nz = core.steps, core.n_stage
    z = np.zeros((n, nz))
    z[:, 0] = rng.uniform(-0.8, 1.2, n)
    if bounded:
        z[:, 1] = np.sqrt(-(z[:, 0] + 1.0) * (z[:, 0] - 1.5)) * (1 + 0.2 * rng.normal(size=n))
        z[:, 2] = 0.1 / (2 * z[:, 1]) * (1 + 0.3 * rng.random(n))
    core.set_solution(z)
    core.rollout(t, elapsed, x0, p)
    states = core.states + 0.05 * rng.normal(size=core.states.shape)
    costates = core.costates + 0.05 * rng.normal(size=core.costates.shape)
    core.set_solution(z, states, costates)


@pytest.mark.parametrize("newton", [False, True], ids=["continuation", "newton"])
@pytest.mark.parametrize("which", ["lq", "bounded"])
def test_step_equals_the_exact_step_of_the_full_system(
    which, newton, lq_compiled, bounded_compiled
):
    bounded = which == "bounded"
    compiled = bounded_compiled if bounded else lq_compiled
    N = 6 if bounded else 8
    alpha = 0.5 if bounded else 0.0
    core = MultipleShootingCore(compiled, N, 1.0, alpha, kmax=1000, min_dummy=0.0)
    assert core.kmax == N * core.n_uc
    t, elapsed = (1.3, 1.0) if bounded else (0.0, 0.0)
    x0 = np.array([0.4, -0.3])
    p = np.array([0.7]) if bounded else np.zeros(0)
    perturbed_point(core, t, elapsed, x0, p, np.random.default_rng(3), bounded=bounded)
    system = FullSystem(core, t, elapsed, x0, p)
    w = system.current()
    F = system.F(w)
    n_uc_rows = N * core.n_stage
    assert np.linalg.norm(F[n_uc_rows:]) > 0.05  # states and costates inconsistent

    sampling_time, zeta = (1.0, 1.0) if newton else (1e-4, 100.0)
    expected = system.exact_rate(w, zeta, newton)
    stats, w_new = system.step(w, sampling_time, zeta, newton)
    s = stats[STAT_STEP_FRACTION]
    if newton and bounded:  # the full Newton step would cross a bound: shortened
        assert stats[STAT_STATUS] == STATUS_STEP_LIMITED and 0.1 < s < 1.0
    else:
        assert stats[STAT_STATUS] == STATUS_OK and s == 1.0
    assert stats[STAT_RESIDUAL] == pytest.approx(np.linalg.norm(F), rel=1e-12)
    assert stats[STAT_ITERATIONS] <= N * core.n_uc
    assert stats[STAT_GMRES_RESIDUAL] < 1e-8 * np.linalg.norm(F) * zeta
    rate = (w_new - w) / sampling_time
    limited = np.zeros(w.size, dtype=bool)
    if newton and bounded:
        # per entry: the v and mu_b whose exact step goes below (1 - tau) of their
        # value stop there; every other unknown takes the exact step
        zsize = N * core.n_stage
        bound_entries = np.zeros(w.size, dtype=bool)
        bound_entries[:zsize] = np.tile([False, True, True], N)
        floor = (1 - 0.995) * w
        limited = bound_entries & (w + sampling_time * expected < floor)
        assert limited.any() and not limited.all()
        assert np.allclose(w_new[limited], floor[limited], rtol=1e-12, atol=0)
        cut = 0.995 * w[limited] / (-sampling_time * expected[limited])
        assert s == pytest.approx(cut.min(), rel=1e-6)  # the reference is a FD Jacobian
    unlimited = ~limited
    assert np.abs(rate[unlimited] - expected[unlimited]).max() <= 1e-5 * np.abs(expected).max()
    if bounded:
        assert stats[STAT_MIN_DUMMY] == pytest.approx(core.solution[:, 1].min())
        assert stats[STAT_MIN_MULTIPLIER] == pytest.approx(core.solution[:, 2].min())
    else:
        assert stats[STAT_MIN_DUMMY] == math.inf and stats[STAT_MIN_MULTIPLIER] == math.inf


def test_newton_iterations_solve_the_lq_problem_to_the_riccati_gain(lq_compiled):
    T, N = 1.0, 20
    core = MultipleShootingCore(lq_compiled, N, T, kmax=N)
    x = np.array([0.7, -0.4])
    residual, _, zs = core.zero_horizon(0.0, x, [], np.zeros(1), 1e-10, 20)
    assert residual < 1e-10
    assert zs[0] == pytest.approx(-np.linalg.solve(R, B.T @ S @ x)[0])  # zero horizon
    core.reset(0.0, x, [], zs)
    assert np.linalg.norm(core.residual_vector(0.0, 0.0, x, [])[N * 1 :]) < 1e-12  # rollout
    for _ in range(3):
        core.step(0.0, 0.0, x, [], 1.0, 1.0, newton=True)
    assert np.linalg.norm(core.residual_vector(0.0, 0.0, x, [])) < 1e-6
    assert core.inputs[0, 0] == pytest.approx((-riccati_first_gain(T, N) @ x)[0], rel=1e-6)
    assert np.all(core.rate == 0.0)  # a Newton step leaves no warm start


def riccati_first_gain(T: float, N: int) -> np.ndarray:
    """Finite-horizon Riccati gain K_0 of the Euler-discretised problem."""
    dt = T / N
    Ad, Bd = np.eye(2) + dt * A, dt * B
    P, K = S.copy(), None
    for _ in range(N):
        K = np.linalg.solve(dt * R + Bd.T @ P @ Bd, Bd.T @ P @ Ad)
        P = dt * Q + Ad.T @ P @ (Ad - Bd @ K)
    return K


def test_consistent_states_give_the_single_shooting_step(bounded_compiled):
    """With x and lam simulated from z (rf = rl = 0) the condensed system is the
    single-shooting one: the same du/dt as the existing solver, up to FD error."""
    N, Ts, zeta, t0, t = 6, 1e-4, 100.0, 0.3, 1.3
    single = CGMRES(
        bounded_compiled,
        horizon=1.0,
        steps=N,
        sampling_time=Ts,
        zeta=zeta,
        kmax=3 * N,
        alpha=0.5,
    )
    x0, p = np.array([0.4, -0.3]), np.array([0.7])
    single.initialize(t0, x0, p)
    core = MultipleShootingCore(bounded_compiled, N, 1.0, 0.5, kmax=N, min_dummy=0.0)
    perturbed_point(core, t, t - t0, x0, p, np.random.default_rng(5), bounded=True)
    core.rollout(t, t - t0, x0, p)  # consistent states and costates
    z = core.solution
    single.set_solution(z)
    single.update(t, x0, p)
    stats = core.step(t, t - t0, x0, p, Ts, zeta)
    assert stats[STAT_STATUS] == STATUS_OK
    du_single = (single.solution[:, 0] - z[:, 0]) / Ts
    du_multiple = (core.solution[:, 0] - z[:, 0]) / Ts
    assert np.abs(du_multiple - du_single).max() <= 1e-5 * np.abs(du_single).max()


def test_lq_closed_loop_follows_the_riccati_feedback(lq_compiled):
    T, N, Ts = 1.0, 20, 1e-3
    core = MultipleShootingCore(lq_compiled, N, T, kmax=N)
    K0 = riccati_first_gain(T, N)
    x = np.array([1.0, 0.0])
    _, _, zs = core.zero_horizon(0.0, x, [], np.zeros(1), 1e-10, 20)
    core.reset(0.0, x, [], zs)
    f = lambda t, xx, uu: A @ xx + B @ uu  # noqa: E731
    errors = []
    for k in range(2000):
        t = k * Ts
        stats = core.step(t, t, x, [], Ts, 1 / Ts)
        assert stats[STAT_STATUS] == STATUS_OK
        u = core.inputs[0]
        if t >= 0.5 and np.linalg.norm(x) > 0.25:
            errors.append(abs(u[0] - (-K0 @ x)[0]) / (np.linalg.norm(K0) * np.linalg.norm(x)))
        x = rk4_step(f, t, x, u, Ts)
    assert len(errors) > 500
    assert max(errors) < 1e-3
    assert stats[STAT_RESIDUAL] < 1e-4


def run_cartpole(compiled, kmax):
    """AutoGenU's cart-pole as its notebook generates main.cpp: multiple shooting,
    T_f = 2 s fixed (alpha = 0), N = 100, Ts = 1 ms, zeta = 1000, 10 s; plant RK4
    with the input of the previous update; zero-horizon start from u = 0.01."""
    N, Ts, zeta = 100, 1e-3, 1000.0
    core = MultipleShootingCore(compiled, N, 2.0, 0.0, kmax=kmax, min_dummy=1e-3)
    x, p = np.zeros(4), np.zeros(0)
    v0 = math.sqrt(15.0**2 - 0.01**2)
    _, _, zs = core.zero_horizon(0.0, x, p, np.array([0.01, v0, 0.1 / (2 * v0)]), 1e-6, 50)
    core.reset(0.0, x, p, zs)
    plant = lambda t, xx, uu: cartpole.reference_dynamics(xx, uu[0])  # noqa: E731
    steps = 10_000
    log = np.zeros((steps, 6))
    for k in range(steps):
        t = k * Ts
        u = core.solution[0, :1]
        x_next = rk4_step(plant, t, x, u, Ts)
        stats = core.step(t, t, x, p, Ts, zeta)
        assert stats[STAT_STATUS] < FIRST_FAILURE, (t, stats)
        log[k] = (t, u[0], x[1], stats[STAT_RESIDUAL], stats[STAT_MIN_DUMMY], 0.0)
        log[k, 5] = stats[STAT_MIN_MULTIPLIER]
        x = x_next
    return log


@pytest.mark.parametrize(
    ("kmax", "u_excess", "theta_error"),
    [(5, 0.01, 0.05), (10, 0.001, 0.02)],
)
def test_cartpole_swing_up_with_autogenu_settings(cartpole_compiled, kmax, u_excess, theta_error):
    """Measured (kmax 5 / 10): max |u| 15.089 / 14.9999 N, |theta - pi| over 5-10 s
    0.041 / 0.0085 rad, ||F|| over 5-10 s median 1.8e-3, max 1.1e-2 (the floor is
    forward-difference rounding amplified along the unstable pole; fd_epsilon 1e-6
    lowers it to 1e-4)."""
    log = run_cartpole(cartpole_compiled, kmax)
    t, u, theta, residual, min_v, min_mu = log.T
    assert np.all(min_v > 0.0) and np.all(min_mu > 0.0)  # interior branch throughout
    assert np.abs(u).max() > 14.9  # the bound is active during the swing-up
    assert np.abs(u).max() <= 15.0 * (1.0 + u_excess)
    late = t >= 5.0
    assert np.abs(theta[late] - math.pi).max() <= theta_error
    assert np.median(residual[late]) <= 5e-3
    assert residual[late].max() <= 2e-2


def bound_core(compiled, **kw):
    core = MultipleShootingCore(compiled, 4, 1.0, **kw)
    x0, p = np.array([0.2, 0.1]), np.array([0.5])
    z = np.tile([0.3, 1.0, 0.05], (4, 1))
    z[:, 1] = np.sqrt(-(z[:, 0] + 1.0) * (z[:, 0] - 1.5))
    core.set_solution(z)
    core.rollout(0.0, 0.0, x0, p)
    return core, x0, p


def near_bound_point(compiled, tau):
    """A point whose exact continuation step takes one bound multiplier through zero."""
    core, x0, p = bound_core(compiled, kmax=4, min_dummy=0.0, tau=tau)
    z = core.solution
    z[1, 1], z[1, 2] = 0.05, 1.0  # small v, mu = w / (2 v): a large v step drags mu down
    core.set_solution(z, core.states, core.costates)
    return core, x0, p


def test_fraction_to_boundary_shortens_a_continuation_step_as_a_whole(bounded_compiled):
    core, x0, p = near_bound_point(bounded_compiled, 0.9)
    z = core.solution
    system = FullSystem(core, 0.0, 0.0, x0, p)
    w = system.current()
    Ts, zeta = 0.01, 100.0
    rate = system.exact_rate(w, zeta, newton=False)
    zr = rate[: z.size].reshape(z.shape)
    assert (z[:, 2] + Ts * zr[:, 2]).min() < 0.0  # the unlimited step crosses zero
    fractions = [0.9 * z[i, c] / (-Ts * zr[i, c]) for i in range(4) for c in (1, 2) if zr[i, c] < 0]
    expected_s = min(1.0, *fractions)
    stats, w_new = system.step(w, Ts, zeta, newton=False)
    assert stats[STAT_STATUS] == STATUS_STEP_LIMITED
    s = stats[STAT_STEP_FRACTION]
    assert 0.0 < s < 1.0
    assert s == pytest.approx(expected_s, rel=1e-3)  # h |dmu| / mu = 2e-4: FD curvature
    # every variable moved by the same fraction of the exact step
    assert np.abs((w_new - w) - s * Ts * rate).max() <= 1e-3 * np.abs(s * Ts * rate).max()
    z_new = core.solution
    assert np.all(z_new[:, 1:] >= (1 - 0.9) * z[:, 1:] - 1e-12)
    assert stats[STAT_MIN_MULTIPLIER] == pytest.approx(z_new[:, 2].min())


def test_fraction_to_boundary_cuts_a_newton_step_per_entry(bounded_compiled):
    core, x0, p = near_bound_point(bounded_compiled, 0.9)
    z = core.solution
    system = FullSystem(core, 0.0, 0.0, x0, p)
    w = system.current()
    step = system.exact_rate(w, 1.0, newton=True)  # Ts = 1, zeta = 1: the Newton step
    zstep = step[: z.size].reshape(z.shape)
    floor = (1 - 0.9) * z
    limited = np.zeros(z.shape, dtype=bool)
    limited[:, 1:] = z[:, 1:] + zstep[:, 1:] < floor[:, 1:]
    assert 0 < limited.sum() < 2 * z.shape[0]  # some v or mu_b, not all
    stats, w_new = system.step(w, 1.0, 1.0, newton=True)
    assert stats[STAT_STATUS] == STATUS_STEP_LIMITED
    cut = 0.9 * z[limited] / (-zstep[limited])
    s = stats[STAT_STEP_FRACTION]
    assert s < 0.5  # a whole-step rule would have scaled every unknown by s
    assert s == pytest.approx(cut.min(), rel=1e-4)  # the core's products: forward differences
    # the limited entries stop at (1 - tau) of their value ...
    z_new = core.solution
    assert np.allclose(z_new[limited], floor[limited], rtol=1e-12, atol=0)
    # ... every other unknown (inputs, other bounds, states, costates) takes the exact step
    free = np.concatenate([~limited.ravel(), np.ones(w.size - z.size, dtype=bool)])
    taken = w_new - w
    assert np.abs(taken[free] - step[free]).max() <= 1e-5 * np.abs(step[free]).max()
    assert np.all(z_new[:, 1:] > 0.0)  # on the interior branch
    assert stats[STAT_MIN_MULTIPLIER] == pytest.approx(z_new[:, 2].min())
    assert stats[STAT_MIN_DUMMY] == pytest.approx(z_new[:, 1].min())


def test_fraction_to_boundary_zero_turns_the_rule_off(bounded_compiled):
    core, x0, p = near_bound_point(bounded_compiled, 0.0)
    before = core.solution
    stats = core.step(0.0, 0.0, x0, p, 0.01, 100.0)
    # the exact step is taken, the multiplier goes negative and the step is refused
    assert stats[STAT_STATUS] == STATUS_WRONG_BRANCH
    assert stats[STAT_MIN_MULTIPLIER] < 0.0
    assert np.array_equal(core.solution, before)


def test_min_dummy_clip_acts_after_the_step(bounded_compiled):
    core, x0, p = bound_core(bounded_compiled, kmax=4, min_dummy=2.0)
    before = core.solution
    stats = core.step(0.0, 0.0, x0, p, 1e-3, 100.0)
    assert np.all(before[:, 1] < 1.3)
    assert stats[STAT_STATUS] == STATUS_STEP_LIMITED  # every v was clipped up to 2
    assert stats[STAT_STEP_FRACTION] == 1.0
    assert np.all(core.solution[:, 1] == 2.0)
    assert stats[STAT_MIN_DUMMY] == 2.0


def test_projection_sets_each_multiplier_on_its_own_row(bounded_compiled):
    core, x0, p = bound_core(bounded_compiled, kmax=4, project=True)
    core.step(0.0, 0.0, x0, p, 1e-3, 100.0)
    z = core.solution
    assert np.allclose(z[:, 2], 0.1 / (2 * z[:, 1]), rtol=1e-14)


def test_a_negative_multiplier_is_refused_as_wrong_branch(bounded_compiled):
    core, x0, p = bound_core(bounded_compiled, kmax=4)
    z = core.solution
    z[2, 2] = -0.05
    core.set_solution(z, core.states, core.costates)
    before = (core.solution, core.states, core.costates)
    stats = core.step(0.0, 0.0, x0, p, 1e-3, 100.0)
    assert stats[STAT_STATUS] == STATUS_WRONG_BRANCH
    assert stats[STAT_MIN_MULTIPLIER] < 0.0
    for old, new in zip(before, (core.solution, core.states, core.costates), strict=True):
        assert np.array_equal(old, new)


def test_a_nan_model_is_refused_and_leaves_the_solution(lq_compiled):
    x, u = sp.symbols("x u")
    # test_cgmres.py's NaN plant (same statement and name: its generated module)
    ocp = OCP([x], [u], [], [sp.sqrt(x) + u], x**2 + u**2, x**2, name="sqrt_plant")
    core = MultipleShootingCore(compile_ocp(ocp), 10, 1.0, kmax=5)
    core.reset(0.0, [1.0], [], np.zeros(1))
    before = (core.solution, core.states, core.costates, core.rate)
    stats = core.step(0.0, 0.0, [-1.0], [], 0.01, 100.0)  # sqrt of a negative state
    assert stats[STAT_STATUS] == STATUS_NONFINITE_RESIDUAL
    assert math.isnan(stats[STAT_RESIDUAL])
    for old, new in zip(
        before, (core.solution, core.states, core.costates, core.rate), strict=True
    ):
        assert np.array_equal(old, new)


def test_a_diverging_residual_is_refused(lq_compiled):
    core = MultipleShootingCore(lq_compiled, 10, 1.0, kmax=5, max_residual=1e-6)
    core.reset(0.0, [1.0, 0.0], [], np.zeros(1))
    before = core.solution
    stats = core.step(0.0, 0.0, [1.0, 0.0], [], 0.01, 100.0)
    assert stats[STAT_STATUS] == STATUS_DIVERGED
    assert np.array_equal(core.solution, before)


def test_residual_after_is_measured_at_the_predicted_next_point(bounded_compiled):
    core, x0, p = bound_core(bounded_compiled, kmax=4, check_after=True)
    Ts = 1e-3
    stats = core.step(0.2, 0.2, x0, p, Ts, 1 / Ts)
    u0 = core.inputs[0]
    x1 = x0 + Ts * bounded_compiled.dynamics(0.2, x0, u0, p)
    F = core.residual_vector(0.2 + Ts, 0.2 + Ts, x1, p)
    assert stats[STAT_RESIDUAL_AFTER] == pytest.approx(np.linalg.norm(F), rel=1e-12)
    assert stats[STAT_RESIDUAL_AFTER] < stats[STAT_RESIDUAL]
    plain, x0, p = bound_core(bounded_compiled, kmax=4)
    assert math.isnan(plain.step(0.2, 0.2, x0, p, Ts, 1 / Ts)[STAT_RESIDUAL_AFTER])


def test_predicted_states_are_a_forward_simulation(bounded_compiled):
    core, x0, p = bound_core(bounded_compiled, kmax=4)
    core.set_solution(core.solution, core.states + 1.0)  # shooting states off the rollout
    predicted = core.predicted_states(0.0, 0.0, x0, p)
    dt = 1.0 / 4
    x = x0.copy()
    for i in range(4):
        assert np.allclose(predicted[i], x, rtol=0, atol=1e-14)
        x = x + dt * bounded_compiled.dynamics(i * dt, x, core.inputs[i], p)
    assert np.allclose(predicted[4], x, rtol=0, atol=1e-14)


def test_settings_namedtuple_form_and_module_for(lq_compiled):
    fields = "n_steps horizon alpha h kmax max_residual max_abs min_dummy tau dummy_weight"
    Settings = namedtuple("Settings", fields + " project condensed check_after")
    settings = Settings(7, 1.5, 0.0, 1e-8, 50, 1e8, 1e8, 1e-3, 0.995, 0.1, True, True, False)
    core = MultipleShootingCore(lq_compiled, settings)
    assert (core.steps, core.kmax, core.dimension) == (7, 7, 7)
    x = np.array([1.0, 0.5])
    core.reset(0.0, x, [], np.zeros(1))
    assert core.step(0.0, 0.0, x, [], 0.01, 100.0, kmax=3)[STAT_ITERATIONS] == 3
    assert core.step(0.0, 0.0, x, [], 0.01, 100.0)[STAT_ITERATIONS] == 7
    core.settings = core.settings._replace(kmax=2, max_residual=1e-9)
    assert core.kmax == 2
    assert core.step(0.0, 0.0, x, [], 0.01, 100.0)[STAT_STATUS] == STATUS_DIVERGED
    with pytest.raises(ProblemDefinitionError, match="n_steps cannot change"):
        core.settings = core.settings._replace(n_steps=8)
    assert core.module is lq_compiled.module_for("multiple")
    assert lq_compiled.module_for("single") is lq_compiled.module
    assert "multiple" in core.module.__name__ and core.module is not lq_compiled.module
    with pytest.raises(ProblemDefinitionError, match="unknown template"):
        lq_compiled.module_for("triple")
    with pytest.raises(ProblemDefinitionError, match="tau"):
        MultipleShootingCore(lq_compiled, 5, 1.0, tau=1.0)


def test_shift_moves_solution_states_and_costates_together(bounded_compiled):
    core, x0, p = bound_core(bounded_compiled, kmax=4)
    z = core.solution
    z[:, 0] = [0.1, 0.2, 0.3, 0.4]
    core.set_solution(z)
    core.rollout(0.0, 0.0, x0, p)
    z, xs, lam = core.solution, core.states, core.costates
    core.shift(1)
    assert np.array_equal(core.solution, np.vstack([z[1:], z[-1:]]))
    assert np.array_equal(core.states[1:], np.vstack([xs[2:], xs[-1:]]))
    assert np.array_equal(core.costates, np.vstack([lam[1:], lam[-1:]]))
    assert np.all(core.rate == 0.0)
