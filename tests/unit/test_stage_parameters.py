"""The single-shooting sweeps' stage parameters (``stage_parameters``, computed once
per stage and time, docs/explanation/solver.md): never stale when the parameters, the time or
the horizon change between calls, and the split kernels' structure."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from ccmpc.ocp import CGMRES, OCP
from ccmpc.ocp.codegen import compile_ocp

pytestmark = pytest.mark.unit

x1, x2, u1, t = sp.symbols("x1 x2 u1 t")
c0, c1, w = sp.symbols("c0 c1 w")


def _problem(precompute: bool = True) -> OCP:
    """A tracked reference r(t) = c0 + c1 t and a weight w: its stage gradients have
    subexpressions of (t, p) alone (the reference, w times it)."""
    r = c0 + c1 * t + sp.sin(c1 * t)
    return OCP(
        state=[x1, x2],
        input=[u1],
        params=[c0, c1, w],
        time=t,
        dynamics=[x2, u1 - x1],
        stage_cost=w * (x1 - r) ** 2 + (w + 1) * (x2 - sp.diff(r, t)) ** 2 + u1**2,
        terminal_cost=(x1 - r) ** 2,
        input_bounds=[(-1.0, 1.0)],
        name="stage_parameters_test",
        precompute_parameter_terms=precompute,
    )


def test_time_and_parameter_terms_move_to_stage_parameters():
    mod = compile_ocp(_problem()).module
    assert mod.NQ >= 2
    src = Path(mod.__file__).read_text()
    head = src.index("def stage_parameters(")
    body = src[head : src.index("\n\n", head)]
    assert "x[" not in body and "z[" not in body and "lam[" not in body
    plain = compile_ocp(_problem(precompute=False)).module  # off: the sweeps as before
    assert plain.NQ == 0


def _solver(**kw) -> CGMRES:
    return CGMRES(_problem(), horizon=1.0, steps=20, sampling_time=0.01, zeta=100.0, kmax=5, **kw)


def test_residual_follows_new_parameters_at_the_same_time():
    """The same (t, T) with other parameters must not reuse the stage parameters."""
    x = np.array([0.3, -0.2])
    p1, p2 = np.array([0.1, 0.5, 2.0]), np.array([-0.4, 1.5, 7.0])
    solver = _solver()
    solver.initialize(0.0, x, p1)
    for k in range(3):
        solver.update(0.01 * k, x, p1)
    z = solver.solution.copy()
    t = 0.5
    first = solver.optimality_residual(t, x, p1)
    second = solver.optimality_residual(t, x, p2)
    fresh = _solver()
    fresh.initialize(0.0, x, p2)
    fresh.set_solution(z)
    assert not np.array_equal(first, second)
    np.testing.assert_array_equal(second, fresh.optimality_residual(t, x, p2))
    np.testing.assert_array_equal(first, solver.optimality_residual(t, x, p1))


@pytest.mark.parametrize("alpha", [0.0, 2.0])
def test_closed_loop_with_precomputed_terms_follows_the_plain_kernels(alpha):
    """50 steps of a time-varying reference, the horizon fixed or growing (T changes
    every step, so every step needs new stage parameters): the cut kernels give the
    plain kernels' steps up to rounding. Stale stage parameters (a wrong time or
    horizon) would put the reference elsewhere by up to 0.5 per second."""
    p = np.array([0.1, 0.5, 2.0])
    runs = []
    for precompute in (True, False):
        solver = CGMRES(
            _problem(precompute), horizon=1.0, steps=20, sampling_time=0.01, zeta=100.0,
            kmax=5, alpha=alpha,
        )  # fmt: skip
        x = np.array([0.3, -0.2])
        solver.initialize(0.0, x, p)
        for k in range(50):
            u = solver.update(0.01 * k, x, p)
            x = x + 0.01 * np.array([x[1], u[0] - x[0]])
        runs.append((solver.solution, x))
    np.testing.assert_allclose(runs[0][0], runs[1][0], rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(runs[0][1], runs[1][1], rtol=1e-12, atol=1e-14)
