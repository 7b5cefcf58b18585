"""CGMRES: settings validation, loud failures, and the LQ problem against Riccati."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

from ccmpc.errors import InvalidArgumentError, ProblemDefinitionError, SolverError
from ccmpc.ocp import CGMRES, OCP
from ccmpc.ocp.closed_loop import rk4_step
from ccmpc.ocp.status import SolverStatus

pytestmark = pytest.mark.unit

A = np.array([[0.0, 1.0], [-1.0, -0.2]])  # lightly damped oscillator
B = np.array([[0.0], [1.0]])
Q = np.diag([1.0, 0.5])
R = np.array([[0.1]])
S = np.diag([2.0, 1.0])


def lq_problem() -> OCP:
    x = sp.symbols("x0 x1")
    u = sp.symbols("u0")
    X = sp.Matrix(x)
    U = sp.Matrix([u])
    f = sp.Matrix(A) * X + sp.Matrix(B) * U
    L = ((X.T * sp.Matrix(Q) * X)[0] + (U.T * sp.Matrix(R) * U)[0]) / 2
    phi = (X.T * sp.Matrix(S) * X)[0] / 2
    return OCP(x, [u], [], f, L, phi, name="lq_oscillator")


def riccati_first_gain(T: float, N: int) -> np.ndarray:
    """Finite-horizon Riccati gain K_0 of the Euler-discretised problem."""
    dt = T / N
    Ad = np.eye(2) + dt * A
    Bd = dt * B
    P = S.copy()
    K = None
    for _ in range(N):
        K = np.linalg.solve(dt * R + Bd.T @ P @ Bd, Bd.T @ P @ Ad)
        P = dt * Q + Ad.T @ P @ (Ad - Bd @ K)
    return K


def test_lq_first_input_equals_riccati_feedback():
    T, N, Ts = 1.0, 20, 0.001
    solver = CGMRES(lq_problem(), horizon=T, steps=N, sampling_time=Ts, zeta=1 / Ts, kmax=N)
    K0 = riccati_first_gain(T, N)
    x = np.array([1.0, 0.0])
    solver.initialize(0.0, x)
    f = lambda t, xx, uu: A @ xx + B @ uu  # noqa: E731
    errors = []
    for k in range(2000):
        t = k * Ts
        u = solver.update(t, x)
        # Compare once the continuation has converged (t >= 0.5 s) and while the state
        # is well away from the origin: the continuation keeps an absolute residual
        # floor of order Ts^2 (about 1e-6 here), which is no relative accuracy at x -> 0.
        if t >= 0.5 and np.linalg.norm(x) > 0.25:
            expected = -K0 @ x
            # relative to the size of the feedback at this state (|u*| itself crosses 0)
            errors.append(abs(u[0] - expected[0]) / (np.linalg.norm(K0) * np.linalg.norm(x)))
        x = rk4_step(f, t, x, u, Ts)
    assert len(errors) > 500
    assert max(errors) < 1e-3
    assert solver.residual_norm < 1e-4


def make_solver(**overrides):
    args = dict(horizon=1.0, steps=10, sampling_time=0.01, zeta=100.0, kmax=5)
    args.update(overrides)
    return CGMRES(lq_problem(), **args)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"horizon": 0.0}, "horizon must be positive"),
        ({"horizon": -1.0}, "horizon must be positive"),
        ({"steps": 0}, "steps must be a positive integer"),
        ({"steps": 2.5}, "steps must be a positive integer"),
        ({"kmax": 0}, "kmax must be a positive integer"),
        ({"sampling_time": 0.0}, "sampling_time must be positive"),
        ({"zeta": 200.0}, "zeta * sampling_time = 2 > 1"),
        ({"alpha": -1.0}, "alpha must be >= 0"),
        ({"fd_epsilon": 0.0}, "fd_epsilon must be positive"),
    ],
)
def test_bad_settings_raise(overrides, message):
    with pytest.raises(ProblemDefinitionError) as info:
        make_solver(**overrides)
    assert message in str(info.value)


def test_update_checks_its_arguments():
    solver = make_solver()
    with pytest.raises(SolverError, match="call initialize"):
        solver.update(0.0, [1.0, 0.0])
    solver.initialize(0.0, [1.0, 0.0])
    with pytest.raises(InvalidArgumentError, match=r"x has 3 entries but .* expects 2"):
        solver.update(0.0, [1.0, 0.0, 0.0])
    with pytest.raises(InvalidArgumentError, match=r"params has 1 entries but .* expects 0"):
        solver.update(0.0, [1.0, 0.0], [1.0])
    with pytest.raises(InvalidArgumentError, match="NaN"):
        solver.update(0.0, [math.nan, 0.0])


def test_kmax_is_clipped_to_the_dimension():
    assert make_solver(kmax=500).kmax == 10


def test_non_finite_residual_raises_with_advice():
    x, u = sp.symbols("x u")
    ocp = OCP([x], [u], [], [sp.sqrt(x) + u], x**2 + u**2, x**2, name="sqrt_plant")
    solver = CGMRES(ocp, horizon=1.0, steps=10, sampling_time=0.01, zeta=100, kmax=5)
    solver.initialize(0.0, [1.0])
    before = solver.solution
    with pytest.raises(SolverError) as info:
        solver.update(0.0, [-1.0])  # sqrt of a negative state: NaN everywhere
    text = str(info.value)
    assert "not finite" in text and "singular points" in text
    assert info.value.info.status is SolverStatus.NONFINITE_RESIDUAL
    assert solver.last_step.status is SolverStatus.NONFINITE_RESIDUAL
    assert np.array_equal(solver.solution, before), "a failed update must not move U"


def test_diverging_residual_raises_instead_of_returning_garbage():
    solver = make_solver(max_residual=1e-6)
    solver.initialize(0.0, [1.0, 0.0])
    with pytest.raises(SolverError, match="exceeds max_residual"):
        for k in range(5):
            solver.update(k * 0.01, [1.0, 0.0])


def test_zero_horizon_newton_solves_the_one_stage_problem():
    solver = make_solver()
    x0 = np.array([0.3, -0.2])
    residual = solver.initialize(0.0, x0)
    # zero horizon: lambda = S x0, H_u = R u + B^T lambda = 0
    expected = -np.linalg.solve(R, B.T @ S @ x0)
    assert residual < 1e-8
    assert np.allclose(solver.inputs, expected[0])


def test_condensed_step_equals_full_step_when_gmres_is_exact(cartpole_compiled):
    rng = np.random.default_rng(0)
    kw = dict(horizon=2.0, steps=10, sampling_time=1e-3, zeta=1000.0)
    full = CGMRES(cartpole_compiled, kmax=30, condense_bounds=False, **kw)
    condensed = CGMRES(cartpole_compiled, kmax=10, condense_bounds=True, **kw)
    x = rng.normal(size=4)
    for s in (full, condensed):
        s.initialize(0.0, x, u_guess=[0.01])
    z = full.solution
    z[:, 0] += rng.normal(size=10)
    z[:, 1] = np.sqrt(225 - z[:, 0] ** 2) + 0.3 * rng.normal(size=10)
    z[:, 2] *= 1 + rng.random(10)
    steps = []
    for s in (full, condensed):
        s.set_solution(z)
        s.update(0.0, x)
        steps.append((s.solution - z) / s.sampling_time)
    # identical up to the forward-difference error of the full system's v/mu rows
    assert np.abs(steps[1] - steps[0]).max() <= 1e-4 * np.abs(steps[0]).max()


def test_horizon_grows_when_alpha_is_positive():
    solver = make_solver(alpha=2.0)
    solver.initialize(1.0, [1.0, 0.0])
    assert solver.horizon_at(1.0) == 0.0
    assert solver.horizon_at(2.0) == pytest.approx(1.0 - math.exp(-2.0))
    fixed = make_solver()
    fixed.initialize(1.0, [1.0, 0.0])
    assert fixed.horizon_at(1.0) == 1.0


def test_refine_solves_the_full_horizon_lq_problem_in_one_newton_step():
    T, N = 1.0, 20
    solver = CGMRES(lq_problem(), horizon=T, steps=N, sampling_time=0.01, zeta=100.0, kmax=N)
    x = np.array([0.7, -0.4])
    solver.initialize(0.0, x)
    assert np.linalg.norm(solver.optimality_residual(0.0, x)) > 1e-2  # zero-horizon guess
    solver.refine(0.0, x, iterations=2)
    assert np.linalg.norm(solver.optimality_residual(0.0, x)) < 1e-6
    expected = -riccati_first_gain(T, N) @ x
    assert solver.inputs[0, 0] == pytest.approx(expected[0], rel=1e-6)


@pytest.mark.parametrize("lam", [0.0, 0.01, 0.1])
def test_regularized_newton_step_solves_the_shifted_system(lam):
    """refine with regularization lambda takes dz = -(F_U + lambda I)^-1 F, F_U by
    central differences and numpy.linalg.solve; repeated, it still reaches F = 0
    (the shift changes the path, not the solution)."""
    T, N = 1.0, 6
    solver = CGMRES(
        lq_problem(), horizon=T, steps=N, sampling_time=0.01, zeta=100.0, kmax=N,
        regularization=lam,
    )  # fmt: skip
    x = np.array([0.7, -0.4])
    solver.initialize(0.0, x)
    z = solver.solution.ravel() + np.random.default_rng(4).normal(size=N)

    def F(zz):
        solver.set_solution(zz)
        return solver.optimality_residual(0.0, x).ravel()

    d = 1e-6
    J = np.column_stack([(F(z + d * e) - F(z - d * e)) / (2 * d) for e in np.eye(N)])
    expected = z - np.linalg.solve(J + lam * np.eye(N), F(z))
    solver.set_solution(z)
    solver.refine(0.0, x, iterations=1, tol=0.0)
    step = expected - z
    # up to the forward-difference products (h = 1e-8) of the kernels
    assert np.abs(solver.solution.ravel() - expected).max() <= 1e-4 * np.abs(step).max()
    if lam > 0:  # and clearly not the plain Newton step
        newton = -np.linalg.solve(J, F(z))
        assert np.abs(newton - step).max() > 100 * 1e-4 * np.abs(step).max()
        solver.set_solution(expected)
    solver.refine(0.0, x, iterations=200, tol=1e-10)
    assert np.linalg.norm(solver.optimality_residual(0.0, x)) < 1e-8
    assert solver.inputs[0, 0] == pytest.approx((-riccati_first_gain(T, N) @ x)[0], rel=1e-6)


def test_regularization_is_validated():
    with pytest.raises(ProblemDefinitionError, match="regularization must be >= 0"):
        make_solver(regularization=-1.0)
    with pytest.raises(ProblemDefinitionError, match="single shooting"):
        make_solver(regularization=1.0, shooting="multiple")


def test_a_diverging_continuation_is_reported_then_refused():
    """Feeding states that grow tenfold per step (a plant far from the model): the
    residual growth is flagged on steps that are still taken, then the step that
    crosses max_residual is refused as DIVERGED and leaves U unchanged."""
    solver = make_solver(max_residual=1e6)
    x = np.array([1.0, 0.0])
    solver.initialize(0.0, x)
    seen = []
    with pytest.raises(SolverError) as info:
        for k in range(40):
            solver.update(0.01 * k, x * 10.0**k)
            seen.append(solver.last_step.status)
            before = solver.solution
    assert SolverStatus.RESIDUAL_GROWTH in seen
    assert info.value.info.status is SolverStatus.DIVERGED
    assert np.array_equal(solver.solution, before)


def _hard_bound_problem() -> OCP:
    """A scalar integrator whose input is bounded to (-0.1, 0.1)."""
    x, u = sp.symbols("x u")
    return OCP([x], [u], [], [u], x**2 + 0.1 * u**2, x**2, input_bounds=[(-0.1, 0.1)],
               name="hard_bound")  # fmt: skip


def test_wrong_branch_is_refused_when_the_safeguards_are_off():
    """A plan whose input lies just outside its bound with a small dummy input: the
    bound row (u - lo)(u - hi) + v^2 > 0 asks v^2 to shrink, and the step dv ~ -C/2v
    carries v through zero. AutoGenU's raw construction (no clip, no
    fraction-to-boundary, no input projection) is refused as WRONG_BRANCH; the
    default one takes a limited step and keeps v >= min_dummy and mu > 0."""
    ocp = _hard_bound_problem()
    kw = dict(horizon=1.0, steps=10, sampling_time=0.01, zeta=100.0, kmax=10)
    z = np.tile([0.15, 1e-3, 1.0], (10, 1))  # [u, v, mu] per stage, u outside (-0.1, 0.1)
    raw = CGMRES(ocp, min_dummy=0.0, fraction_to_boundary=0.0, project_inputs=False, **kw)
    raw.initialize(0.0, [0.0])
    raw.set_solution(z)
    with pytest.raises(SolverError) as info:
        raw.update(0.0, [0.0])
    assert info.value.info.status is SolverStatus.WRONG_BRANCH
    assert np.array_equal(raw.solution, z), "a refused step must not move U"
    safe = CGMRES(ocp, **kw)
    safe.initialize(0.0, [0.0])
    safe.set_solution(z)
    safe.update(0.0, [0.0])
    assert safe.last_step.status is SolverStatus.STEP_LIMITED
    assert safe.dummy_inputs.min() >= safe.min_dummy and safe.multipliers.min() > 0.0
    assert safe.last_step.min_dummy == safe.dummy_inputs.min()


def _bound_problem() -> OCP:
    x, u, w = sp.symbols("x u w")
    return OCP([x], [u, w], [], [u + w], x**2 + 0.1 * u**2 + w**2, x**2,
               input_bounds=[(-0.3, 0.1), None], name="offset_bound")  # fmt: skip


@pytest.mark.parametrize("shooting", ["single", "multiple"])
def test_kernels_see_the_workspace_arrays_of_the_python_side(shooting):
    """The entry points rebuild the workspace from their argument list by position
    (fixed by the template, not by the problem). workspace_views returns what the
    kernels see: the same memory and shapes as the Python side's arrays, for a
    problem with bounded and free inputs. Swapping two arrays of the same shape in
    the argument list is caught."""
    solver = CGMRES(_bound_problem(), horizon=1.0, steps=4, sampling_time=0.01, zeta=100.0,
                    kmax=3, shooting=shooting)  # fmt: skip
    core = solver._core
    core.check_layout()
    args = list(core._args)
    i, j = next(
        (i, j)
        for i in range(len(args))
        for j in range(i + 1, len(args))
        if args[i].shape == args[j].shape and args[i].dtype == args[j].dtype
    )
    args[i], args[j] = args[j], args[i]
    core._args = tuple(args)
    with pytest.raises(RuntimeError, match="layout mismatch"):
        core.check_layout()


@pytest.mark.parametrize("shooting", ["single", "multiple"])
def test_projection_kernel_against_its_definition(shooting):
    """project_stage_inputs at random stage vectors: an input outside [lo, hi] moves
    onto the circle (u - c)^2 + v^2 = r^2 along the ray from (c, 0) (so v keeps its
    sign), inside inputs and every other entry stay bit for bit."""
    solver = CGMRES(_bound_problem(), horizon=1.0, steps=4, sampling_time=0.01, zeta=100.0,
                    kmax=4, shooting=shooting)  # fmt: skip
    module = solver.compiled.module_for(shooting)
    c, r = -0.1, 0.2
    rng = np.random.default_rng(3)
    moved_any = kept_any = False
    for _ in range(400):
        z = np.concatenate([rng.uniform(-0.6, 0.4, 1), rng.normal(size=1),
                            rng.uniform(-0.3, 0.3, 1), rng.uniform(0, 2, 1)])  # fmt: skip
        z0 = z.copy()
        moved = module.project_stage_inputs(z, 0)
        outside = abs(z0[0] - c) > r
        assert moved == outside
        assert z[1] == z0[1] and z[3] == z0[3]  # the free input and mu_b untouched
        if outside:
            moved_any = True
            assert math.isclose((z[0] - c) ** 2 + z[2] ** 2, r * r, rel_tol=1e-12)
            scale = (z[0] - c) / (z0[0] - c)
            assert 0 < scale < 1 and math.isclose(z[2], scale * z0[2], rel_tol=1e-12,
                                                  abs_tol=1e-15)  # fmt: skip
            assert -0.3 - 1e-12 <= z[0] <= 0.1 + 1e-12
        else:
            kept_any = True
            assert np.array_equal(z, z0)
    assert moved_any and kept_any


@pytest.mark.parametrize("shooting", ["single", "multiple"])
def test_projection_keeps_every_stage_within_its_bound(shooting):
    """A plan whose inputs all lie outside their bound: after one step with the
    (default) projection every stage's input is inside; without it the step leaves
    them outside (the bound row holds only up to its residual)."""
    ocp = _hard_bound_problem()
    # zeta Ts = 0.1: the step removes a tenth of the residual, as a lagging
    # continuation does, so without the projection the inputs stay outside
    kw = dict(horizon=1.0, steps=10, sampling_time=0.01, zeta=10.0, kmax=10,
              shooting=shooting)  # fmt: skip
    z = np.tile([0.15, 0.05, 1.0], (10, 1))
    results = {}
    for project in (True, False):
        solver = CGMRES(ocp, project_inputs=project, **kw)
        solver.initialize(0.0, [0.0])
        solver.set_solution(z)
        solver.update(0.0, [0.0])
        results[project] = solver.inputs[:, 0]
    assert np.abs(results[True]).max() <= 0.1 * (1 + 1e-12)
    assert np.abs(results[False]).max() > 0.11


def test_input_step_limit_scales_the_whole_step():
    """With input_step_limit, no bounded input of any stage moves by more than that
    fraction of its range in one step; the step keeps its direction (scaled as a
    whole) and is reported as STEP_LIMITED with the fraction taken."""
    ocp = _hard_bound_problem()
    kw = dict(horizon=1.0, steps=10, sampling_time=0.01, zeta=100.0, kmax=30)
    # without the input projection, which would move the free step's inputs as well
    free = CGMRES(ocp, project_inputs=False, **kw)
    limited = CGMRES(ocp, input_step_limit=0.001, project_inputs=False, **kw)
    for solver in (free, limited):
        solver.initialize(0.0, [0.0])
    z0 = free.solution
    free.update(0.0, [2.0])  # a jump of the state: a large step of every input
    limited.update(0.0, [2.0])
    step_free = free.solution - z0
    step_limited = limited.solution - z0
    assert np.abs(step_free[:, 0]).max() > 0.0002  # the unlimited step is larger
    assert np.abs(step_limited[:, 0]).max() <= 0.0002 * (1 + 1e-9)  # 0.1 % of the range 0.2
    info = limited.last_step
    assert info.status is SolverStatus.STEP_LIMITED and 0 < info.step_fraction < 1
    ratio = step_limited[:, 0] / step_free[:, 0]
    assert np.allclose(ratio, info.step_fraction, rtol=1e-6)


def lq_tracking_problem() -> OCP:
    """The LQ oscillator tracking a parameter: the first state's target p0."""
    x = sp.symbols("x0 x1")
    (u,) = sp.symbols("u0:1")
    (r,) = sp.symbols("r0:1")
    f = [x[1], -x[0] - 0.2 * x[1] + u]
    L = ((x[0] - r) ** 2 + 0.5 * x[1] ** 2 + 0.1 * u**2) / 2
    phi = (x[0] - r) ** 2 + x[1] ** 2 / 2
    return OCP(x, [u], [r], f, L, phi, name="lq_tracking")


