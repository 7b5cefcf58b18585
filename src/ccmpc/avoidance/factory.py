"""A UAV's controller for the configured avoidance method."""

from __future__ import annotations

from collections.abc import Sequence

from ccmpc.avoidance.config import ControllerConfig
from ccmpc.avoidance.formation_ocp import build_uav_ocp
from ccmpc.avoidance.mpc_controller import FormationMPC
from ccmpc.avoidance.registry import get_method
from ccmpc.vehicles import VehicleModel

__all__ = ["make_controller"]


def make_controller(
    config: ControllerConfig,
    vehicle: VehicleModel,
    radius: float,
    neighbour_radii: Sequence[float],
    obstacles: Sequence,
):
    """The method's own controller, or the formation MPC with its collision terms."""
    method = get_method(config.method)
    if method.controller is not None:
        return method.controller(config, vehicle, radius, neighbour_radii, obstacles)
    ocp, parameters = build_uav_ocp(radius, neighbour_radii, obstacles, config, vehicle)
    return FormationMPC(ocp, parameters, config, vehicle, radius)
