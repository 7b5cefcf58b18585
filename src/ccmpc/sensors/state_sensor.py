"""Sensors that report entries of the true state with white Gaussian noise."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["PositionSensor", "StateSensor"]


class StateSensor:
    """y = x[indices] + n, n ~ N(0, diag(std^2)), one draw per measurement.

    Args:
        indices: state index of each measured entry (the vehicle model's
            ``measurement_indices()``).
        std: (m,) standard deviation of each entry (m, m/s).
        rng: the random stream (a fixed-size draw per call, whatever the method).
    """

    def __init__(self, indices: Sequence[int], std: np.ndarray, rng: np.random.Generator):
        self.indices = np.asarray(indices, dtype=int)
        self.std = np.asarray(std, dtype=float)
        self.rng = rng

    def measure(self, x: np.ndarray) -> np.ndarray:
        noise = self.rng.normal(size=self.indices.size) * self.std
        return x[self.indices] + noise


class PositionSensor:
    """An obstacle's position (3,) (m) with white Gaussian noise of ``std`` (m)."""

    def __init__(self, std: float, rng: np.random.Generator):
        self.std = float(std)
        self.rng = rng

    def measure(self, position: np.ndarray) -> np.ndarray:
        return position + self.rng.normal(size=3) * self.std
