"""An artificial potential field (Khatib 1986) on the velocity: the reactive
baseline most users would try first.

v_cmd = v_pref + sum over bodies within d0 of their surface of
k (1/d - 1/d0) / d^2 n, with d the predicted surface distance now (the
body's centre distance minus its size, the UAV's radius and the margin) and n
the unit vector from the body to the UAV; capped at the maximum speed. It
knows no covariance and no prediction beyond the present.
"""

from __future__ import annotations

import numpy as np

from ccmpc.avoidance.reactive import ReactiveController
from ccmpc.avoidance.registry import AvoidanceMethod

ORDER = 30
_MIN_DISTANCE = 1e-3  # m: the repulsion's distance floor (inside contact it stays finite)


def repulsive_velocity(position, velocity, v_pref, bodies, radius, settings) -> np.ndarray:
    """The potential field's velocity command (see the module docs)."""
    v = np.array(v_pref, dtype=float)
    d0 = settings.potential_distance
    for body in bodies:
        offset = position - body.position
        centre = float(np.linalg.norm(offset))
        if centre == 0.0:
            continue
        d = max(centre - body.size - radius - settings.reactive_margin, _MIN_DISTANCE)
        if d < d0:
            v += settings.potential_gain * (1.0 / d - 1.0 / d0) / d**2 * offset / centre
    speed = float(np.linalg.norm(v))
    if speed > settings.reactive_max_speed:
        v *= settings.reactive_max_speed / speed
    return v


def _controller(config, vehicle, radius, neighbour_radii, obstacles):
    return ReactiveController(repulsive_velocity, config, vehicle, radius)


METHOD = AvoidanceMethod(
    name="potential-field",
    summary="artificial potential field on the velocity (reactive; no covariance)",
    controller=_controller,
)