@pytest.mark.parametrize("shooting", ["single", "multiple"])
def test_update_takes_any_vector_form_and_refuses_nonfinite_arrays(shooting):
    """update() passes 1-D float64 arrays straight to the kernel (which checks their
    finiteness) and converts everything else: every form of the same numbers gives
    the same step, bit for bit, and NaN or inf in an array is refused before the
    solution moves, with the message of the converting path."""
    kw = dict(horizon=1.0, steps=10, sampling_time=0.01, zeta=100.0, kmax=5, shooting=shooting)
    solvers = [CGMRES(lq_tracking_problem(), **kw) for _ in range(4)]
    x = np.array([0.5, -0.25])
    wide = np.array([[0.5, 9.0], [-0.25, 9.0]])[:, 0]  # non-contiguous view
    forms = [
        (x, np.array([1.0])),
        ([0.5, -0.25], [1.0]),
        (wide, (1.0,)),
        (x.reshape(1, 2), np.array([[1.0]])),
    ]
    assert not wide.flags.c_contiguous
    inputs = []
    for solver, (xs, ps) in zip(solvers, forms, strict=True):
        solver.initialize(0.0, x, [1.0])
        inputs.append([solver.update(0.01 * k, xs, ps) for k in range(5)])
    for other in inputs[1:]:
        assert np.array_equal(np.array(other), np.array(inputs[0]))
    solver = solvers[0]
    before, last = solver.solution, solver.last_step
    for bad_x, bad_p, name in [
        (np.array([math.nan, 0.0]), np.array([1.0]), "x"),
        (np.array([0.0, math.inf]), np.array([1.0]), "x"),
        (x, np.array([math.nan]), "params"),
    ]:
        with pytest.raises(InvalidArgumentError, match=f"{name} contains NaN or infinite"):
            solver.update(0.05, bad_x, bad_p)
        with pytest.raises(InvalidArgumentError, match=f"{name} contains NaN or infinite"):
            solver.refine(0.05, bad_x, bad_p, iterations=1)
    assert np.array_equal(solver.solution, before)
    assert solver.last_step == last
    with pytest.raises(InvalidArgumentError, match="params has 2 entries"):
        solver.update(0.05, x, np.array([1.0, 2.0]))


