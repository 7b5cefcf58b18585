"""What a formation controller flies when a C/GMRES step is refused: recovery, then the brake.

A refused step (see :class:`ccmpc.ocp.status.SolverStatus`, an input beyond
the bounds' slack, or an UNCONVERGED stretch) starts a *recovery* when there
is a good plan: the UAV flies the last good plan shifted to the current time
while damped Newton-GMRES iterations with a larger kmax re-converge the
solver from it. When the shifted plan runs out (``recovery_max_steps``, or
the plan's last stage) without re-convergence, or when there is no good plan,
the UAV brakes (:func:`~ccmpc.avoidance.brake.brake_command`, counted as a
*fallback*) and the solver starts afresh at the next step.
"""

from __future__ import annotations

import enum
from collections.abc import Sequence
from typing import cast

import numpy as np

from ccmpc.avoidance.brake import brake_command
from ccmpc.avoidance.command_map import CommandMap
from ccmpc.avoidance.config import ControllerConfig
from ccmpc.avoidance.solver_session import SolverSession
from ccmpc.errors import SolverError
from ccmpc.estimation.predictor import BodyPrediction
from ccmpc.vehicles import VehicleModel

__all__ = ["ControlMode", "RecoveryPolicy"]


class ControlMode(enum.IntEnum):
    """What produced a UAV's command at one step (logged as ``control_mode``).

    Examples:
        >>> import ccmpc
        >>> [mode.name for mode in ccmpc.ControlMode]
        ['NOMINAL', 'RECOVERY', 'BRAKE']
    """

    NOMINAL = 0  # a C/GMRES step that was taken
    RECOVERY = 1  # the shifted last good plan while the solver re-converges
    BRAKE = 2  # the safe brake (last resort)


class RecoveryPolicy:
    """The recovery and the brake of one controller.

    Args:
        session: the controller's solver session (its good plan is what a recovery flies).
        config: the controller settings (the ``recovery_*`` ones).
        commands: the OCP input -> vehicle command map.
        vehicle: the vehicle model (its safe command brakes).
        radius: the UAV's radius (m), added to each body's size for the brake.

    Attributes:
        fallbacks: number of brakes.
        recoveries: number of recovery episodes.
        events: (time s, message) of each refused step, recovery end and brake.
        mode: the :class:`ControlMode` of the last command.
    """

    def __init__(self, session: SolverSession, config: ControllerConfig, commands: CommandMap,
                 vehicle: VehicleModel, radius: float) -> None:  # fmt: skip
        self.session = session
        self.config = config
        self.commands = commands
        self.vehicle = vehicle
        self.radius = float(radius)
        self.fallbacks = 0
        self.recoveries = 0
        self.events: list[tuple[float, str]] = []
        self.mode = ControlMode.NOMINAL
        self._start: float | None = None  # time the running recovery began

    @property
    def active(self) -> bool:
        """A recovery is running."""
        return self._start is not None

    def refused(self, t: float, x_hat: np.ndarray, p: np.ndarray, error: SolverError,
                bodies: Sequence[BodyPrediction]) -> np.ndarray:  # fmt: skip
        """The command at time t (s) after the step ``error`` refused: the first
        recovery step, or the brake without a good plan."""
        self.session.count(error.info)
        self.events.append((t, str(error)))
        if self.session.good is None:
            return self.brake(t, x_hat, bodies, "no good plan to follow")
        self.recoveries += 1
        self._start = t
        self.session.solver.set_solution(self.session.shifted_good(t))
        return self.recover(t, x_hat, p, bodies)

    def recover(self, t: float, x_hat: np.ndarray, p: np.ndarray,
                bodies: Sequence[BodyPrediction]) -> np.ndarray:  # fmt: skip
        """One recovery step: damped Newton-GMRES from the shifted plan; fly that plan
        (or the solver's, once re-converged; or brake, once the plan ran out)."""
        cfg, session = self.config, self.session
        k = session.stages_since_good(t)
        steps = round((t - cast(float, self._start)) / cfg.sampling_time)
        if steps >= cfg.recovery_max_steps or k >= cfg.steps - 1:
            self._start = None
            return self.brake(t, x_hat, bodies, f"no re-convergence within {steps} steps")
        # re-converged: ||F|| back near its usual level (median of the last nominal steps)
        threshold = max(cfg.recovery_residual, cfg.recovery_factor * session.usual_residual())
        converged, u, residual = self._refine(t, x_hat, p, threshold)
        if converged:
            self.events.append((t, f"recovered after {steps} steps (||F|| = {residual:.3g})"))
            self._start = None
            session.mark_good(t)
            self.mode = ControlMode.NOMINAL
            return self.commands.clipped(u)
        self.mode = ControlMode.RECOVERY
        return self.commands.clipped(self.commands.command_of(session.good_inputs(k)))

    def _refine(self, t: float, x_hat: np.ndarray, p: np.ndarray,
                threshold: float) -> tuple[bool, np.ndarray, float]:  # fmt: skip
        """(re-converged, the solver's command, ||F||) after the recovery's Newton
        iterations; a refused iteration puts the shifted good plan back."""
        cfg, session = self.config, self.session
        try:
            residual = session.solver.refine(
                t, x_hat, p, iterations=cfg.recovery_iterations, tol=threshold,
                kmax=cfg.recovery_kmax, damping=cfg.recovery_damping,
            )  # fmt: skip
            session.count(session.solver.last_step)
            u = self.commands.command_of(session.solver.inputs[0])
            converged = residual <= threshold
            if converged:
                self.commands.check(t, u)
        except SolverError as exc:
            session.count(exc.info)
            session.solver.set_solution(session.shifted_good(t))
            return False, np.empty(0), np.nan
        return converged, u, residual

    def brake(self, t: float, x_hat: np.ndarray, bodies: Sequence[BodyPrediction],
              why: str) -> np.ndarray:  # fmt: skip
        """Last resort: brake, pushing away from bodies predicted to come near."""
        self.fallbacks += 1
        self.events.append((t, f"brake: {why}"))
        self.session.restart()
        self.mode = ControlMode.BRAKE
        return brake_command(self.vehicle, x_hat, bodies, self.radius)
