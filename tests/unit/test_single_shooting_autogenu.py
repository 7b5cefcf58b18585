"""Single shooting set as AutoGenU is set (AUTOGENU_SINGLE_SHOOTING, refuse_wrong_branch)."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from ccmpc.errors import ProblemDefinitionError, SolverError
from ccmpc.ocp import CGMRES, OCP
from ccmpc.ocp.cgmres import AUTOGENU_SINGLE_SHOOTING
from ccmpc.ocp.status import SolverStatus

STEPS = 10
SETTINGS = dict(horizon=1.0, steps=STEPS, sampling_time=0.01, zeta=100.0, fd_epsilon=1e-8)


def _hard_bound() -> OCP:
    x, u = sp.symbols("x u")
    return OCP([x], [u], [], [u], x**2 + 0.1 * u**2, x**2, input_bounds=[(-0.1, 0.1)],
               name="hard_bound")  # fmt: skip


def _outside_plan() -> np.ndarray:
    """[u, v, mu] per stage with u outside (-0.1, 0.1) and a small v: the bound row
    asks v^2 to shrink, and the continuation step carries v through zero."""
    return np.tile([0.15, 1e-3, 1.0], (STEPS, 1))


def _solver(**kw) -> CGMRES:
    solver = CGMRES(_hard_bound(), **{**SETTINGS, "kmax": 3 * STEPS, **kw})
    solver.initialize(0.0, [0.0])
    return solver


def _reference_step(z: np.ndarray, x: float) -> np.ndarray:
    """z + Ts dz with dz from A dz = -zeta F - (F(t + h, x + h f, z) - F) / h, A the
    Jacobian of F by central differences at (t + h, x + h f) and numpy's solve: the
    continuation step as AutoGenU takes it (GMRES with kmax = dim is exact up to
    its own forward differences)."""
    probe = _solver()
    h, ts, zeta = SETTINGS["fd_epsilon"], SETTINGS["sampling_time"], SETTINGS["zeta"]

    def F(zz, t, xx):
        probe.set_solution(zz.reshape(STEPS, 3))
        return probe.optimality_residual(t, [xx]).reshape(-1)

    flat = z.reshape(-1)
    xh = x + h * flat[0]  # dynamics x' = u
    F0 = F(flat, 0.0, x)
    rhs = -zeta * F0 - (F(flat, h, xh) - F0) / h
    step = 1e-6
    A = np.column_stack(
        [
            (F(flat + step * e, h, xh) - F(flat - step * e, h, xh)) / (2 * step)
            for e in np.eye(flat.size)
        ]
    )
    return flat + ts * np.linalg.solve(A, rhs)


def test_a_step_through_zero_is_taken_when_the_refusal_is_off():
    """The same step that the raw construction refuses as WRONG_BRANCH is taken with
    refuse_wrong_branch=False: v or mu is negative at some stage afterwards, the
    status is not a failure, last_step reports the extremes, and the new plan is the exact
    continuation step (numpy's solve of the central-difference Jacobian)."""
    z = _outside_plan()
    raw = _solver(min_dummy=0.0, fraction_to_boundary=0.0, project_inputs=False)
    raw.set_solution(z)
    with pytest.raises(SolverError) as info:
        raw.update(0.0, [0.0])
    assert info.value.info.status is SolverStatus.WRONG_BRANCH
    taken = _solver(**{k: v for k, v in AUTOGENU_SINGLE_SHOOTING.items() if k != "shooting"})
    taken.set_solution(z)
    taken.update(0.0, [0.0])
    assert not taken.last_step.status.failed
    assert min(taken.dummy_inputs.min(), taken.multipliers.min()) < 0.0
    assert taken.last_step.min_dummy == taken.dummy_inputs.min()
    assert taken.last_step.min_multiplier == taken.multipliers.min()
    np.testing.assert_allclose(
        taken.solution.reshape(-1), _reference_step(z, 0.0), rtol=1e-5, atol=1e-7
    )


def test_the_preset_is_read_only_and_names_only_cgmres_keywords():
    """AUTOGENU_SINGLE_SHOOTING cannot be changed by accident and builds a solver."""
    with pytest.raises(TypeError):
        AUTOGENU_SINGLE_SHOOTING["min_dummy"] = 1.0  # type: ignore[index]
    solver = CGMRES(_hard_bound(), kmax=5, **SETTINGS, **AUTOGENU_SINGLE_SHOOTING)
    assert solver.refuse_wrong_branch is False and solver.min_dummy == 0.0
    assert solver.fraction_to_boundary == 0.0 and solver.project_inputs is False


def test_multiple_shooting_keeps_the_refusal():
    """refuse_wrong_branch=False is single shooting's: multiple shooting says so."""
    with pytest.raises(ProblemDefinitionError, match="single shooting"):
        CGMRES(_hard_bound(), kmax=5, shooting="multiple", refuse_wrong_branch=False, **SETTINGS)
