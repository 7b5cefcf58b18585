"""Vehicle models: one file each, declaring named state and input blocks, symbolic
dynamics, measurement model, bounds and a safe command (see :mod:`.base`).

``VEHICLES`` maps the name a scenario gives (``[vehicle] model = ...``) to the
model's class; :func:`register_vehicle` adds a model of your own to it, after
which a scenario in this process may name it.
"""

import dataclasses

from ccmpc.errors import InvalidArgumentError
from ccmpc.vehicles.base import VehicleModel
from ccmpc.vehicles.double_integrator import DoubleIntegrator
from ccmpc.vehicles.layout import Block, NamedLayout
from ccmpc.vehicles.multirotor import AttitudeMultirotor

__all__ = [
    "VEHICLES",
    "AttitudeMultirotor",
    "Block",
    "DoubleIntegrator",
    "NamedLayout",
    "VehicleModel",
    "register_vehicle",
]

VEHICLES: dict[str, type[VehicleModel]] = {
    AttitudeMultirotor.name: AttitudeMultirotor,
    DoubleIntegrator.name: DoubleIntegrator,
}
_BUILTIN = frozenset(VEHICLES)


def register_vehicle(cls: type[VehicleModel]) -> type[VehicleModel]:
    """Add a vehicle model under its ``name`` (usable as a class decorator).

    The class is a frozen dataclass subclassing :class:`VehicleModel` whose fields
    are its physical parameters (a scenario's ``[vehicle]`` table may set each, and
    each must be positive there); its state holds the blocks ``position`` and
    ``velocity``. Registering a name again replaces that registered model.

    Raises:
        InvalidArgumentError: not such a class, no name, or a built-in model's name.
    """
    if not (isinstance(cls, type) and issubclass(cls, VehicleModel)):
        raise InvalidArgumentError(f"expected a VehicleModel subclass, got {cls!r}")
    if not dataclasses.is_dataclass(cls):
        raise InvalidArgumentError(f"{cls.__name__} must be a (frozen) dataclass")
    name = getattr(cls, "name", "")
    if not isinstance(name, str) or not name:
        raise InvalidArgumentError(f"{cls.__name__} needs a non-empty class attribute name")
    if name in _BUILTIN:
        raise InvalidArgumentError(f"{name!r} is a built-in vehicle model; choose another name")
    for block in ("position", "velocity"):
        if block not in {b.name for b in cls.state.blocks}:
            raise InvalidArgumentError(f"{cls.__name__}.state has no {block!r} block")
    VEHICLES[name] = cls
    return cls
