"""A UAV's controller for the configured avoidance method."""

from __future__ import annotations

from collections.abc import Sequence

from ccmpc.avoidance.config import ControllerConfig
from ccmpc.avoidance.formation_ocp import build_uav_ocp
from ccmpc.avoidance.mpc_controller import FormationMPC
from ccmpc.avoidance.neighbourhood import Neighbourhood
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
    """The method's own controller, or the formation MPC with its collision terms:
    with every body in its own block when the scene has no more obstacles than
    ``obstacle_slots`` and no more other UAVs than ``neighbour_slots`` (and
    ``slot_mode`` is ``"auto"``), else with
    that many slots filled by a :class:`Neighbourhood` (docs/explanation/neighbourhoods.md).

    Examples:
        A reactive method from its parts (an MPC method gives a :class:`FormationMPC`,
        whose OCP is generated and compiled here, see :func:`ccmpc.controller_for`):

        >>> import ccmpc
        >>> scenario = ccmpc.builtin_scenario("swap-2")
        >>> config = ccmpc.ControllerConfig(method="potential-field")
        >>> controller = ccmpc.make_controller(config, scenario.vehicle, 0.1, [0.1], [])
        >>> callable(controller.command)
        True
    """
    method = get_method(config.method)
    if method.controller is not None:
        return method.controller(config, vehicle, radius, neighbour_radii, obstacles)
    nb = config.neighbourhood
    fits = len(obstacles) <= nb.obstacle_slots and len(neighbour_radii) <= nb.neighbour_slots
    if fits and nb.slot_mode == "auto":
        ocp, parameters = build_uav_ocp(radius, neighbour_radii, obstacles, config, vehicle)
        return FormationMPC(ocp, parameters, config, vehicle, radius, obstacles=len(obstacles))
    neighbourhood = Neighbourhood(nb, radius, obstacles, neighbour_radii, config.horizon)
    ocp, parameters = build_uav_ocp(
        radius, (), (), config, vehicle, slots=neighbourhood.slot_counts
    )
    return FormationMPC(ocp, parameters, config, vehicle, radius, neighbourhood,
                        obstacles=len(obstacles))  # fmt: skip
