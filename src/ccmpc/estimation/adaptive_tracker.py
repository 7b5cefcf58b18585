"""A constant-velocity obstacle tracker whose process noise follows the innovations.

A fixed white-acceleration density q0 is right for an obstacle that drifts and wrong
for one that turns: while it manoeuvres, the fixed-noise filter lags its velocity
and reports a covariance that is too small, which is exactly when a chance
constraint needs it large. This tracker estimates the process noise from its own
corrections, as innovation-based adaptive Kalman filtering does (Mohamed & Schwarz,
"Adaptive Kalman filtering for INS/GPS", J. Geodesy 73, 1999; the adjustable process
noise of Bar-Shalom, Li & Kirubarajan, "Estimation with Applications to Tracking and
Navigation", 2001, section 11.2):

* each correction moves the velocity by dv = K_v nu (nu the innovation, K_v the
  velocity rows of the gain). One correction says little (at a high rate it is
  mostly measurement noise), but the corrections of an obstacle whose velocity
  wanders add up coherently, where the model's own corrections are white. Their
  fading sum s (time constant ``window``, factor a = exp(-T / window) per period T)
  therefore carries the velocity change the model missed: for a velocity random walk
  of density q, E|s|^2 = 3 q T / (1 - a^2), whatever density the filter assumed
  (once the window is longer than the filter's lag), so q_hat = (1 - a^2) |s|^2 / (3 T)
  estimates the density itself;
* q_hat is averaged with a fading memory of time constant ``memory`` (s), and the
  density in force is that average, at least q0 (the scenario's model: the tracker
  never trusts the obstacle more) and at most ``max_scale`` q0.

The density in force is the one the time update and the horizon's covariance cubic
use (:meth:`accel_std`), so the CCMPC margin grows during a manoeuvre and shrinks
back once the track is steady again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ccmpc.errors import ConfigError
from ccmpc.estimation.kalman import joseph_update
from ccmpc.estimation.obstacle_tracker import ObstacleFilter

__all__ = ["AdaptiveObstacleFilter"]


@dataclass
class AdaptiveObstacleFilter(ObstacleFilter):
    """Constant-velocity tracker with the innovation-based process noise above.

    Attributes:
        x, P, measurement_std: as :class:`ObstacleFilter`.
        accel_std: the floor density's square root, q0^(1/2) (m/s^2/sqrt(s)): the
            scenario's model of the obstacle.
        window: time constant of the fading sum of the velocity corrections (s).
        memory: time constant of the fading average of the density estimates (s).
        max_scale: the density in force is at most max_scale * q0 (-); with q0 = 0
            the cap is ``max_scale`` (m^2/s^3).
        density: the fading average of the density estimates (m^2/s^3); it starts
            at q0.

    Examples:
        >>> import numpy as np
        >>> import ccmpc
        >>> tracker = ccmpc.AdaptiveObstacleFilter(np.zeros(6), np.eye(6) * 0.01,
        ...                                        accel_std=0.1, measurement_std=0.05)
        >>> for k in range(100):  # the obstacle turns hard: the density rises
        ...     tracker.predict(0.01)
        ...     tracker.correct(np.array([0.0, 2.0 * (0.01 * k) ** 2, 0.0]))
        >>> bool(tracker.current_accel_std() > 0.1)
        True
    """

    window: float = 0.3
    memory: float = 1.0
    max_scale: float = 400.0
    density: float = 0.0
    _period: float = 0.0
    _corrections: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        for name in ("window", "memory"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(name, f"must be > 0 s, got {value}")
        if not (math.isfinite(self.max_scale) and self.max_scale >= 1):
            raise ConfigError("max_scale", f"must be >= 1, got {self.max_scale}")
        super().__post_init__()
        if self.density == 0.0:
            self.density = self.accel_std**2

    def current_accel_std(self) -> float:
        """The density in force, as its square root (m/s^2/sqrt(s))."""
        q0 = self.accel_std**2
        cap = self.max_scale * q0 if q0 > 0 else self.max_scale
        return math.sqrt(min(max(q0, self.density), cap))

    def predict(self, dt: float) -> None:
        """Time update over dt (s) with the density in force."""
        super().predict(dt)
        self._period = float(dt)

    def correct(self, y: np.ndarray) -> None:
        """Measurement update with a position y (m), then the density estimate from the
        velocity's corrections (none before the first time update: no period yet)."""
        y = np.ascontiguousarray(y, dtype=float)
        velocity = self.x[3:].copy()
        self.x, self.P = joseph_update(self.x, self.P, y, *self.measurement_model())
        if self._period <= 0:
            return
        a = math.exp(-self._period / self.window)
        self._corrections = a * self._corrections + (self.x[3:] - velocity)
        s = self._corrections
        estimate = (1.0 - a * a) * float(s @ s) / (3.0 * self._period)
        fade = math.exp(-self._period / self.memory)
        self.density = fade * self.density + (1.0 - fade) * estimate
