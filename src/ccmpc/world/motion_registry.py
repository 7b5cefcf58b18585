"""The obstacle motion models by scenario name (``[[obstacle]] motion = ...``)."""

from __future__ import annotations

import numpy as np

from ccmpc.errors import InvalidArgumentError
from ccmpc.world.manoeuvring import Manoeuvring
from ccmpc.world.motion import ConstantVelocity, Motion
from ccmpc.world.white_noise import WhiteNoiseAcceleration

__all__ = ["MOTION_MODELS", "make_motion"]

#: scenario name -> the parameters (besides center and velocity) it takes
MOTION_MODELS: dict[str, tuple[str, ...]] = {
    "constant-velocity": (),
    "white-noise": ("acceleration_std",),
    "manoeuvring": ("manoeuvre_rate", "turn_std", "speed_std"),
}


def make_motion(
    name: str,
    center: np.ndarray,
    velocity: np.ndarray,
    *,
    acceleration_std: float = 0.0,
    manoeuvre_rate: float = 0.0,
    turn_std: float = 0.0,
    speed_std: float = 0.0,
) -> Motion:
    """The motion model ``name`` (a key of :data:`MOTION_MODELS`)."""
    if name == "constant-velocity":
        return ConstantVelocity(center, velocity)
    if name == "white-noise":
        return WhiteNoiseAcceleration(center, velocity, acceleration_std)
    if name == "manoeuvring":
        return Manoeuvring(center, velocity, manoeuvre_rate, turn_std, speed_std)
    raise InvalidArgumentError(f"unknown motion {name!r}; valid: {', '.join(MOTION_MODELS)}")
