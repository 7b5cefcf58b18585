"""How obstacles move: motion models behind one protocol.

A :class:`Motion` gives an obstacle's centre at the control instants of a run
(:meth:`Motion.positions`), drawn once at the start from the run's own random
stream, so that every motion model (a stochastic one too) is reproducible from
the seed and the closed loop only reads it. :class:`ConstantVelocity` is the
paper's (2.2): ``c(t) = c0 + v t``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ccmpc.errors import InvalidArgumentError

__all__ = ["ConstantVelocity", "Motion"]


class Motion(Protocol):
    """An obstacle's motion."""

    def positions(self, times: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Centre (K, 3) (m) at the instants ``times`` (K,) (s), drawing any
        randomness from ``rng``."""
        ...


@dataclass(frozen=True)
class ConstantVelocity:
    """c(t) = center + velocity t (m, m/s; world frame)."""

    center: np.ndarray
    velocity: np.ndarray

    def __post_init__(self) -> None:
        for name in ("center", "velocity"):
            value = np.asarray(getattr(self, name), dtype=float).reshape(-1)
            if value.shape != (3,) or not np.all(np.isfinite(value)):
                raise InvalidArgumentError(f"{name} must be 3 finite numbers, got {value!r}")
            object.__setattr__(self, name, value)

    def position(self, t: float) -> np.ndarray:
        """Centre at time t (s)."""
        return self.center + self.velocity * float(t)

    def positions(self, times: np.ndarray, rng: np.random.Generator | None = None) -> np.ndarray:
        return np.array([self.position(t) for t in times]).reshape(-1, 3)
