"""White-noise acceleration: the obstacle tracker's own model, simulated exactly.

Each axis is a position-velocity pair driven by white acceleration noise of
spectral density ``q = acceleration_std**2`` (m^2/s^3): the velocity is a random
walk. Between two instants dt apart the exact discretisation is

    [p, v]+ = [[1, dt], [0, 1]] [p, v] + w,   w ~ N(0, q [[dt^3/3, dt^2/2], [dt^2/2, dt]]),

the same transition and covariance as
:meth:`ccmpc.estimation.obstacle_tracker.ObstacleFilter.predict`, so a tracker
with ``obstacle_acceleration_std = acceleration_std`` is matched to the world.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ccmpc.errors import InvalidArgumentError
from ccmpc.world.motion import ConstantVelocity

__all__ = ["WhiteNoiseAcceleration"]


@dataclass(frozen=True)
class WhiteNoiseAcceleration:
    """An obstacle whose velocity is a random walk.

    Attributes:
        center: position at t = 0 (m, world frame).
        velocity: velocity at t = 0 (m/s, world frame).
        acceleration_std: sqrt of the acceleration spectral density,
            m/s^2/sqrt(s) (>= 0; 0 is constant velocity), the same on each axis.
    """

    center: np.ndarray
    velocity: np.ndarray
    acceleration_std: float

    def __post_init__(self) -> None:
        base = ConstantVelocity(self.center, self.velocity)  # validates both
        object.__setattr__(self, "center", base.center)
        object.__setattr__(self, "velocity", base.velocity)
        std = float(self.acceleration_std)
        if not np.isfinite(std) or std < 0:
            raise InvalidArgumentError(f"acceleration_std must be >= 0, got {std!r}")
        object.__setattr__(self, "acceleration_std", std)

    def positions(self, times: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Centre (K, 3) (m) at the instants ``times`` (K,) (s, non-decreasing, >= 0),
        with 6 standard normal draws per instant from ``rng`` whatever the times."""
        times = np.asarray(times, dtype=float).reshape(-1)
        if times.size and (times[0] < 0 or np.any(np.diff(times) < 0)):
            raise InvalidArgumentError("times must be >= 0 and non-decreasing")
        draws = rng.normal(size=(times.size, 3, 2))
        q = self.acceleration_std**2
        p, v = self.center.copy(), self.velocity.copy()
        out = np.empty((times.size, 3))
        previous = 0.0
        for k, t in enumerate(times):
            dt = t - previous
            previous = t
            if dt > 0 and q > 0:
                L = np.linalg.cholesky(q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]]))
                w = draws[k] @ L.T  # (3, 2): [position, velocity] noise per axis
                p = p + dt * v + w[:, 0]
                v = v + w[:, 1]
            else:
                p = p + dt * v
            out[k] = p
        return out
