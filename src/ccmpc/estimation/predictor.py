"""Predictions of the other bodies over the horizon, as the controllers receive them.

A :class:`BodyPrediction` is what a controller knows of one other body: its
estimated position (m) and velocity (m/s) now, the cubic of its position
covariance over the horizon (see :mod:`ccmpc.estimation.covariance`) and its
size for the brake's evasion (m). :func:`constant_velocity_prediction` forms
it from a [p, v] estimate and covariance under the constant-velocity model with
white-acceleration noise: the model of the obstacle tracker and, with
``PredictionSettings.neighbour_acceleration_std``, of the other UAVs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ccmpc.estimation.covariance import cv_position_covariance_poly

__all__ = ["BodyPrediction", "Estimate", "constant_velocity_prediction"]


@dataclass(frozen=True)
class Estimate:
    """A vehicle's state estimate as its controller receives it.

    Attributes:
        x: (n_x,) mean, ordered as the vehicle model's state.
        position_covariance_poly: (4, 6) cubic of the own position covariance over
            the horizon (see :mod:`ccmpc.estimation.covariance`).
    """

    x: np.ndarray
    position_covariance_poly: np.ndarray


@dataclass(frozen=True)
class BodyPrediction:
    """One body as a controller sees it (predicted at constant velocity).

    Attributes:
        position: (3,) estimated position now (m).
        velocity: (3,) estimated velocity (m/s).
        covariance_poly: (4, 6) cubic of the position covariance over the horizon.
        size: largest semi-axis or radius (m), for the brake's evasion.
    """

    position: np.ndarray
    velocity: np.ndarray
    covariance_poly: np.ndarray
    size: float = 0.0


def constant_velocity_prediction(
    position: np.ndarray,
    velocity: np.ndarray,
    covariance: np.ndarray,
    accel_std: float,
    size: float = 0.0,
) -> BodyPrediction:
    """BodyPrediction of a body with estimate [p, v] and 6x6 covariance ``covariance``
    (ordered p, v) under white-acceleration noise accel_std (m/s^2/sqrt(s))."""
    return BodyPrediction(
        np.array(position, dtype=float),
        np.array(velocity, dtype=float),
        cv_position_covariance_poly(covariance, accel_std),
        float(size),
    )
