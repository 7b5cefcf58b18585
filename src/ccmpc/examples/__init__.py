"""Standard example problems (AutoGenU's cart-pole, hexacopter, mobile robot and
pendubot), stated as OCPs.

They serve the examples, the tests and the solver benchmark; each module gives
``problem()`` (the :class:`~ccmpc.ocp.OCP`), ``SETTINGS`` (the solver settings
of AutoGenU's example) and the reference used in the cost. The mobile robot
(:mod:`ccmpc.examples.mobilerobot`) has two obstacle constraints imposed by the
Fischer-Burmeister function.
"""

from __future__ import annotations

from typing import Any

__all__ = ["solver_for"]


def solver_for(ocp: Any, settings: Any, **overrides: Any):
    """A :class:`~ccmpc.ocp.CGMRES` for an example problem with its example's settings.

    Args:
        ocp: the problem (an OCP or a CompiledOCP).
        settings: an example's ``SETTINGS`` (horizon s, steps, sampling_time s,
            zeta 1/s, kmax, alpha 1/s).
        overrides: any other CGMRES keyword (``shooting="multiple"``, ``kmax=5``, ...).
    """
    from ccmpc.ocp import CGMRES

    kw = dict(
        horizon=settings.horizon,
        steps=settings.steps,
        sampling_time=settings.sampling_time,
        zeta=settings.zeta,
        kmax=settings.kmax,
        alpha=settings.alpha,
    )
    kw.update(overrides)
    return CGMRES(ocp, **kw)
