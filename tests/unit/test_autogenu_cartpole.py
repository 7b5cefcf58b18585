"""Single shooting on AutoGenU's cart-pole (benchmarks/vs_autogenu.py's problem and loops).

The reference final states are AutoGenU's C++ (ohtsukalab/autogenu-jupyter
dc157e7, ``SingleShootingCGMRESSolver<OCP_cartpole, 100, 10>``, T_f = 2 s,
alpha = 1, zeta = 1000, T_s = 1 ms, 10 s from rest), run by
``benchmarks/autogenu_peer.cpp`` built with g++ -O3 -march=native (Euler:
main.cpp's loop; RK-Gill: ``PEER_RK_GILL=1``, the notebook's loop).
"""

from __future__ import annotations

import importlib
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from ccmpc.ocp import CGMRES

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"

#: AutoGenU's final state [y, theta, dy, dtheta] per plant (see the module docs)
AUTOGENU_FINAL_STATE = {
    "euler": [-0.021397627078487046, 3.1401430140726405, 0.0034150491580055512,
              0.0017203916528388966],
    "rk-gill": [-0.023347964031056094, 3.1402798664329459, 0.0063491257111250102,
                0.001818397453450039],
}  # fmt: skip
ROW_OF_PLANT = {"euler": "cartpole_ss_growing", "rk-gill": "cartpole_ss_growing_rkg"}


@pytest.fixture(scope="module")
def bench():
    sys.path.insert(0, str(BENCHMARKS))
    try:
        yield importlib.import_module("vs_autogenu")
    finally:
        sys.path.remove(str(BENCHMARKS))


@pytest.mark.parametrize("plant", ["euler", "rk-gill"])
def test_autogenu_update_rule_ends_on_autogenus_final_state(bench, plant):
    """AUTOGENU_SINGLE_SHOOTING in the benchmark's closed loop ends within 1e-4 of
    the C++ solver's final state (measured 5e-6 and 5e-8), every step taken."""
    row = bench.ROWS[ROW_OF_PLANT[plant]]
    solver, params, init = bench.build_solver(row)
    assert solver.refuse_wrong_branch is False and solver.fraction_to_boundary == 0.0
    out = bench.ccmpc_block(row, solver, params, init, row.duration)
    assert out["failed_at_s"] is None
    np.testing.assert_allclose(out["final_state"], AUTOGENU_FINAL_STATE[plant], atol=1e-4)


def _swing_up(bench, plant: str) -> tuple[float, float]:
    """The default settings (alpha = 1) from rest: (largest |theta - pi| over 5-10 s,
    largest |u| over the run / 15 N - 1)."""
    ocp, _, init = bench.autogenu_cartpole()
    solver = CGMRES(ocp, horizon=2.0, steps=100, sampling_time=1e-3, zeta=1000.0, kmax=10,
                    alpha=1.0)  # fmt: skip
    comp = solver.compiled
    x = np.zeros(4)
    solver.initialize(0.0, x, tol=1e-6, max_iter=50, **init)
    u = np.array(solver.inputs[0])
    late, largest = 0.0, 0.0
    for k in range(10000):
        t = k * 1e-3
        if plant == "euler":  # main.cpp: the previous update's input drives the step
            largest = max(largest, abs(u[0]))
            x1 = x + 1e-3 * comp.dynamics(t, x, u, ())
            u = solver.update(t, x)
        else:  # the notebook: this update's input, held over one RK-Gill step
            u = solver.update(t, x)
            largest = max(largest, abs(u[0]))
            held = u.copy()
            x1 = bench.rk_gill_step(lambda s, y, held=held: comp.dynamics(s, y, held, ()), t, x,
                                    1e-3)  # fmt: skip
        x = x1
        if t >= 5.0:
            late = max(late, abs(x[1] - math.pi))
    return late, largest / 15.0 - 1.0


