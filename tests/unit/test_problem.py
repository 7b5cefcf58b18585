"""OCP construction: bad definitions fail at once with a message naming the problem."""

from __future__ import annotations

import pytest
import sympy as sp

from ccmpc.errors import ProblemDefinitionError
from ccmpc.ocp import OCP

pytestmark = pytest.mark.unit

x1, x2, u1, p1, t, stray = sp.symbols("x1 x2 u1 p1 t stray")


def make(**overrides):
    args = dict(
        state=[x1, x2],
        input=[u1],
        params=[p1],
        dynamics=[x2, u1],
        stage_cost=x1**2 + u1**2,
        terminal_cost=x1**2,
    )
    args.update(overrides)
    return OCP(**args)


def test_valid_problem_has_expected_sizes():
    ocp = make(input_bounds=[(-1.0, 2.0)])
    assert (ocp.n_x, ocp.n_u, ocp.n_p, ocp.n_bounds, ocp.n_stage) == (2, 1, 1, 1, 3)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"dynamics": [x2]}, "dynamics has 1 entries but the state has 2"),
        ({"stage_cost": x1**2 + stray}, "stray"),
        ({"dynamics": [x2, stray * u1]}, "dynamics[1] contains the free symbol(s) stray"),
        ({"terminal_cost": x1**2 + u1}, "terminal_cost depends on the input"),
        ({"stage_cost": x1 + t}, "t"),
        ({"input_bounds": [(1.0, 1.0)]}, "needs lo < hi"),
        ({"input_bounds": [(2.0, 1.0)]}, "needs lo < hi"),
        ({"input_bounds": [(0.0, 1.0), None]}, "input_bounds has 2 entries"),
        ({"input_bounds": [(0.0, float("nan"))]}, "must be finite"),
        ({"state": [x1, x1]}, "same symbol twice"),
        ({"state": [x1, x2 + 1]}, "state[1] must be a SymPy Symbol"),
        ({"params": [u1]}, "more than one of state, input, params and time"),
        ({"dummy_weight": 0.0}, "dummy_weight must be positive"),
        ({"stage_cost": sp.Matrix([x1, x2])}, "stage_cost must be a scalar"),
    ],
)
def test_bad_definitions_raise(overrides, message):
    with pytest.raises(ProblemDefinitionError) as info:
        make(**overrides)
    assert message in str(info.value)


def test_time_symbol_is_accepted_when_declared():
    ocp = make(stage_cost=x1**2 + u1**2 + sp.sin(t) * x1, time=t)
    assert ocp.time == t


def test_cache_key_depends_on_the_problem():
    assert make().cache_key() == make().cache_key()
    assert make().cache_key() != make(stage_cost=x1**2 + 2 * u1**2).cache_key()


@pytest.mark.parametrize(
    "module, attribute",
    [("sympy", "__version__"), ("numba", "__version__"), ("numpy", "__version__")],
)
def test_module_key_names_the_versions_that_shape_the_code(monkeypatch, module, attribute):
    """Another SymPy may write other kernels from the same problem, another numba or
    NumPy compile them differently: a generated module of one must not be loaded by
    another (the cache key changes with each version)."""
    import importlib

    from ccmpc.ocp.codegen import module_key

    before = module_key(make())
    monkeypatch.setattr(importlib.import_module(module), attribute, "0.0.0-other")
    assert module_key(make()) != before
