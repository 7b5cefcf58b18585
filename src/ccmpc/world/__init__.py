"""The world: obstacle shapes and motions, exact collision geometry, formation references."""

from ccmpc.world.motion import ConstantVelocity, Motion
from ccmpc.world.obstacles import Ellipsoid
from ccmpc.world.shapes import (
    EllipsoidShape,
    Shape,
    distance_to_ellipsoid,
    euler_to_world_to_body,
    spheres_collide,
)

__all__ = [
    "ConstantVelocity",
    "Ellipsoid",
    "EllipsoidShape",
    "Motion",
    "Shape",
    "distance_to_ellipsoid",
    "euler_to_world_to_body",
    "spheres_collide",
]
