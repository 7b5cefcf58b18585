"""Obstacle shapes and exact collision geometry.

Conventions: ``euler = (roll, pitch, yaw)`` in rad, intrinsic Z-Y-X (yaw, then
pitch, then roll), so the body-to-world rotation is Rz(yaw) Ry(pitch) Rx(roll).
:func:`euler_to_world_to_body` returns its transpose, R_o, whose rows are the
body axes in world coordinates (the ``obstacle_rotation`` of trajectory.npz).

A :class:`Shape` is where a body is solid, in its own frame; an obstacle is a
shape carried by a motion (:mod:`ccmpc.world.motion`). Two collision tests for
the ellipsoid, the first shape:

* the paper's (eq. 3): enlarge each semi-axis by the UAV radius and map with
  ``Omega^(1/2) = diag(1/(a+r), 1/(b+r), 1/(c+r)) R_o``; collision iff
  ``||Omega^(1/2) (p - p_o)|| <= 1``. This enlarged ellipsoid contains the
  Minkowski sum of the ellipsoid and the UAV's ball, so the test is
  conservative; the controller uses it.
* the exact one: the UAV's ball (radius r) meets the ellipsoid iff the
  Euclidean distance from its centre to the solid ellipsoid is <= r
  (:func:`distance_to_ellipsoid`); the metrics count collisions with it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from ccmpc.errors import InvalidArgumentError

__all__ = [
    "EllipsoidShape",
    "Shape",
    "distance_to_ellipsoid",
    "distances_to_ellipsoid",
    "euler_to_world_to_body",
    "spheres_collide",
]


def euler_to_world_to_body(euler: object) -> np.ndarray:
    """R_o (3 x 3), world -> body, for (roll, pitch, yaw) in rad (Z-Y-X)."""
    roll, pitch, yaw = (float(a) for a in np.asarray(euler, dtype=float).reshape(3))
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp_ = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp_], [0.0, 1.0, 0.0], [-sp_, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return (rz @ ry @ rx).T


def _vector3(name: str, value: object) -> np.ndarray:
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise InvalidArgumentError(f"{name} must be 3 finite numbers, got {value!r}")
    return arr


class Shape(Protocol):
    """A solid body in its own frame (centre at the origin)."""

    @property
    def rotation(self) -> np.ndarray:
        """R_o (3 x 3), world -> body."""
        ...

    @property
    def bounding_radius(self) -> float:
        """Radius (m) of a ball around the centre holding the whole body."""
        ...

    def distance(self, offset: np.ndarray) -> float:
        """Euclidean distance (m) from centre + offset (world frame) to the body."""
        ...


@dataclass(frozen=True)
class EllipsoidShape:
    """A rotated ellipsoid.

    Attributes:
        axes: semi-axes (a, b, c) along the body axes (m), all > 0.
        euler: orientation (roll, pitch, yaw) (rad), see the module docs.
    """

    axes: np.ndarray
    euler: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        object.__setattr__(self, "axes", _vector3("axes", self.axes))
        object.__setattr__(self, "euler", _vector3("euler", self.euler))
        if np.any(self.axes <= 0.0):
            raise InvalidArgumentError(f"axes must be positive, got {self.axes}")

    @property
    def rotation(self) -> np.ndarray:
        """R_o, world -> body (rows: body axes in world coordinates)."""
        return euler_to_world_to_body(self.euler)

    @property
    def bounding_radius(self) -> float:
        return float(np.max(self.axes))

    def transform(self, radius: float = 0.0) -> np.ndarray:
        """Omega^(1/2) for a UAV of the given radius (m): maps the enlarged ellipsoid
        to the unit sphere."""
        return np.diag(1.0 / (self.axes + radius)) @ self.rotation

    def distance(self, offset: object) -> float:
        """Euclidean distance (m) from centre + offset to the solid ellipsoid (0 inside)."""
        body = self.rotation @ np.asarray(offset, dtype=float)
        return distance_to_ellipsoid(body, self.axes)


def distance_to_ellipsoid(point: np.ndarray, axes: np.ndarray, iterations: int = 200) -> float:
    """Distance from ``point`` (body frame) to the solid axis-aligned ellipsoid.

    See :func:`distances_to_ellipsoid`; returns 0 for points inside.
    """
    return float(
        distances_to_ellipsoid(np.asarray(point, float).reshape(1, 3), axes, iterations)[0]
    )


def distances_to_ellipsoid(
    points: np.ndarray, axes: np.ndarray, iterations: int = 200
) -> np.ndarray:
    """Distances (M,) from body-frame points (M, 3) to the solid ellipsoid (0 inside).

    The closest surface point is ``q_i = a_i^2 p_i / (a_i^2 + s)`` for the root
    s >= 0 of ``sum (a_i p_i / (a_i^2 + s))^2 = 1`` (Lagrange condition), found
    by bisection, which is robust for every configuration including points on
    an axis.
    """
    p = np.abs(np.asarray(points, dtype=float).reshape(-1, 3))
    a = np.asarray(axes, dtype=float).reshape(1, 3)
    outside = np.sum((p / a) ** 2, axis=1) > 1.0
    out = np.zeros(p.shape[0])
    if not np.any(outside):
        return out
    q = p[outside]
    lo = np.zeros(q.shape[0])
    hi = np.max(a) * np.linalg.norm(q, axis=1) + 1.0
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        level = np.sum((a * q / (a * a + mid[:, None])) ** 2, axis=1) - 1.0
        lo = np.where(level > 0.0, mid, lo)
        hi = np.where(level > 0.0, hi, mid)
    s_root = 0.5 * (lo + hi)
    closest = a * a * q / (a * a + s_root[:, None])
    out[outside] = np.linalg.norm(q - closest, axis=1)
    return out


def spheres_collide(p_i: object, p_j: object, r_i: float, r_j: float) -> bool:
    """UAV-UAV collision, eq. 2: ||p_i - p_j|| <= r_i + r_j (m)."""
    diff = np.asarray(p_i, dtype=float) - np.asarray(p_j, dtype=float)
    return bool(np.linalg.norm(diff) <= r_i + r_j)
