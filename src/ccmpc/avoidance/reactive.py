"""Reactive avoidance: choose a velocity each step, fly it by velocity tracking.

The reactive methods (``orca``, ``potential-field``) see what the MPC methods
see (the UAV's estimate, its reference and the predicted bodies) but plan no
horizon: each step, a preferred velocity towards the reference,
``v_pref = v_ref + k_p (p_ref - p)`` capped at ``reactive_max_speed``, is
changed by the method into a velocity command, which the vehicle model's
``track_velocity`` turns into its command. They ignore the covariances (as
the paper argues such methods do) and have no solver, so they never recover
or brake.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable, Sequence

import numpy as np

from ccmpc.avoidance.config import ControllerConfig, ReactiveSettings
from ccmpc.components import ControlInfo, Reference
from ccmpc.estimation.predictor import BodyPrediction, Estimate
from ccmpc.vehicles import VehicleModel

__all__ = ["ReactiveController", "preferred_velocity"]

#: (own position, own velocity, preferred velocity, bodies, own radius, settings) -> v_cmd
VelocityRule = Callable[
    [np.ndarray, np.ndarray, np.ndarray, Sequence[BodyPrediction], float, ReactiveSettings],
    np.ndarray,
]


def preferred_velocity(
    position: np.ndarray, reference: Reference, settings: ReactiveSettings
) -> np.ndarray:
    """v_ref + k_p (p_ref - p), scaled down to at most reactive_max_speed (m/s)."""
    v = reference.velocity + settings.reactive_position_gain * (reference.position - position)
    speed = float(np.linalg.norm(v))
    if speed > settings.reactive_max_speed:
        v = v * (settings.reactive_max_speed / speed)
    return v


class ReactiveController:
    """The Controller protocol around a velocity rule (see the module docs).

    Attributes (as the MPC controller's, for the run's records): ``fallbacks``,
    ``recoveries`` (always 0), ``status_counts`` (empty), ``events``.
    """

    def __init__(
        self, rule: VelocityRule, config: ControllerConfig, vehicle: VehicleModel, radius: float
    ) -> None:
        self.rule = rule
        self.settings = config.reactive
        self.horizon = config.horizon
        self.vehicle = vehicle
        self.radius = float(radius)
        self.fallbacks = 0
        self.recoveries = 0
        self.status_counts: Counter[str] = Counter()
        self.events: list[tuple[float, str]] = []
        bounds = np.array(vehicle.input_bounds())
        self._lower, self._upper = bounds[:, 0], bounds[:, 1]

    def command(
        self,
        t: float,
        estimate: Estimate,
        reference: Reference,
        predictions: Sequence[BodyPrediction],
    ) -> tuple[np.ndarray, ControlInfo]:
        p, v = self.vehicle.position(estimate.x), self.vehicle.velocity(estimate.x)
        v_pref = preferred_velocity(p, reference, self.settings)
        v_cmd = self.rule(p, v, v_pref, predictions, self.radius, self.settings)
        u = self.vehicle.track_velocity(v, v_cmd, self.settings.reactive_velocity_gain)
        info = ControlInfo(residual=math.nan, planned_last_position=p + v * self.horizon)
        return np.clip(u, self._lower, self._upper), info
