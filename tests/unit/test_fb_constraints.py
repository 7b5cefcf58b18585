"""Inequality constraints by the Fischer-Burmeister function: problem statement,
validation, and the generated kernels in the stage layout z = [u, mu_c, v, mu_b]."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from ccmpc.errors import ProblemDefinitionError
from ccmpc.examples import mobilerobot
from ccmpc.ocp import OCP, compile_ocp

pytestmark = pytest.mark.unit

x1, x2, u1, u2, p1, t, stray = sp.symbols("x1 x2 u1 u2 p1 t stray")

# A small time-varying problem with a parameter, two user constraints (one on the
# state only, one mixing state, input, parameter and time) and a bound on u1.
CONSTRAINTS = [x1**2 + x2**2 - p1, u1 * x1 + sp.sin(t) * u2 - 1]
BOUND = (-0.7, 1.3)
EPS = [0.01, 0.02, 0.03, 0.04]


def make(**overrides):
    args = dict(
        state=[x1, x2],
        input=[u1, u2],
        params=[p1],
        dynamics=[x2 * sp.cos(x1), u1 + x1 * u2],
        stage_cost=x1**2 + sp.Rational(1, 2) * x2**2 + u1**2 + u1 * u2 + 2 * u2**2,
        terminal_cost=3 * x1**2 + x2**2,
        time=t,
        input_bounds=[BOUND, None],
        constraints=CONSTRAINTS,
    )
    args.update(overrides)
    return OCP(**args)


def h_numpy(tt, x, u, p):
    """The constraints of :func:`make`, typed again in NumPy."""
    return np.array([x[0] ** 2 + x[1] ** 2 - p[0], u[0] * x[0] + np.sin(tt) * u[1] - 1.0])


def fb_numpy(mu, h, eps):
    return np.sqrt(mu**2 + h**2 + eps) - (mu - h)


@pytest.fixture(scope="module")
def dummy_compiled():
    return compile_ocp(make(fb_epsilon=[0.01, 0.02], name="fbtest_dummy"))


@pytest.fixture(scope="module")
def fb_compiled():
    return compile_ocp(make(fb_epsilon=EPS, bound_method="fb", name="fbtest_fb"))


def random_stage(comp, rng):
    ocp = comp.ocp
    x = rng.normal(size=ocp.n_x)
    u = rng.normal(size=ocp.n_u)
    muc = rng.normal(size=ocp.n_constraints)  # any sign: the FB row is defined everywhere
    v = rng.uniform(0.5, 2.0, size=ocp.n_bounds)
    mub = rng.uniform(0.01, 1.0, size=ocp.n_bounds)
    lam = rng.normal(size=ocp.n_x)
    p = rng.normal(size=ocp.n_p)
    return x, np.concatenate([u, muc, v, mub]), lam, p


# ---------------------------------------------------------------- statement
def test_sizes_and_layout_with_dummy_bounds():
    ocp = make()
    assert (ocp.n_u, ocp.n_constraints, ocp.n_uc, ocp.n_bounds, ocp.n_stage) == (2, 2, 4, 1, 6)
    assert len(ocp.constraint_symbols()) == 2
    v, mu = ocp.stage_symbols()
    assert len(v) == len(mu) == 1
    assert ocp.fb_epsilon == (0.01, 0.01)
    assert ocp.bound_method == "dummy"
    assert ocp.fb_input_bounds == ()
    assert [b.index for b in ocp.input_bounds] == [0]


def test_fb_bounds_become_two_constraints_after_the_users():
    ocp = make(bound_method="fb", fb_epsilon=EPS)
    assert (ocp.n_constraints, ocp.n_uc, ocp.n_bounds, ocp.n_stage) == (4, 6, 0, 6)
    assert ocp.stage_symbols() == ((), ())
    assert ocp.input_bounds == ()
    rows = ocp.inequality_constraints()
    assert rows[:2] == tuple(CONSTRAINTS)
    assert sp.simplify(rows[2] - (BOUND[0] - u1)) == 0
    assert sp.simplify(rows[3] - (u1 - BOUND[1])) == 0
    assert ocp.fb_epsilon == tuple(EPS)


def test_hamiltonian_has_one_multiplier_term_per_constraint():
    ocp = make(bound_method="fb", fb_epsilon=EPS)
    H = ocp.hamiltonian()
    for muc, h in zip(ocp.constraint_symbols(), ocp.inequality_constraints(), strict=True):
        assert sp.simplify(sp.diff(H, muc) - h) == 0


def test_constraints_enter_the_cache_key_and_repr():
    base = make()
    assert base.cache_key() == make().cache_key()
    others = [
        make(constraints=CONSTRAINTS[:1]),
        make(constraints=[CONSTRAINTS[0], CONSTRAINTS[1] + 1]),
        make(fb_epsilon=0.02),
        make(bound_method="fb"),
        make(constraints=None),
    ]
    keys = {o.cache_key() for o in others}
    assert base.cache_key() not in keys
    assert len(keys) == len(others)
    text = repr(make(bound_method="fb"))
    assert "n_constraints=4" in text and "bound_method='fb'" in text


def test_matrix_of_constraints_is_accepted():
    ocp = make(constraints=sp.Matrix(CONSTRAINTS))
    assert ocp.constraints == tuple(CONSTRAINTS)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"constraints": [x1 + stray]}, "constraints[0] contains the free symbol(s) stray"),
        ({"constraints": [x1, u2 * stray]}, "constraints[1] contains the free symbol(s) stray"),
        ({"constraints": [x1 + t], "time": None}, "constraints[0] contains the free symbol(s) t"),
        ({"constraints": [sp.Matrix([x1, x2])]}, "constraints[0] must be a scalar"),
        ({"constraints": [[x1, x2]]}, "constraints[0] must be a scalar"),
        ({"constraints": sp.Matrix([[x1, x2], [u1, u2]])}, "list or a column"),
        ({"constraints": [x1 <= 1]}, "is a relation"),
        ({"constraints": x1}, "constraints must be a list"),
        ({"constraints": ["not an expression ("]}, "constraints[0] is not a SymPy expression"),
        ({"fb_epsilon": 0.0}, "fb_epsilon must be positive"),
        ({"fb_epsilon": -1e-3}, "fb_epsilon must be positive"),
        ({"fb_epsilon": float("nan")}, "fb_epsilon must be positive"),
        ({"fb_epsilon": [0.01, 0.0]}, "entry 1, constraints[1]"),
        ({"fb_epsilon": [0.01]}, "fb_epsilon has 1 entries but the problem has 2"),
        ({"fb_epsilon": [0.01, 0.01], "bound_method": "fb"}, "has 4 FB constraint rows"),
        ({"fb_epsilon": "0.01"}, "fb_epsilon must be a number"),
        ({"bound_method": "barrier"}, "bound_method must be one of 'dummy', 'fb'"),
    ],
)
def test_bad_constraint_definitions_raise(overrides, message):
    with pytest.raises(ProblemDefinitionError) as info:
        make(**overrides)
    assert message in str(info.value)


# ------------------------------------------------------------------ kernels
@pytest.mark.parametrize("name", ["dummy_compiled", "fb_compiled"])
def test_kernel_block_declares_the_layout_constants(name, request):
    comp = request.getfixturevalue(name)
    ocp, mod = comp.ocp, comp.module
    nc = ocp.n_constraints
    expected = (ocp.n_x, ocp.n_u, nc, ocp.n_u + nc, ocp.n_bounds, ocp.n_u + nc + 2 * ocp.n_bounds)
    got = (mod.NX, mod.NU, mod.NC, mod.NUC, mod.NB, mod.NZ)
    assert got == expected
    source = comp.path.read_text()
    for const in ("NX", "NU", "NC", "NUC", "NB", "NZ"):
        assert f"\n{const} = " in source


@pytest.mark.parametrize("name", ["dummy_compiled", "fb_compiled"])
def test_fb_rows_equal_the_formula(name, request):
    comp = request.getfixturevalue(name)
    ocp = comp.ocp
    nu, nc = ocp.n_u, ocp.n_constraints
    eps = np.array(ocp.fb_epsilon)
    rng = np.random.default_rng(11)
    for trial in range(20):
        x, z, lam, p = random_stage(comp, rng)
        if trial % 4 == 0:
            z[nu : nu + nc] = 0.0  # also on the kink of the unsmoothed function
        tt = 0.31 * trial
        u, muc = z[:nu], z[nu : nu + nc]
        h = h_numpy(tt, x, u, p)
        if ocp.bound_method == "fb":
            h = np.concatenate([h, [BOUND[0] - u[0], u[0] - BOUND[1]]])
        _, hz = comp.stage_gradients(tt, x, z, lam, p)
        expected = fb_numpy(muc, h, eps)
        assert np.allclose(hz[nu : nu + nc], expected, rtol=1e-12, atol=1e-12)
        # the constraint values themselves, as a kernel
        out = np.empty(nc)
        comp.module.constraint_values(tt, x, u, p, out)
        assert np.allclose(out, h, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("name", ["dummy_compiled", "fb_compiled"])
def test_hamiltonian_rows_match_finite_differences(name, request, central_difference):
    comp = request.getfixturevalue(name)
    ocp = comp.ocp
    nu, nuc, nb = ocp.n_u, ocp.n_uc, ocp.n_bounds
    rng = np.random.default_rng(5)
    for trial in range(5):
        x, z, lam, p = random_stage(comp, rng)
        tt = 0.43 * trial
        hx, hz = comp.stage_gradients(tt, x, z, lam, p)
        fd_x = central_difference(lambda xx: comp.hamiltonian(tt, xx, z, lam, p), x)
        fd_z = central_difference(lambda zz: comp.hamiltonian(tt, x, zz, lam, p), z)
        assert np.abs(hx - fd_x).max() <= 1e-6 * (1.0 + np.abs(fd_x).max())
        # H_u, H_v and the bound rows C_b = H_mu_b are plain derivatives of H
        plain = np.r_[0:nu, nuc : nuc + 2 * nb]
        assert np.abs(hz[plain] - fd_z[plain]).max() <= 1e-6 * (1.0 + np.abs(fd_z).max())
        # dH/dmu_c is the constraint value h_c (the FB row replaces it in hz)
        h = np.empty(ocp.n_constraints)
        comp.module.constraint_values(tt, x, z[:nu], p, h)
        assert np.allclose(fd_z[nu:nuc], h, rtol=1e-6, atol=1e-6)


def test_dummy_rows_sit_after_the_constraint_block(dummy_compiled):
    comp = dummy_compiled
    nuc = comp.ocp.n_uc
    x, z, lam, p = random_stage(comp, np.random.default_rng(2))
    _, hz = comp.stage_gradients(0.2, x, z, lam, p)
    u0, v, mu = z[0], z[nuc], z[nuc + 1]
    lo, hi = BOUND
    assert hz[nuc] == pytest.approx(2 * mu * v - comp.ocp.dummy_weight)
    assert hz[nuc + 1] == pytest.approx((u0 - lo) * (u0 - hi) + v * v)
    out = np.zeros((4, 1))
    comp.module.bound_row_derivatives(z, out)
    assert out[:, 0] == pytest.approx([2 * u0 - lo - hi, 2 * v, 2 * mu, 2 * v])


def test_fb_root_is_the_relaxed_complementarity(fb_compiled):
    """Where a FB row vanishes: mu > 0, h < 0 and mu h = -eps / 2."""
    eps = 0.04
    for h in (-2.0, -0.3, -1e-3):
        mu = -eps / (2 * h)
        assert fb_numpy(mu, h, eps) == pytest.approx(0.0, abs=1e-12)
    # a violated constraint or a negative multiplier leaves a positive residual
    assert fb_numpy(0.5, 0.1, eps) > 0.1
    assert fb_numpy(-0.5, -0.1, eps) > 0.5


def test_mobilerobot_kernels():
    comp = compile_ocp(mobilerobot.problem())
    ocp = comp.ocp
    assert (ocp.n_x, ocp.n_u, ocp.n_constraints, ocp.n_bounds, ocp.n_stage) == (3, 2, 2, 2, 8)
    rng = np.random.default_rng(4)
    for _ in range(10):
        x = rng.normal(size=3) * [2.0, 1.0, 1.0]
        u = rng.normal(size=2)
        got = comp.dynamics(0.0, x, u, [])
        assert np.allclose(got, [u[0] * np.cos(x[2]), u[0] * np.sin(x[2]), u[1]], atol=1e-14)
        h = np.empty(2)
        comp.module.constraint_values(0.0, x, u, np.zeros(0), h)
        assert np.allclose(h, mobilerobot.obstacle_constraints(x), atol=1e-13)
    # the reference moves: phi_x(0, t) = -q_1 v_ref t on X
    g = comp.terminal_gradient(2.0, np.zeros(3), [])
    assert g[0] == pytest.approx(-10.0 * 0.4 * 2.0)


def test_fb_bounded_input_is_clipped_onto_its_bound(fb_compiled):
    """project_stage_inputs with FB bounds: the bounded input is clipped into
    [lo, hi] (np.clip, exactly), every other entry of the stage is left alone, and
    it reports whether it moved anything."""
    rng = np.random.default_rng(11)
    lo, hi = BOUND
    nz = fb_compiled.ocp.n_stage
    seen = {True: 0, False: 0}
    for _ in range(200):
        z = rng.normal(scale=2.0, size=3 * nz)
        before = z.copy()
        moved = fb_compiled.module.project_stage_inputs(z, nz)  # the middle stage
        expected = before.copy()
        expected[nz] = np.clip(before[nz], lo, hi)
        assert np.array_equal(z, expected)
        assert moved == (not lo <= before[nz] <= hi)
        seen[moved] += 1
    assert seen[True] > 20 and seen[False] > 20  # both branches exercised


def test_fb_clip_uses_each_bounds_own_input_and_limits():
    """Two FB-bounded inputs with different bounds (the second bound on u2): each
    input is clipped to its own [lo, hi], independently of the other."""
    second = (-0.2, 0.4)
    comp = compile_ocp(make(input_bounds=[BOUND, second], bound_method="fb", name="fbtest_fb_two"))
    rng = np.random.default_rng(12)
    for _ in range(100):
        z = rng.normal(scale=2.0, size=comp.ocp.n_stage)
        before = z.copy()
        moved = comp.module.project_stage_inputs(z, 0)
        expected = before.copy()
        expected[0] = np.clip(before[0], *BOUND)
        expected[1] = np.clip(before[1], *second)
        assert np.array_equal(z, expected)
        assert moved == (not np.array_equal(before, expected))
