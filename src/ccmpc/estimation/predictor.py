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

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ccmpc.errors import InvalidArgumentError
from ccmpc.estimation.covariance import cv_position_covariance_poly

__all__ = [
    "BodyPrediction",
    "Estimate",
    "SharedPlan",
    "StackedPredictions",
    "constant_velocity_prediction",
]


@dataclass(frozen=True)
class Estimate:
    """A vehicle's state estimate as its controller receives it.

    Attributes:
        x: (n_x,) mean, ordered as the vehicle model's state.
        position_covariance_poly: (4, 6) cubic of the own position covariance over
            the horizon (see :mod:`ccmpc.estimation.covariance`).

    Examples:
        >>> import ccmpc
        >>> scenario = ccmpc.builtin_scenario("paper-dynamic-obstacles")
        >>> estimate = ccmpc.filter_for(scenario).estimate()
        >>> isinstance(estimate, ccmpc.Estimate), estimate.x.shape
        (True, (11,))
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

    Examples:
        >>> import ccmpc
        >>> tracker = ccmpc.tracker_for(ccmpc.builtin_scenario("paper-dynamic-obstacles"))
        >>> body = tracker.prediction(0.5)
        >>> isinstance(body, ccmpc.BodyPrediction), body.size
        (True, 0.5)
    """

    position: np.ndarray
    velocity: np.ndarray
    covariance_poly: np.ndarray
    size: float = 0.0


class StackedPredictions(Sequence):
    """Bodies' predictions held as stacked arrays: a read-only
    ``Sequence[BodyPrediction]`` whose items are made when asked for (row views of
    the arrays), for controllers that read the arrays themselves instead.

    The compiled simulation step keeps every body in such arrays; a controller that
    works on stacked bodies (the slotted :class:`~ccmpc.avoidance.FormationMPC`)
    takes them as they are instead of stacking the items again, and every other
    controller iterates the items as it would a list.

    Attributes:
        positions: (n, 3) estimated positions now (m).
        velocities: (n, 3) estimated velocities (m/s).
        covariance_polys: (n, 4, 6) covariance cubics over the horizon.
        sizes: (n,) largest semi-axes or radii (m).
        nearby: for a UAV's view of the bodies (the obstacles, then the other UAVs),
            the indices among the other UAVs (ascending) of those a neighbour search
            found near it (a superset of the UAVs within the search's radius), or
            None (no search: any UAV may be near).
    """

    __slots__ = ("covariance_polys", "nearby", "positions", "sizes", "velocities")

    def __init__(
        self,
        positions: np.ndarray,
        velocities: np.ndarray,
        covariance_polys: np.ndarray,
        sizes: np.ndarray,
        nearby: np.ndarray | None = None,
    ):
        n = positions.shape[0]
        if (
            positions.shape != (n, 3)
            or velocities.shape != (n, 3)
            or covariance_polys.shape != (n, 4, 6)
            or sizes.shape != (n,)
        ):
            raise InvalidArgumentError(
                "StackedPredictions needs positions and velocities (n, 3), covariance "
                f"cubics (n, 4, 6) and sizes (n,); got {positions.shape}, "
                f"{velocities.shape}, {covariance_polys.shape}, {sizes.shape}"
            )
        self.positions = positions
        self.velocities = velocities
        self.covariance_polys = covariance_polys
        self.sizes = sizes
        self.nearby = nearby

    def __len__(self) -> int:
        return self.positions.shape[0]

    def __getitem__(self, index):
        if isinstance(index, slice):
            return StackedPredictions(
                self.positions[index],
                self.velocities[index],
                self.covariance_polys[index],
                self.sizes[index],
            )
        return BodyPrediction(
            self.positions[index],
            self.velocities[index],
            self.covariance_polys[index],
            float(self.sizes[index]),
        )


@dataclass(frozen=True)
class SharedPlan:
    """A UAV's plan as it shares it with the others (``[communication] neighbours =
    "plan"``): its predicted positions and velocities at the OCP's stages.

    Attributes:
        start: time of stage 0 (s).
        stage_time: time between stages (s; 0 while a growing horizon is still 0).
        positions: (N+1, 3) planned positions (m).
        velocities: (N+1, 3) planned velocities (m/s).
    """

    start: float
    stage_time: float
    positions: np.ndarray
    velocities: np.ndarray

    def at(self, times: np.ndarray) -> np.ndarray:
        """(len(times), 3) planned positions (m) at the given times (s): linear
        between stages, at the last stage's velocity beyond the plan's end (and at
        stage 0's before its start)."""
        times = np.asarray(times, dtype=float)
        last = self.positions.shape[0] - 1
        if self.stage_time <= 0.0 or last == 0:
            return self.positions[0] + np.outer(times - self.start, self.velocities[0])
        f = (times - self.start) / self.stage_time
        i = np.clip(np.floor(f).astype(int), 0, last - 1)
        w = (f - i)[:, None]
        inside = (1.0 - w) * self.positions[i] + w * self.positions[i + 1]
        after = self.positions[last] + np.outer(
            times - self.start - last * self.stage_time, self.velocities[last]
        )
        before = self.positions[0] + np.outer(times - self.start, self.velocities[0])
        return np.where((f > last)[:, None], after, np.where((f < 0)[:, None], before, inside))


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
