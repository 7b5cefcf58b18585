"""Shared stage terms of the multiple-shooting kernels: which calls are shared, and
the ``*_with`` kernels against the plain ones they replace in a sweep."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from ccmpc.examples import mobilerobot
from ccmpc.ocp import OCP
from ccmpc.ocp.codegen import _shared_stage_terms, compile_ocp

pytestmark = pytest.mark.unit

x1, x2, u1, p1, t = sp.symbols("x1 x2 u1 p1 t")


def test_only_calls_of_time_state_and_parameters_are_shared():
    ocp = OCP(
        state=[x1, x2],
        input=[u1],
        params=[p1],
        time=t,
        dynamics=[x2 * sp.cos(x1), sp.sin(u1) + sp.exp(p1 * x1) + sp.cos(sp.sin(x2))],
        stage_cost=(x1 - sp.sin(2 * t)) ** 2 + u1**2 + sp.tan(sp.Integer(1)) * x2**2,
        terminal_cost=x1**2,
    )
    terms, shared = _shared_stage_terms(ocp, list(ocp.dynamics))
    # sin(u1) is of the input; sin(x2) is kept beside cos(sin(x2)), which replaces it
    # whole where it is nested (and stage_terms computes it once for both)
    assert set(terms) == {sp.cos(x1), sp.exp(p1 * x1), sp.cos(sp.sin(x2)), sp.sin(x2)}
    assert [shared[f] for f in terms] == [sp.Symbol(f"_stage_term_{k}") for k in range(4)]
    replaced = ocp.dynamics[1].xreplace(shared)
    assert replaced.has(sp.sin(u1)) and not replaced.has(sp.sin(x2))
    # the stage cost's reference and the constant tan(1): time is allowed, constants not
    hx = [sp.diff(ocp.hamiltonian(), s) for s in ocp.state]
    terms, _ = _shared_stage_terms(ocp, hx)
    assert sp.sin(2 * t) in terms
    assert all(f.free_symbols and not f.has(u1) for f in terms)


def _random_point(comp, rng):
    ocp = comp.ocp
    x = rng.normal(size=ocp.n_x)
    z = rng.normal(size=ocp.n_stage)
    z[ocp.n_uc :] = rng.uniform(0.1, 2.0, size=ocp.n_stage - ocp.n_uc)  # v, mu_b > 0
    lam = rng.normal(size=ocp.n_x)
    p = rng.normal(size=ocp.n_p)
    return x, z, lam, p


@pytest.mark.parametrize("name", ["hexacopter_compiled", "mobilerobot"])
def test_with_kernels_equal_the_plain_kernels(name, request):
    comp = compile_ocp(mobilerobot.problem()) if name == "mobilerobot" else None
    comp = comp or request.getfixturevalue(name)
    mod = comp.module_for("multiple")
    assert mod.NT >= 2  # both problems have trigonometric functions of the state
    ocp = comp.ocp
    rng = np.random.default_rng(11)
    for trial in range(20):
        x, z, lam, p = _random_point(comp, rng)
        tt = 0.31 * trial
        s = np.empty(mod.NT)
        mod.stage_terms(tt, x, p, s)
        f_plain, f_with = np.empty(ocp.n_x), np.empty(ocp.n_x)
        mod.dynamics(tt, x, z[: ocp.n_u], p, f_plain)
        mod.dynamics_with(tt, x, z[: ocp.n_u], p, s, f_with)
        np.testing.assert_allclose(f_with, f_plain, rtol=1e-13, atol=1e-13)
        hx0, hz0 = np.empty(ocp.n_x), np.empty(ocp.n_stage)
        hx1, hz1 = np.empty(ocp.n_x), np.empty(ocp.n_stage)
        mod.stage_gradients(tt, x, z, lam, p, hx0, hz0)
        mod.stage_gradients_with(tt, x, z, lam, p, s, hx1, hz1)
        np.testing.assert_allclose(hx1, hx0, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(hz1, hz0, rtol=1e-13, atol=1e-13)


def test_single_shooting_module_has_no_shared_terms(hexacopter_compiled):
    """The single-shooting kernels (the formation's) are generated as before."""
    assert not hasattr(hexacopter_compiled.module, "stage_terms")
    assert hasattr(hexacopter_compiled.module_for("multiple"), "stage_terms")


def test_with_kernels_on_branches_nesting_and_no_time():
    """No time symbol, no parameters; Piecewise, Abs, a nested call whose inner call
    also appears alone, and a call of the input (not shared)."""
    a, b = sp.symbols("a b", real=True)
    w = sp.Symbol("w", real=True)
    ocp = OCP(
        state=[a, b],
        input=[w],
        params=[],
        dynamics=[b * sp.sin(a) + sp.cos(sp.sin(a)), sp.tanh(w * sp.cos(b)) - sp.Abs(a)],
        stage_cost=sp.Piecewise((a**2, a > 0), (sp.exp(a) - 1 - a, True)) + w**2 + b**2,
        terminal_cost=a**2 + b**2,
        name="shared_terms_edge_cases",
    )
    mod = compile_ocp(ocp).module_for("multiple")
    assert mod.NT >= 3  # sin(a) (inner and alone), cos(sin(a)), Abs(a), exp(a), ...
    rng = np.random.default_rng(5)
    for trial in range(60):
        x = rng.normal(size=2)
        if trial % 3 == 0:
            x[0] = 0.0  # on the Piecewise switch and the kink of Abs
        z, lam, p = rng.normal(size=1), rng.normal(size=2), np.zeros(0)
        s = np.empty(mod.NT)
        mod.stage_terms(0.0, x, p, s)
        f0, f1 = np.empty(2), np.empty(2)
        mod.dynamics(0.0, x, z, p, f0)
        mod.dynamics_with(0.0, x, z, p, s, f1)
        np.testing.assert_allclose(f1, f0, rtol=1e-14, atol=1e-15)
        hx0, hz0, hx1, hz1 = np.empty(2), np.empty(1), np.empty(2), np.empty(1)
        mod.stage_gradients(0.0, x, z, lam, p, hx0, hz0)
        mod.stage_gradients_with(0.0, x, z, lam, p, s, hx1, hz1)
        np.testing.assert_allclose(hx1, hx0, rtol=1e-13, atol=1e-14)
        np.testing.assert_allclose(hz1, hz0, rtol=1e-13, atol=1e-14)
