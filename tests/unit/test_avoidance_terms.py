"""Barrier and penalty forms (DESIGN 2 traps: the raw 1/g^2 under noise, the kinked and
bounded literal penalty)."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from ccmpc.avoidance.barrier import penalty, raw_inverse_square, relaxed_inverse_square

pytestmark = pytest.mark.unit
g = sp.Symbol("g")


def numeric(expr):
    return sp.lambdify(g, expr, "numpy")


def test_relaxed_barrier_is_c2_at_g_min_and_keeps_increasing_below():
    gm = 0.1
    B = relaxed_inverse_square(g, gm)
    f0, f1, f2 = (numeric(sp.diff(B, g, k)) for k in range(3))
    raw = 1 / g**2
    for k, fk in enumerate((f0, f1, f2)):
        exact = float(sp.diff(raw, g, k).subs(g, gm))
        assert fk(gm - 1e-9) == pytest.approx(exact, rel=1e-6)
        assert fk(gm + 1e-9) == pytest.approx(exact, rel=1e-6)
    below = np.linspace(-3.0, gm, 200)
    assert np.all(np.diff(f0(below)) < 0), "must keep decreasing as g grows (a barrier)"


def test_raw_barrier_is_no_barrier_for_negative_g():
    f = numeric(raw_inverse_square(g))
    # deeper inside (more negative g) the raw form gives a *smaller* cost: the trap
    assert f(-1.0) < f(-0.2)


@pytest.mark.filterwarnings("ignore:overflow encountered in exp")  # numpy evaluates both
def test_softplus_penalty_is_smooth_unbounded_and_close_to_the_hinge():  # Piecewise branches
    soft = numeric(penalty(g, "softplus", 10.0))
    lit = numeric(penalty(g, "literal"))
    xs = np.linspace(-2, 3, 501)
    assert np.all(np.abs(soft(xs) - np.maximum(xs, 0)) <= np.log(2) / 10 + 1e-12)
    d1 = numeric(sp.diff(penalty(g, "softplus", 10.0), g))
    assert abs(d1(1e-9) - d1(-1e-9)) < 1e-6  # no kink
    dl = numeric(sp.diff(penalty(g, "literal"), g))
    assert dl(1e-3) - dl(-1e-3) == pytest.approx(1.0)  # the literal form has a kink
    assert lit(1.0) == 1.0  # eq. 13 with g^P = 1 - d^T Omega d is bounded by 1
    assert soft(50.0) > 49.0  # the softplus is not
    assert np.isfinite(soft(1e4)) and np.isfinite(soft(-1e4))


def test_unknown_penalty_form_is_rejected():
    with pytest.raises(ValueError, match="penalty form"):
        penalty(g, "cubic")
