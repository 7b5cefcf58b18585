"""A deliberately weak UAV estimate: the latest raw reading (``[sensing] estimate = "raw"``).

The paper's claim is that CCMPC helps where sensor errors reach the
controller. With the Kalman filter they hardly do (position error about 8 mm
against 90 mm readings in the paper scenario), so the experiments also fly on
the readings themselves: :class:`RawReadingEstimate` wraps the vehicle's Kalman
filter, which keeps running for the entries no sensor measures (the attitude),
and replaces each measured entry of the estimate by the latest reading. Its
covariance says so: the measured rows and columns of P become the sensors'
R (no correlation with the rest), and the horizon cubic and the prediction the
others use are formed from that P, as the filter forms them from its own.

A step without a reading (a dropout) gives the filter's own estimate.
"""

from __future__ import annotations

import numpy as np

from ccmpc.estimation.predictor import BodyPrediction, Estimate, constant_velocity_prediction
from ccmpc.estimation.vehicle_filter import VehicleFilter

__all__ = ["RawReadingEstimate"]


class RawReadingEstimate:
    """The :class:`~ccmpc.components.Estimator` that reports the latest reading.

    Args:
        inner: the vehicle's Kalman filter (keeps predicting and correcting).
    """

    def __init__(self, inner: VehicleFilter) -> None:
        self.inner = inner
        self._measured = np.flatnonzero(inner.H.any(axis=0))
        self._rows = np.argmax(inner.H[:, self._measured], axis=0)  # reading of each entry
        self._reading: np.ndarray | None = None

    def correct(self, y: np.ndarray | None) -> None:
        self._reading = None if y is None else np.array(y, dtype=float)
        if y is not None:
            self.inner.correct(y)

    def predict(self, u: np.ndarray) -> None:
        self._reading = None
        self.inner.predict(u)

    def mean_and_covariance(self) -> tuple[np.ndarray, np.ndarray]:
        """(x, P): the filter's, with the measured entries replaced by the reading
        and their rows and columns of P by the sensors' R."""
        x, P = self.inner.x.copy(), self.inner.P.copy()
        if self._reading is None:
            return x, P
        idx = self._measured
        x[idx] = self._reading[self._rows]
        P[idx, :] = 0.0
        P[:, idx] = 0.0
        P[np.ix_(idx, idx)] = self.inner.R[np.ix_(self._rows, self._rows)]
        return x, P

    def estimate(self) -> Estimate:
        x, P = self.mean_and_covariance()
        return Estimate(x, self.inner.horizon_covariance_poly(*self.inner.horizon, P=P))

    def prediction(self, size: float = 0.0) -> BodyPrediction:
        x, P = self.mean_and_covariance()
        pv = self.inner.pv_indices
        return constant_velocity_prediction(
            x[pv[:3]], x[pv[3:]], P[np.ix_(pv, pv)], self.inner.prediction_std, size
        )

    def __getattr__(self, name: str):
        # only reached for names this class lacks (the filter's x, P, horizon, ...)
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)
