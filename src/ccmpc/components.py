"""The closed loop's components, as protocols, and the small records they pass.

One control period (docs/explanation/architecture.md)::

    Plant.state -> Sensor.measure -> Estimator.correct -> Estimate
    Predictor (other bodies over the horizon) -> BodyPrediction per body
    Controller.command(t, Estimate, Reference, predictions) -> (u, ControlInfo)
    Plant.step(u) ; Estimator.predict(u)

Implementations: :class:`ccmpc.plants.ModelPlant`,
:class:`ccmpc.sensors.StateSensor`, :class:`ccmpc.estimation.VehicleFilter`,
:class:`ccmpc.avoidance.mpc_controller.FormationMPC`; the obstacles'
:class:`ccmpc.world.motion.Motion` and shapes. The protocols sit below every
implementation and below the loop that calls them (:mod:`ccmpc.sim.loop`), so a
controller depends on these types and not on the simulation.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ccmpc.estimation.predictor import BodyPrediction, Estimate

__all__ = [
    "BodyPrediction",
    "ControlInfo",
    "Controller",
    "Estimate",
    "Estimator",
    "Plant",
    "Reference",
    "Sensor",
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
        delta_in_force: the collision-probability bound of the chance constraints this
            command used: the configured delta, or more where it was relaxed
            (:mod:`ccmpc.avoidance.risk_relaxation`); NaN for a method without one.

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
    delta_in_force: float = float("nan")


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
