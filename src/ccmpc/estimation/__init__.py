"""Estimation: the vehicle Kalman filter, the obstacle tracker, the predictions of
other bodies and their covariances over the horizon."""

from ccmpc.estimation.adaptive_tracker import AdaptiveObstacleFilter
from ccmpc.estimation.covariance import (
    cv_position_covariance_poly,
    poly_covariance,
)
from ccmpc.estimation.kalman import joseph_update
from ccmpc.estimation.obstacle_tracker import ObstacleFilter
from ccmpc.estimation.predictor import (
    BodyPrediction,
    StackedPredictions,
    constant_velocity_prediction,
)
from ccmpc.estimation.vehicle_filter import VehicleFilter

__all__ = [
    "AdaptiveObstacleFilter",
    "BodyPrediction",
    "ObstacleFilter",
    "StackedPredictions",
    "VehicleFilter",
    "constant_velocity_prediction",
    "cv_position_covariance_poly",
    "joseph_update",
    "poly_covariance",
]
