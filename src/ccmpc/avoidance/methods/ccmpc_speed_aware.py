"""Speed-aware CCMPC: the chance constraint met by where the obstacle is going.

The paper's constraint (eqs. 9-10) only reads relative positions, and its conclusion
names the gap: "it may be difficult to avoid obstacles with acceleration or high
velocity", with speed-aware constraints as the remedy. This method closes it in two
parts, each from the literature:

* **A control-barrier form of the chance constraint.** With h = ||Omega d|| - 1 the
  distance term of eq. 10, the constraint h + T dh/dt >= margin is a first-order
  control-barrier condition (dh/dt >= -(h - margin) / T: the UAV may close on an
  obstacle at most at the rate that reaches the margin in T seconds; Ames et al.,
  "Control barrier functions: theory and applications", ECC 2019; in MPC, Zeng,
  Zhang & Sreenath, "Safety-critical model predictive control with discrete-time
  control barrier function", ACC 2021; with chance constraints, the CC-MPC-CBF
  formulation of arXiv:2304.01639). Since dh/dt = a^T Omega w (a the unit normal,
  w = v - v_o the relative velocity), h + T dh/dt = a^T Omega (d + T w) - 1: the
  linearised constraint of eq. 10 at the relative position extrapolated T ahead, so
  the margin there is the chance margin of the covariance predicted T ahead
  (kappa sqrt(2 a^T Omega Sigma(tau + T) Omega^T a)). A fast obstacle closing at
  speed c raises the required distance by about c T, and its velocity uncertainty
  grows the margin as T^2 Sigma_vv does: the margin grows with the closing speed and
  with its uncertainty.
* **A tracker whose process noise reflects manoeuvres**: every obstacle is tracked
  by :class:`~ccmpc.estimation.AdaptiveObstacleFilter` (innovation-based adaptive
  process noise), so that the covariance, and with it the margin, grows while an
  obstacle turns or changes speed.

``controller.speed_lookahead`` is T (0.25 s by default: at 0.5 s the term is stiff
enough that C/GMRES diverges in the fast encounters, 68 brakes against 16 on
``fast-obstacles`` seed 1). The neighbour term is
CCMPC's: the other UAVs fly the same formation at formation speeds.
"""

from __future__ import annotations

from collections.abc import Callable

import sympy as sp

from ccmpc.avoidance.methods.ccmpc import ChanceConstraints
from ccmpc.avoidance.registry import AvoidanceMethod
from ccmpc.avoidance.terms import SQRT_FLOOR, norm, transform

ORDER = 15


class SpeedAwareChanceConstraints(ChanceConstraints):
    """Eq. 10 at the relative position extrapolated T ahead (see the module docs)."""

    def obstacle_in_motion(
        self, d, w, rotation, axes, radius,
        covariance_at: Callable[[float], sp.Matrix], kappa, settings,
    ) -> sp.Expr:  # fmt: skip
        lookahead = settings.speed_lookahead
        omega = transform(rotation, axes, radius)
        pt = omega * d
        n = norm(pt)
        ahead = (pt.T * (omega * (d + lookahead * w)))[0] / n  # a^T Omega (d + T w)
        y = omega.T * pt
        spread = (y.T * covariance_at(lookahead) * y)[0]
        return ahead - 1 - kappa * sp.sqrt(2 * spread + SQRT_FLOOR) / n


METHOD = AvoidanceMethod(
    name="ccmpc-speed-aware",
    summary="CCMPC with a control-barrier (look-ahead) chance constraint on obstacles and "
    "an adaptive-noise obstacle tracker",
    collision=SpeedAwareChanceConstraints(),
    uses_covariance=True,
    chance_margin=True,
    obstacle_tracker="adaptive",
)
