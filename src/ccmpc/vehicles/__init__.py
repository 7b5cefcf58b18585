"""Vehicle models: one file each, declaring named state and input blocks, symbolic
dynamics, measurement model, bounds and a safe command (see :mod:`.base`).

``VEHICLES`` maps the name a scenario gives (``[vehicle] model = ...``) to the
model's class.
"""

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
]

VEHICLES: dict[str, type[VehicleModel]] = {
    AttitudeMultirotor.name: AttitudeMultirotor,
    DoubleIntegrator.name: DoubleIntegrator,
}