@pytest.mark.parametrize("plant", ["euler", "rk-gill"])
def test_default_settings_swing_the_pole_up_and_hold_it(bench, plant):
    """CGMRES's defaults (bound safeguards on) with AutoGenU's growing horizon hold the
    pole within 0.05 rad over 5-10 s (measured 0.026) and the 15 N bound within 0.5 %
    (measured: exactly) in both plants."""
    pole, excess = _swing_up(bench, plant)
    assert pole <= 0.05
    assert excess <= 0.005


@pytest.fixture(scope="module")
def levers():
    sys.path.insert(0, str(BENCHMARKS))
    try:
        yield importlib.import_module("alpha0_levers")
    finally:
        sys.path.remove(str(BENCHMARKS))


def _inputs(levers, lever, step, updates: int = 300) -> np.ndarray:
    """The first inputs of the alpha = 0 cart-pole (Euler plant) with ``step(solver, t, x)``."""
    solver = levers.build_solver(lever, None)
    comp = solver.compiled
    x = np.zeros(4)
    solver.initialize(0.0, x, tol=1e-6, max_iter=50, u_guess=[levers.GUESS])
    out = []
    for k in range(updates):
        u = step(solver, k * 1e-3, x)
        x = x + 1e-3 * comp.dynamics(k * 1e-3, x, u, ())
        out.append(u[0])
    return np.array(out)


def test_levers_kmax_override_is_the_solver_built_with_that_kmax(levers):
    """The benchmark's per-update kmax (alpha0_levers' grow_kmax levers) updates exactly
    as a solver built with that kmax, and at the solver's own kmax exactly as update()."""
    base = levers.LEVERS["default"]
    plain = _inputs(levers, base, lambda s, t, x: s.update(t, x))
    same = _inputs(levers, base, lambda s, t, x: levers._update_with_kmax(s, t, x, 10))
    np.testing.assert_array_equal(same, plain)
    built20 = _inputs(levers, levers.LEVERS["kmax20"], lambda s, t, x: s.update(t, x))
    over20 = _inputs(levers, base, lambda s, t, x: levers._update_with_kmax(s, t, x, 20))
    np.testing.assert_array_equal(over20, built20)
    assert np.max(np.abs(built20 - plain)) > 1e-9  # kmax matters on this problem


def test_levers_trigger_refines_only_when_the_residual_jumps(levers):
    """The refine trigger fires at an update whose ||F|| exceeds factor x the running
    median (refine then lowers ||F||), and not at one below it."""
    lever = levers.LEVERS["trigger3"]
    solver = levers.build_solver(lever, None)
    x = np.zeros(4)
    for history, fires in ((1e6, False), (1e-6, True)):
        controller = levers._Controller(solver, lever)
        controller.start(x, levers.GUESS)  # ||F|| ~ 68 at the first full-horizon update
        controller.recent.extend([history] * 20)
        controller.control(0.0, x)
        first = solver.residual_norm
        assert controller.interventions == int(fires)
        if fires:
            assert first < 0.5 * controller.recent[-1]  # refined below the update's ||F||


@pytest.mark.parametrize("plant", ["euler", "rk-gill"])
def test_levers_refine_trigger_holds_the_fixed_horizon_swing_up(levers, plant):
    """alpha = 0 (main.cpp's fixed horizon): the defaults with a refinement (3 Newton-GMRES
    iterations at kmax 20) whenever ||F|| exceeds twice its running median swing the pole
    up and hold it within 0.05 rad over 5-10 s, the bound within 0.5 %, no step refused
    (the defaults alone let it fall from this guess in both plants)."""
    lever = levers.LEVERS["trigger2"]
    solver = levers.build_solver(lever, None)
    run = levers.fly(levers._Controller(solver, lever), plant, levers.GUESS, 10.0)
    assert run["refused"] is None
    assert run["pole_error_5_10_s"] <= levers.POLE_TOLERANCE
    assert run["bound_excess"] <= levers.BOUND_TOLERANCE
    assert run["interventions"] > 0
