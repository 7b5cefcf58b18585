"""Degraded sensing: latency (in control steps) and dropouts.

:class:`LatentSensor` reports the state of ``latency`` control steps ago (the
first readings repeat the initial state); the filter is not told, so latency
is a mismatch. :class:`DropoutSensor` loses each reading with a given
probability and then returns None; :class:`SkipMissing` wraps the estimator so
that it only predicts over a lost reading. The wrapped sensor is measured on
every call, lost or not, so the noise stream stays aligned whatever is lost.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from ccmpc.errors import InvalidArgumentError

__all__ = ["DropoutSensor", "LatentSensor", "SkipMissing"]


class LatentSensor:
    """The inner sensor applied to the true state of ``latency`` steps ago (>= 0)."""

    def __init__(self, inner, latency: int) -> None:
        if int(latency) != latency or latency < 0:
            raise InvalidArgumentError(f"latency_steps must be an integer >= 0, got {latency!r}")
        self.inner = inner
        self.latency = int(latency)
        self._history: deque[np.ndarray] = deque(maxlen=self.latency + 1)

    def measure(self, x: np.ndarray) -> np.ndarray:
        self._history.append(np.array(x, dtype=float))
        return self.inner.measure(self._history[0])


class DropoutSensor:
    """The inner sensor's reading, lost (None) with ``probability`` per call, one
    uniform draw per call from ``rng``."""

    def __init__(self, inner, probability: float, rng: np.random.Generator) -> None:
        if not 0.0 <= probability < 1.0:
            raise InvalidArgumentError(f"dropout_probability must be in [0, 1), got {probability}")
        self.inner = inner
        self.probability = float(probability)
        self.rng = rng
        self.lost = 0  # readings lost so far

    def measure(self, x: np.ndarray) -> np.ndarray | None:
        y = self.inner.measure(x)
        if self.rng.random() < self.probability:
            self.lost += 1
            return None
        return y


class SkipMissing:
    """An estimator that skips the correction when the reading is None (lost)."""

    def __init__(self, inner) -> None:
        self.inner = inner

    def correct(self, y: np.ndarray | None) -> None:
        if y is not None:
            self.inner.correct(y)

    def predict(self, u):
        return self.inner.predict(u)

    def estimate(self):
        return self.inner.estimate()

    def prediction(self, size: float = 0.0):
        return self.inner.prediction(size)

    def __getattr__(self, name: str):
        # only reached for names this class lacks; never for ``inner`` itself or
        # special names (copy.deepcopy probes those before ``inner`` exists)
        if name == "inner" or name.startswith("__"):
            raise AttributeError(name)
        return getattr(self.inner, name)
