"""A manoeuvring obstacle: constant velocity between random turns and speed changes.

Manoeuvres happen at the events of a Poisson process of rate ``rate`` (1/s).
At each one the horizontal velocity turns by an angle ~ N(0, turn_std^2) (rad)
about the vertical axis and its magnitude changes by ~ N(0, speed_std^2) (m/s),
kept >= 0; the vertical velocity is kept. Between events the obstacle flies
straight, so the path is piecewise linear and evaluated exactly. This is the
case a constant-velocity tracker does not model: its error comes in jumps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ccmpc.errors import InvalidArgumentError
from ccmpc.world.motion import ConstantVelocity

__all__ = ["Manoeuvring"]


@dataclass(frozen=True)
class Manoeuvring:
    """Random turns and speed changes at Poisson times.

    Attributes:
        center: position at t = 0 (m, world frame).
        velocity: velocity at t = 0 (m/s, world frame).
        rate: mean number of manoeuvres per second (1/s, >= 0).
        turn_std: standard deviation of one turn of the horizontal velocity (rad, >= 0).
        speed_std: standard deviation of one change of the horizontal speed (m/s, >= 0).
    """

    center: np.ndarray
    velocity: np.ndarray
    rate: float
    turn_std: float
    speed_std: float = 0.0

    def __post_init__(self) -> None:
        base = ConstantVelocity(self.center, self.velocity)
        object.__setattr__(self, "center", base.center)
        object.__setattr__(self, "velocity", base.velocity)
        for name in ("rate", "turn_std", "speed_std"):
            value = float(getattr(self, name))
            if not np.isfinite(value) or value < 0:
                raise InvalidArgumentError(f"{name} must be >= 0, got {value!r}")
            object.__setattr__(self, name, value)

    def manoeuvres(self, end: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Event times (M,) (s, in (0, end]) and the velocity (M + 1, 3) (m/s) flown
        before the first and after each event."""
        times, velocities = [], [self.velocity.copy()]
        t = 0.0
        if self.rate > 0:
            while True:
                t += rng.exponential(1.0 / self.rate)
                if t > end:
                    break
                turn, dspeed = rng.normal(size=2) * (self.turn_std, self.speed_std)
                v = velocities[-1]
                speed = max(0.0, float(np.hypot(v[0], v[1])) + dspeed)
                heading = float(np.arctan2(v[1], v[0])) + turn
                times.append(t)
                velocities.append(
                    np.array([speed * np.cos(heading), speed * np.sin(heading), v[2]])
                )
        return np.array(times), np.array(velocities)

    def positions(self, times: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Centre (K, 3) (m) at the instants ``times`` (K,) (s, >= 0)."""
        times = np.asarray(times, dtype=float).reshape(-1)
        if times.size and times.min() < 0:
            raise InvalidArgumentError("times must be >= 0")
        end = float(times.max()) if times.size else 0.0
        events, velocities = self.manoeuvres(end, rng)
        # position at each event: integrate the piecewise-constant velocity
        starts = np.concatenate([[0.0], events])
        anchors = np.empty((starts.size, 3))
        anchors[0] = self.center
        for j in range(1, starts.size):
            anchors[j] = anchors[j - 1] + velocities[j - 1] * (starts[j] - starts[j - 1])
        segment = np.searchsorted(events, times, side="right")
        return anchors[segment] + velocities[segment] * (times - starts[segment])[:, None]
