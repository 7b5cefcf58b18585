"""Barrier (eq. 11) and potential-field penalty (eqs. 12-16) as SymPy expressions.

Barrier: the paper's ``1/g^2`` stops being a barrier once g <= 0 (it falls
again as g grows more negative) and measurement noise will put the estimate
there; a prototype with the raw form ended with a 42 m path and a residual of
1e14. :func:`relaxed_inverse_square` continues below ``g_min`` with the
quadratic that matches value, slope and curvature at g_min, so it is C2 and
keeps increasing as g decreases.

Penalty: the potential-field value is g^P = 1 - d^T Omega d with Omega
positive definite (eqs. 12-16), so g^P <= 1, with the maximum 1 at d = 0, and
it is positive inside the safety ellipsoid. Eq. 13 taken literally,
``max(0, g^P)``, is therefore bounded by 1, and it has a kink at g^P = 0 (a
prototype sent the residual to 1e38 with l1 = 100). The default is the softplus
``P(g) = log(1 + exp(k g)) / k`` (sharpness k, 1/units of g): C-infinity and
increasing, with P(g) - max(0, g) between 0 and log(2) / k. It is bounded as
well: on the range g^P <= 1 it lies in (0, P(1)], P(1) = 1 + log(1 + exp(-k)) / k
(1.0000045 for the default k = 10). What it changes against eq. 13 is the
smoothness (no kink, a small positive slope just outside the boundary), not
the size: it does not grow without bound inside the safety region.
``"hinge2"`` (a squared hinge, C1, also bounded by 1) and ``"literal"``
(eq. 13) are kept to show the difference.
"""

from __future__ import annotations

import sympy as sp

__all__ = ["PENALTY_FORMS", "penalty", "raw_inverse_square", "relaxed_inverse_square"]

PENALTY_FORMS = ("softplus", "hinge2", "literal")


def raw_inverse_square(g: sp.Expr) -> sp.Expr:
    """The paper's 1/g^2 (eq. 11), for comparison only."""
    return 1 / g**2


def relaxed_inverse_square(g: sp.Expr, g_min: float) -> sp.Expr:
    """1/g^2 for g >= g_min, else its second-order Taylor polynomial at g_min."""
    gm = sp.Float(g_min)
    quad = 1 / gm**2 - 2 / gm**3 * (g - gm) + 3 / gm**4 * (g - gm) ** 2
    return sp.Piecewise((1 / g**2, g >= gm), (quad, True))


def penalty(g: sp.Expr, form: str = "softplus", sharpness: float = 10.0) -> sp.Expr:
    """Penalty of a potential-field value g^P (positive inside the safety region).

    With g^P = 1 - d^T Omega d <= 1 every form is bounded: ``literal`` and
    ``hinge2`` by 1, ``softplus`` by 1 + log(1 + exp(-k)) / k (k = ``sharpness``).
    """
    if form == "softplus":
        if not 0.0 < sharpness <= 700.0:
            raise ValueError(
                f"penalty sharpness must lie in (0, 700] (exp(k) overflows), got {sharpness}"
            )
        k = sp.Float(sharpness)
        # g^P <= 1, so exp(k g) <= exp(k) cannot overflow (and underflows to 0, harmlessly,
        # far outside the safety region): one exponential per body and stage, where the
        # two-sided form stable for any g costs two (the kernels' common subexpressions
        # hoist both branches)
        return sp.log(1 + sp.exp(k * g)) / k
    if form == "hinge2":
        return sp.Piecewise((g**2, g > 0), (0, True))
    if form == "literal":
        return sp.Piecewise((g, g >= 0), (0, True))
    raise ValueError(f"penalty form must be one of {PENALTY_FORMS}, got {form!r}")
