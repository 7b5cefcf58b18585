"""Barrier and penalty forms, and what goes wrong with the others: the raw 1/g^2 under
noise, the kinked and bounded literal penalty."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

import ccmpc.avoidance.barrier as barrier_module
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


def test_softplus_penalty_is_smooth_and_close_to_the_hinge():
    soft = numeric(penalty(g, "softplus", 10.0))
    lit = numeric(penalty(g, "literal"))
    xs = np.linspace(-2, 3, 501)
    assert np.all(np.abs(soft(xs) - np.maximum(xs, 0)) <= np.log(2) / 10 + 1e-12)
    d1 = numeric(sp.diff(penalty(g, "softplus", 10.0), g))
    assert abs(d1(1e-9) - d1(-1e-9)) < 1e-6  # no kink
    dl = numeric(sp.diff(penalty(g, "literal"), g))
    assert dl(1e-3) - dl(-1e-3) == pytest.approx(1.0)  # the literal form has a kink
    assert lit(1.0) == 1.0  # eq. 13 with g^P = 1 - d^T Omega d is bounded by 1
    # g^P <= 1 in the OCP: the one-exponential form is finite on that whole range and
    # well beyond it (k g up to 700), and far outside the safety region it is 0
    assert np.isfinite(soft(1.0)) and np.isfinite(soft(50.0)) and soft(-1e4) == 0.0
    assert np.isfinite(d1(50.0)) and d1(-1e4) == 0.0


@pytest.mark.parametrize("sharpness", [10.0, 3.0, 30.0])
def test_softplus_of_the_potential_field_is_bounded_by_about_one(sharpness):
    """g^P = 1 - d^T Omega d <= 1 (Omega positive definite, as the controller builds it),
    so softplus(g^P) <= P(1) = 1 + log(1 + exp(-k)) / k: about 1, not unbounded."""
    rng = np.random.default_rng(7)
    d = sp.Matrix(sp.symbols("d0:3"))
    radii = sp.symbols("a0:3", positive=True)
    rot = sp.Matrix(3, 3, sp.symbols("r0:9"))
    omega = rot.T * sp.diag(*[1 / a**2 for a in radii]) * rot  # as in the controller
    g_p = 1 - (d.T * omega * d)[0]
    f = sp.lambdify([*d, *radii, *rot], penalty(g_p, "softplus", sharpness), "numpy")
    bound = 1.0 + np.log1p(np.exp(-sharpness)) / sharpness
    values = []
    for _ in range(300):
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        axes = rng.uniform(0.05, 2.0, size=3)
        scale = rng.choice([0.0, 1e-6, 1e-3, 0.1, 1.0, 10.0])
        point = rng.normal(size=3) * scale
        with np.errstate(over="ignore"):  # numpy evaluates both Piecewise branches
            values.append(float(f(*point, *axes, *q.ravel())))
    values = np.array(values)
    assert np.all(values >= 0.0) and np.all(values <= bound + 1e-15)  # 0: underflow far out
    with np.errstate(over="ignore"):
        at_centre = float(f(0.0, 0.0, 0.0, 1.0, 1.0, 1.0, *np.eye(3).ravel()))
    assert at_centre == pytest.approx(bound, rel=1e-15)  # the supremum, at d = 0
    assert bound - 1.0 < np.log(2) / sharpness  # "about 1": 1.0000045 at k = 10
    doc = barrier_module.__doc__
    assert "unbounded" not in doc and "1 + log(1 + exp(-k)) / k" in doc


def test_unknown_penalty_form_is_rejected():
    with pytest.raises(ValueError, match="penalty form"):
        penalty(g, "cubic")
