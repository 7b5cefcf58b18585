"""The obstacle motion models by scenario name (``[[obstacle]] motion = ...``).

:data:`MOTION_MODELS` names each model and the scenario parameters it takes
besides its centre and velocity; :func:`make_motion` builds one. A model of your
own is added with :func:`register_motion`: a factory ``(center, velocity,
**parameters) -> Motion`` (see :class:`ccmpc.world.motion.Motion`), after which a
scenario in this process may name it. Its parameters are chosen among the
obstacle keys a scenario already has (``acceleration_std``, ``manoeuvre_rate``,
``turn_std``, ``speed_std``); any other constant belongs in the factory.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ccmpc.errors import InvalidArgumentError
from ccmpc.world.manoeuvring import Manoeuvring
from ccmpc.world.motion import ConstantVelocity, Motion
from ccmpc.world.white_noise import WhiteNoiseAcceleration

__all__ = ["MOTION_MODELS", "make_motion", "register_motion"]

#: scenario name -> the parameters (besides center and velocity) it takes
MOTION_MODELS: dict[str, tuple[str, ...]] = {
    "constant-velocity": (),
    "white-noise": ("acceleration_std",),
    "manoeuvring": ("manoeuvre_rate", "turn_std", "speed_std"),
}

_BUILTIN = frozenset(MOTION_MODELS)
#: the obstacle keys a motion may take as its parameters
PARAMETERS = ("acceleration_std", "manoeuvre_rate", "turn_std", "speed_std")
_FACTORIES: dict[str, Callable[..., Motion]] = {}


def register_motion(
    name: str, factory: Callable[..., Motion], parameters: tuple[str, ...] = ()
) -> None:
    """Add an obstacle motion model that scenarios can name (``motion = name``).

    Args:
        name: the scenario's name for it; not a built-in model's.
        factory: ``factory(center, velocity, **{p: value for p in parameters})``
            returns a :class:`~ccmpc.world.motion.Motion` (center and velocity:
            (3,) arrays, m and m/s, the obstacle's at t = 0).
        parameters: the obstacle keys it takes, of :data:`PARAMETERS`.

    Registering a name again replaces that registered model.

    Raises:
        InvalidArgumentError: a built-in name, a factory that is not callable or an
            unknown parameter.
    """
    if not isinstance(name, str) or not name:
        raise InvalidArgumentError(f"motion name: expected a non-empty string, got {name!r}")
    if name in _BUILTIN:
        raise InvalidArgumentError(f"{name!r} is a built-in motion; choose another name")
    if not callable(factory):
        raise InvalidArgumentError(f"factory for {name!r} is not callable")
    parameters = tuple(parameters)
    unknown = [p for p in parameters if p not in PARAMETERS]
    if unknown:
        raise InvalidArgumentError(
            f"parameters of {name!r}: unknown {', '.join(unknown)}; valid: {', '.join(PARAMETERS)}"
        )
    MOTION_MODELS[name] = parameters
    _FACTORIES[name] = factory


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
    if name in _FACTORIES:
        given = {
            "acceleration_std": acceleration_std,
            "manoeuvre_rate": manoeuvre_rate,
            "turn_std": turn_std,
            "speed_std": speed_std,
        }
        kwargs = {p: given[p] for p in MOTION_MODELS[name]}
        return _FACTORIES[name](np.asarray(center, float), np.asarray(velocity, float), **kwargs)
    raise InvalidArgumentError(f"unknown motion {name!r}; valid: {', '.join(MOTION_MODELS)}")
