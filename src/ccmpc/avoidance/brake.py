"""The last resort of a formation controller: brake, pushing away from bodies
predicted to come near instead of steering into them."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ccmpc.estimation.predictor import BodyPrediction
from ccmpc.vehicles import VehicleModel

__all__ = ["brake_command", "evasion_push"]

#: gain of the brake's push away from nearby bodies (1/s^2 per m of intrusion)
_EVADE_GAIN = 4.0
#: a body whose surface is predicted within this distance (m) over the next
#: second pushes the braking UAV away
_EVADE_DISTANCE = 1.0


def evasion_push(
    position: np.ndarray,
    velocity: np.ndarray,
    bodies: Sequence[tuple[np.ndarray, np.ndarray, float]],
    horizon: float = 1.0,
) -> np.ndarray:
    """Acceleration (m/s^2) pushing away from bodies predicted to come near.

    ``bodies`` are (position m, velocity m/s, size m: the body's largest semi-axis
    or radius plus the UAV's radius). Each body is predicted at constant velocity,
    as is the braking UAV (decelerating), over ``horizon`` s; where the smallest
    predicted surface distance is under ``_EVADE_DISTANCE`` the push grows
    linearly with the intrusion, along the direction from the body's present
    position to the UAV (the closest-approach direction is undefined for a
    head-on approach).
    """
    push = np.zeros(3)
    taus = np.linspace(0.0, horizon, 11)
    for c, vb, size in bodies:
        now = position - c
        rel = now[None, :] + taus[:, None] * (0.5 * velocity - vb)[None, :]
        gap = float(np.min(np.linalg.norm(rel, axis=1))) - size
        distance = float(np.linalg.norm(now))
        if gap < _EVADE_DISTANCE and distance > 0.0:
            push += _EVADE_GAIN * (_EVADE_DISTANCE - gap) * now / distance
    return push


def brake_command(
    vehicle: VehicleModel,
    x_hat: np.ndarray,
    bodies: Sequence[BodyPrediction],
    radius: float,
) -> np.ndarray:
    """The vehicle model's safe command at the estimate ``x_hat``, pushed away from the
    ``bodies`` (:func:`evasion_push`; each body's size plus the UAV's ``radius`` (m))."""
    position, velocity = vehicle.position(x_hat), vehicle.velocity(x_hat)
    push = evasion_push(
        position, velocity, [(b.position, b.velocity, b.size + radius) for b in bodies]
    )
    return vehicle.safe_command(velocity, push)
