"""The world: moving ellipsoidal obstacles and exact collision geometry."""

from ccmpc.world.obstacles import (
    Ellipsoid,
    distance_to_ellipsoid,
    euler_to_world_to_body,
    spheres_collide,
)

__all__ = ["Ellipsoid", "distance_to_ellipsoid", "euler_to_world_to_body", "spheres_collide"]
