"""The closed loop's components, as protocols, and the small records they pass.

One control period (docs/explanation/architecture.md)::

    Plant.state -> Sensor.measure -> Estimator.correct -> Estimate
    Predictor (other bodies over the horizon) -> BodyPrediction per body
    Controller.command(t, Estimate, Reference, predictions) -> (u, ControlInfo)
    Plant.step(u) ; Estimator.predict(u)

Implementations: :class:`ccmpc.plants.ModelPlant`,
:class:`ccmpc.sensors.StateSensor`, :class:`ccmpc.estimation.VehicleFilter`,
:class:`ccmpc.avoidance.mpc_controller.FormationMPC`; the obstacles'
:class:`ccmpc.world.motion.Motion` and shapes. :mod:`ccmpc.sim.loop` only
calls them.
"""

from __future__ import annotations

import enum
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ccmpc.estimation.predictor import BodyPrediction, Estimate

__all__ = [
    "ControlInfo",
    "Controller",
    "Estimate",
    "Estimator",
    "Plant",
    "Reference",
    "RunStatus",
    "Sensor",
    "timed_command",
]


@dataclass(frozen=True)
class Reference:
    """The target: position (m) and velocity (m/s) at time t.

    Examples:
        >>> import numpy as np
        >>> import ccmpc
        >>> ccmpc.Reference(np.array([1.0, 0.0, 0.0]), np.zeros(3)).position
        array([1., 0., 0.])
    """

    position: np.ndarray
    velocity: np.ndarray


@dataclass(frozen=True)
class ControlInfo:
    """What a controller reports about one command.

    Attributes:
        residual: ||F|| the solver step saw (NaN without a solver step).
        status: the :class:`~ccmpc.ocp.status.SolverStatus` code (-1: none).
        mode: 0 nominal, 1 recovery, 2 brake (:class:`~ccmpc.avoidance.mpc_controller.ControlMode`).
        margins: per body, the chance margin (m) at the first and the last stage
            (empty for methods that ignore the covariance).
        planned_last_position: (3,) where the controller plans (or, reactive,
            extrapolates) the vehicle to be at the end of the horizon (m).
        decision_seconds: wall time (s) the controller took to decide the command:
            packing its inputs, the solver step and any recovery, but not the
            diagnostics it computes only for the logs (margins, the plan's end).
            NaN: not measured by the controller (the loop then logs the whole call).

    Examples:
        >>> import ccmpc
        >>> info = ccmpc.ControlInfo()
        >>> info.status, ccmpc.ControlMode(info.mode).name
        (-1, 'NOMINAL')
    """

    residual: float = float("nan")
    status: int = -1
    mode: int = 0
    margins: tuple[tuple[float, float], ...] = ()
    planned_last_position: np.ndarray | None = None
    decision_seconds: float = float("nan")


def timed_command(
    controller: Controller,
    t: float,
    estimate: Estimate,
    reference: Reference,
    predictions: Sequence[BodyPrediction],
) -> tuple[np.ndarray, ControlInfo, float, float]:
    """``controller.command`` timed: (u, info, decision time, whole call) in s.

    The decision time is the controller's own :attr:`ControlInfo.decision_seconds`
    where it reports one, else the whole call.
    """
    start = time.perf_counter()
    u, info = controller.command(t, estimate, reference, predictions)
    whole = time.perf_counter() - start
    decision = info.decision_seconds
    return u, info, (decision if math.isfinite(decision) else whole), whole


class RunStatus(enum.Enum):
    """How a run ended.

    Examples:
        >>> import ccmpc
        >>> ccmpc.RunStatus("collision") is ccmpc.RunStatus.COLLISION
        True
    """

    COMPLETED = "completed"  # ran to the end, no contact
    COLLISION = "collision"  # ran to the end; at least one contact (see metrics)
    NUMERICAL_FAILURE = "numerical_failure"  # a state or command became non-finite: stopped

    @property
    def message(self) -> str:
        return {
            RunStatus.COMPLETED: "completed",
            RunStatus.COLLISION: "completed with at least one collision",
            RunStatus.NUMERICAL_FAILURE: "stopped: a state or command became non-finite",
        }[self]


class Plant(Protocol):
    """The true vehicle: its state and one control period of motion."""

    state: np.ndarray

    def step(self, u: np.ndarray, duration: float) -> None:
        """Advance the true state over ``duration`` (s) with the command u held."""
        ...


class Sensor(Protocol):
    def measure(self, x: np.ndarray) -> np.ndarray:
        """A noisy measurement of the true state x."""
        ...


class Estimator(Protocol):
    def correct(self, y: np.ndarray) -> None: ...

    def predict(self, u: np.ndarray) -> None: ...

    def estimate(self) -> Estimate: ...

    def prediction(self) -> BodyPrediction:
        """This vehicle as the others predict it."""
        ...


class Controller(Protocol):
    def command(
        self,
        t: float,
        estimate: Estimate,
        reference: Reference,
        predictions: Sequence[BodyPrediction],
    ) -> tuple[np.ndarray, ControlInfo]:
        """The command to apply at time t (s), and what happened."""
        ...
