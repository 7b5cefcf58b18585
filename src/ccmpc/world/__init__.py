"""The world: obstacle shapes and motions, exact collision geometry, formation references."""

from ccmpc.world.manoeuvring import Manoeuvring
from ccmpc.world.motion import ConstantVelocity, Motion
from ccmpc.world.motion_registry import MOTION_MODELS, make_motion
from ccmpc.world.obstacles import Ellipsoid
from ccmpc.world.shapes import (
    EllipsoidShape,
    Shape,
    distance_to_ellipsoid,
    euler_to_world_to_body,
    spheres_collide,
)
from ccmpc.world.white_noise import WhiteNoiseAcceleration

__all__ = [
    "MOTION_MODELS",
    "ConstantVelocity",
    "Ellipsoid",
    "EllipsoidShape",
    "Manoeuvring",
    "Motion",
    "Shape",
    "WhiteNoiseAcceleration",
    "distance_to_ellipsoid",
    "euler_to_world_to_body",
    "make_motion",
    "spheres_collide",
]