def test_last_step_is_built_from_the_step_that_ran():
    """The StepInfo of last_step (built on access) matches the kernel's statistics of
    that step, also when it is read only after later calls that do not step."""
    solver = make_solver()
    x = np.array([1.0, 0.0])
    solver.initialize(0.0, x)
    solver.update(0.0, x)
    residual = solver.residual_norm
    solver.optimality_residual(0.0, x)  # evaluates F, takes no step
    solver.predicted_states(0.0, x)
    info = solver.last_step
    assert info is solver.last_step  # built once
    assert info == type(info)(**info.__dict__)  # a complete, ordinary StepInfo
    assert info.t == 0.0 and info.residual == residual
    assert info.status in (SolverStatus.OK, SolverStatus.STEP_LIMITED)
    assert info.iterations == 5 and math.isfinite(info.gmres_residual)
    assert solver.gmres_residual == info.gmres_residual
    solver.update(0.01, x)
    assert solver.last_step.t == 0.01 and solver.last_step is not info
    solver.initialize(0.0, x)
    assert solver.last_step is None


def test_a_sustained_residual_is_reported_unconverged_and_reset_by_a_new_plan():
    """A plant that jumps away from the model's prediction at every step keeps ||F||
    high although every step is taken: once it has stayed above unconverged_residual
    for unconverged_steps taken steps in a row the step is UNCONVERGED (not before);
    set_solution and a refine that gets below the threshold start the count afresh."""
    jumped = [np.array([(-1.0) ** k * 3.0, 0.0]) for k in range(12)]
    probe = make_solver()
    probe.initialize(0.0, jumped[0])
    probe.refine(0.0, jumped[0], iterations=50, tol=1e-9)
    probe.update(0.0, jumped[0])
    converged = probe.residual_norm
    probe.update(0.01, jumped[1])
    high = probe.residual_norm
    assert high > 100 * converged  # a jump is far above the converged level
    threshold = math.sqrt(converged * high)
    solver = make_solver(unconverged_residual=threshold, unconverged_steps=4)
    solver.initialize(0.0, jumped[0])
    statuses, residuals = [], []
    for k in range(1, 9):
        solver.update(0.01 * k, jumped[k])
        statuses.append(solver.last_step.status)
        residuals.append(solver.last_step.residual)
    above = [r > threshold for r in residuals]
    assert all(above), residuals  # every step saw a jump
    assert SolverStatus.UNCONVERGED not in statuses[:3]
    assert statuses[3:] == [SolverStatus.UNCONVERGED] * 5
    assert not SolverStatus.UNCONVERGED.failed and "refine" in SolverStatus.UNCONVERGED.message
    solver.set_solution(solver.solution)  # counts afresh: 3 jumped steps are not enough
    for k in range(9, 12):
        solver.update(0.01 * k, jumped[k])
        assert solver.last_step.status is not SolverStatus.UNCONVERGED
    # a refine that ends below the threshold counts afresh too: without the reset the
    # next jumped step would be the 4th in a row
    assert solver.refine(0.12, jumped[11], iterations=50, tol=1e-9) <= threshold
    for k in range(12, 15):
        solver.update(0.01 * k, jumped[k % 12])
        assert solver.last_step.residual > threshold
        assert solver.last_step.status is not SolverStatus.UNCONVERGED
    solver.update(0.15, jumped[3])
    assert solver.last_step.status is SolverStatus.UNCONVERGED


def test_unconverged_monitor_is_off_by_default_and_validated():
    assert make_solver().unconverged_residual == math.inf
    with pytest.raises(ProblemDefinitionError, match="unconverged_residual must be positive"):
        make_solver(unconverged_residual=0.0)
    with pytest.raises(ProblemDefinitionError, match="unconverged_steps must be a positive"):
        make_solver(unconverged_steps=0)
