"""Obstacles: a shape carried by a motion (paper 2.2, eq. 3).

:class:`Ellipsoid` is the paper's obstacle, an ellipsoid moving at constant
velocity, with the collision tests of :mod:`ccmpc.world.shapes` at a time t.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ccmpc.world.motion import ConstantVelocity
from ccmpc.world.shapes import (
    EllipsoidShape,
    distance_to_ellipsoid,
    distances_to_ellipsoid,
    euler_to_world_to_body,
    spheres_collide,
)

__all__ = [
    "Ellipsoid",
    "distance_to_ellipsoid",
    "distances_to_ellipsoid",
    "euler_to_world_to_body",
    "spheres_collide",
]


@dataclass(frozen=True)
class Ellipsoid:
    """A rotated ellipsoid moving at constant velocity.

    Attributes:
        center: position at t = 0 (m, world frame).
        velocity: constant velocity (m/s, world frame).
        axes: semi-axes (a, b, c) along the body axes (m), all > 0.
        euler: orientation (roll, pitch, yaw) (rad), see :mod:`ccmpc.world.shapes`.
    """

    center: np.ndarray
    velocity: np.ndarray
    axes: np.ndarray
    euler: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        motion = ConstantVelocity(self.center, self.velocity)
        shape = EllipsoidShape(self.axes, self.euler)
        object.__setattr__(self, "center", motion.center)
        object.__setattr__(self, "velocity", motion.velocity)
        object.__setattr__(self, "axes", shape.axes)
        object.__setattr__(self, "euler", shape.euler)

    @property
    def shape(self) -> EllipsoidShape:
        return EllipsoidShape(self.axes, self.euler)

    @property
    def motion(self) -> ConstantVelocity:
        return ConstantVelocity(self.center, self.velocity)

    @property
    def rotation(self) -> np.ndarray:
        """R_o, world -> body (rows: body axes in world coordinates)."""
        return euler_to_world_to_body(self.euler)

    def position(self, t: float) -> np.ndarray:
        """Centre at time t (s)."""
        return self.center + self.velocity * float(t)

    def transform(self, radius: float = 0.0) -> np.ndarray:
        """Omega^(1/2) for a UAV of the given radius (m)."""
        return self.shape.transform(radius)

    def enlarged_contains(self, point: object, t: float, radius: float) -> bool:
        """The paper's (conservative) collision test, eq. 3."""
        d = np.asarray(point, dtype=float) - self.position(t)
        return bool(np.linalg.norm(self.transform(radius) @ d) <= 1.0)

    def distance(self, point: object, t: float) -> float:
        """Euclidean distance (m) from a point to the solid ellipsoid at time t (0 inside)."""
        return self.shape.distance(np.asarray(point, dtype=float) - self.position(t))

    def collides(self, point: object, t: float, radius: float) -> bool:
        """Exact test: does a ball of the given radius at ``point`` meet the ellipsoid?"""
        return self.distance(point, t) <= radius
