"""Deterministic MPC with CCMPC's mean margin profile: only "uses the covariance" differs.

The constraint is CCMPC's (eqs. 9-10, :mod:`.ccmpc`), evaluated with a fixed
covariance instead of the live one: for every body, the steady state of the
same filters and predictors CCMPC uses (own filter, obstacle tracker,
neighbour prediction), made isotropic (each stage's covariance replaced by
its mean eigenvalue times the identity). The margin then grows over the
horizon as CCMPC's does on average, but it never reacts to the current
estimate's uncertainty or to the direction of the approach. See
:meth:`ccmpc.avoidance.mpc_controller.FormationMPC` (``fixed_covariances``)
and :func:`ccmpc.sim.assembly.steady_covariances`.
"""

from __future__ import annotations

from ccmpc.avoidance.methods.ccmpc import ChanceConstraints
from ccmpc.avoidance.registry import AvoidanceMethod

ORDER = 12

METHOD = AvoidanceMethod(
    name="deterministic-matched",
    summary="CCMPC's constraint on fixed steady-state isotropic covariances (matched margin)",
    collision=ChanceConstraints(),
    covariance="steady-isotropic",
    chance_margin=True,
)
