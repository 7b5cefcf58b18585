"""One UAV's formation MPC: C/GMRES on the formation OCP, with recovery and a brake.

:class:`FormationMPC` implements the closed loop's
:class:`~ccmpc.components.Controller`: from the estimate, the reference
and the predictions of the other bodies it packs the OCP's named parameters
(:class:`~ccmpc.avoidance.formation_ocp.FormationParameters`), takes one
C/GMRES step and returns the vehicle command with a
:class:`~ccmpc.components.ControlInfo`.

If a C/GMRES step is refused (see :class:`ccmpc.ocp.status.SolverStatus`),
returns an input more than 5 % of the input range outside the bounds, or ends
a stretch of ``unconverged_steps`` steps whose ||F|| stayed above
``unconverged_residual`` (UNCONVERGED: the continuation lost the solution
although each step was taken), it does not brake: it keeps flying the last
good plan (made by the last step that started at ||F|| <= ``unconverged_residual``),
shifted to the current time, while damped Newton-GMRES iterations with a
larger kmax re-converge the solver from that shifted plan (a *recovery*).
Only when the shifted plan runs out (``recovery_max_steps``) without
re-convergence does it brake (the last
resort, counted as a *fallback*): the vehicle model's safe command, pushing
away from any body predicted to come near (:func:`~ccmpc.avoidance.brake.evasion_push`).
Inputs within the slack are clipped to the bounds (the actuator's limits).

With a :class:`~ccmpc.avoidance.neighbourhood.Neighbourhood` the OCP has fixed
body slots: every step the nearest bodies fill them (docs/explanation/neighbourhoods.md);
the brake and the logged chance margins still see every body.

The parts, each in its own module: the solver's life-cycle and the last good
plan (:mod:`~ccmpc.avoidance.solver_session`), the recovery and the brake
(:mod:`~ccmpc.avoidance.recovery`), the packing of the parameters (one route,
:meth:`FormationParameters.write`), what only the logs need
(:mod:`~ccmpc.avoidance.diagnostics`) and the shared plan
(:mod:`~ccmpc.avoidance.plan_sharing`).
"""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Sequence

import numpy as np

from ccmpc.avoidance.command_map import CommandMap
from ccmpc.avoidance.config import ControllerConfig
from ccmpc.avoidance.diagnostics import logged_margins, margins_call, plan_end
from ccmpc.avoidance.formation_ocp import INACTIVE_SLOT, PAPER_VEHICLE, FormationParameters
from ccmpc.avoidance.neighbourhood import Neighbourhood
from ccmpc.avoidance.parameter_packing import stacked_bodies
from ccmpc.avoidance.plan_sharing import PlanSharing
from ccmpc.avoidance.recovery import ControlMode, RecoveryPolicy
from ccmpc.avoidance.registry import get_method
from ccmpc.avoidance.risk_relaxation import RiskRelaxation
from ccmpc.avoidance.slot_packing import SlotPacker
from ccmpc.avoidance.solver_session import SolverSession, solver_options
from ccmpc.components import ControlInfo, Reference
from ccmpc.errors import SolverError
from ccmpc.estimation.predictor import BodyPrediction, Estimate, SharedPlan, StackedPredictions
from ccmpc.ocp import OCP, compile_ocp
from ccmpc.ocp.eager import compile_calls
from ccmpc.ocp.progress import kernel_build
from ccmpc.vehicles import VehicleModel

__all__ = ["ControlMode", "FormationMPC", "UAVController"]


class FormationMPC:
    """One UAV's C/GMRES controller with recovery and a last-resort brake.

    Args:
        ocp: the UAV's OCP (:func:`~ccmpc.avoidance.formation_ocp.build_uav_ocp`).
        parameters: the OCP's named parameter layout (from the same function).
        config: the controller settings.
        vehicle: the vehicle model the OCP was built for.
        radius: this UAV's radius (m), added to each body's size for the brake.
        neighbourhood: the slot assignment when ``parameters`` is a slotted layout
            (its slot counts must match), else None (every body in its own block).

    Attributes:
        fallbacks: number of brakes (the last resort).
        recoveries: number of recovery episodes (entered after a refused step).
        status_counts: SolverStatus name -> number of steps with that status.
        events: (time, message) of each refused step, recovery end and brake.
        mode: the :class:`ControlMode` of the last command.

    Examples:
        >>> import ccmpc
        >>> scenario = ccmpc.builtin_scenario("paper-dynamic-obstacles")
        >>> controller = ccmpc.controller_for(scenario, uav=1, method="deterministic")
        >>> isinstance(controller, ccmpc.FormationMPC)
        True
    """

    def __init__(
        self,
        ocp: OCP,
        parameters: FormationParameters,
        config: ControllerConfig,
        vehicle: VehicleModel = PAPER_VEHICLE,
        radius: float = 0.1,
        neighbourhood: Neighbourhood | None = None,
        *,
        obstacles: int = 0,
    ):
        if (neighbourhood is not None) != parameters.slotted or (
            neighbourhood is not None
            and neighbourhood.slot_counts != (parameters.n_obstacles, parameters.n_neighbours)
        ):
            raise SolverError("a slotted OCP needs a Neighbourhood with the same slot counts")
        self.neighbourhood = neighbourhood
        self.layout = parameters
        self._packer = (
            None if neighbourhood is None else SlotPacker(parameters, neighbourhood.shapes)
        )
        self.config = config
        self.vehicle = vehicle
        self.radius = float(radius)
        self.kappa = config.erfinv_term
        self.chance_margin = get_method(config.method).chance_margin
        avoidance = config.avoidance
        self._risk = RiskRelaxation(
            avoidance.delta, avoidance.delta_ceiling if self.chance_margin else 0.0,
            avoidance.relaxation_clearance, radius, obstacles,
        )  # fmt: skip
        self.fixed_covariances = None
        self._bodies: StackedPredictions = stacked_bodies(())  # of the last command
        self._commands = CommandMap(vehicle, ocp)
        # one build, reported on the logger ccmpc.compile (ccmpc.ocp.progress): the
        # OCP's kernels, the solver's and this controller's own, all compiled here
        parts = ("generate", config.shooting, "controller")
        with kernel_build(ocp.name, ocp.statement_size, parts) as build:
            self.compiled = compile_ocp(ocp)
            self.solver = solver_options(config).build(self.compiled)
            compile_calls(self._kernel_calls(), build)
            self._session = SolverSession(self.solver, config)
            self._recovery = RecoveryPolicy(self._session, config, self._commands, vehicle,
                                            self.radius)  # fmt: skip
            self._sharing = PlanSharing(vehicle, self.solver, config.steps)
            self._load_machine_code()

    @property
    def fixed_covariances(self) -> tuple[np.ndarray, list[np.ndarray]] | None:
        """(own cubic, per-body cubics): fixed covariances packed instead of the live
        ones (the ``deterministic-matched`` method), None: the live ones."""
        return self._fixed

    @fixed_covariances.setter
    def fixed_covariances(self, value: tuple[np.ndarray, list[np.ndarray]] | None) -> None:
        self._fixed = value
        #: the per-body cubics stacked (n, 4, 6), as the packing reads them
        self._fixed_polys = np.zeros((0, 4, 6))
        if value is not None:
            cubics = value[1]
            self._fixed_polys = np.array(cubics, dtype=float).reshape(len(cubics), 4, 6)

    def _kernel_calls(self) -> list[tuple[object, tuple]]:
        """This controller's own compiled kernels (the solver compiles its kernels
        itself), each with arguments of the types :meth:`command` passes."""
        calls = [margins_call(), self._risk.call()]
        if self.neighbourhood is None or self._packer is None:
            calls.append(self.layout.write_call())
        else:
            calls += self.neighbourhood.entry_point_calls()
            calls += self._packer.entry_point_calls(self.neighbourhood.assignment)
        return calls

    def _load_machine_code(self) -> None:
        """Take the solver through every call of a run on a placeholder problem
        (:meth:`SolverSession.warm_up`), so that the first control step does the work
        of any later one. Every kernel is compiled before this (nothing here compiles)."""
        x = np.zeros(self.compiled.n_x)
        p = np.zeros(self.compiled.n_p)
        if self.layout.slotted:
            p = self.layout.pack_slots(
                0.0, x[:3], x[:3], np.zeros((4, 6)), [INACTIVE_SLOT] * self.layout.n_bodies
            )
        p[self.layout.slice("kappa")] = 1.0
        for k in range(self.layout.n_bodies):
            p[self.layout.slice(f"body{k}.position").start] = 10.0 + k  # bodies away
        self._session.warm_up(x, p, self.config.recovery_kmax)

    # ------------------------------------------------------------ the command
    def command(
        self,
        t: float,
        estimate: Estimate,
        reference: Reference,
        predictions: Sequence[BodyPrediction],
    ) -> tuple[np.ndarray, ControlInfo]:
        """The vehicle command at time t (s) and what happened (the Controller protocol).

        ``predictions``: the obstacles, then the other UAVs, in the OCP's body order
        (a list, or a StackedPredictions). The info's ``decision_seconds`` covers the
        packing, the solver step and any recovery; the margins and the plan's end,
        computed after it for the logs, are not in it.
        """
        start = time.perf_counter()
        bodies = stacked_bodies(predictions)  # once: packing, margins and brake share it
        if self._fixed is not None:
            estimate = Estimate(estimate.x, self._fixed[0])
            bodies = StackedPredictions(
                bodies.positions, bodies.velocities, self._fixed_polys, bodies.sizes,
                bodies.nearby,
            )  # fmt: skip
        packed, delta = self._risk.relaxed(self.vehicle.position(estimate.x),
                                           estimate.position_covariance_poly, bodies,
                                           self._recovery.active)  # fmt: skip
        p = self._pack(t, estimate, reference, packed)
        self._bodies = bodies
        u = self.command_from_parameters(t, estimate.x, p)
        decided = time.perf_counter() - start
        margins: tuple[tuple[float, float], ...] = ()
        if self.chance_margin:
            margins = logged_margins(
                self.vehicle.position(estimate.x), estimate.position_covariance_poly, packed,
                self.kappa, self.config.horizon,
            )  # fmt: skip
        else:
            delta = math.nan
        residual, status = self.residual_norm, self.last_status
        states = self._session.predicted_states(t, estimate.x, p)
        self._sharing.record(t, states if self.mode is ControlMode.NOMINAL else None)
        info = ControlInfo(residual, status, int(self.mode), margins,
                           plan_end(self.vehicle, states), decided, delta)  # fmt: skip
        return u, info

    def _pack(
        self, t: float, estimate: Estimate, reference: Reference, bodies: StackedPredictions
    ) -> np.ndarray:
        """The parameter vector at time t (s); a slotted OCP's slots filled first."""
        own = estimate.position_covariance_poly
        if self.neighbourhood is None or self._packer is None:
            return self.layout.pack(t, reference.position, reference.velocity, own, bodies,
                                    self.kappa)  # fmt: skip
        assignment = self.neighbourhood.assign(
            self.vehicle.position(estimate.x), self.vehicle.velocity(estimate.x),
            bodies.positions, bodies.velocities, bodies.nearby,
        )  # fmt: skip
        return self._packer.pack(t, reference.position, reference.velocity, own, bodies,
                                 assignment, self.kappa)  # fmt: skip

    @property
    def plan(self) -> SharedPlan | None:
        """The plan of the last command (what the UAV shares with ``[communication]
        neighbours = "plan"``), None unless that command was a nominal C/GMRES step."""
        return self._sharing.plan

    def command_from_parameters(self, t: float, x_hat: np.ndarray, p: np.ndarray) -> np.ndarray:
        """The vehicle command at time t for the estimate x_hat and a packed parameter
        vector p (brake evasion then sees the bodies of the last :meth:`command`)."""
        recovery = self._recovery
        if recovery.active:
            return recovery.recover(t, x_hat, p, self._bodies)
        try:
            inputs, info = self._session.step(t, x_hat, p)
            u = self._commands.command_of(inputs)
            self._commands.check(t, u)
            self._session.check_converged(t, info)
        except SolverError as exc:
            return recovery.refused(t, x_hat, p, exc, self._bodies)
        self._session.accept(t, info)
        recovery.mode = ControlMode.NOMINAL
        return self._commands.clipped(u)

    # ------------------------------------------------------------ what it reports
    @property
    def fallbacks(self) -> int:
        """Number of brakes (the last resort)."""
        return self._recovery.fallbacks

    @property
    def recoveries(self) -> int:
        """Number of recovery episodes (entered after a refused step)."""
        return self._recovery.recoveries

    @property
    def events(self) -> list[tuple[float, str]]:
        """(time, message) of each refused step, recovery end and brake."""
        return self._recovery.events

    @property
    def mode(self) -> ControlMode:
        """The :class:`ControlMode` of the last command."""
        return self._recovery.mode

    @property
    def status_counts(self) -> Counter[str]:
        """SolverStatus name -> number of steps with that status."""
        return self._session.status_counts

    @property
    def residual_norm(self) -> float:
        """||F|| that the last solver step saw (before it moved), NaN before any."""
        info = self.solver.last_step
        return math.nan if info is None else info.residual

    @property
    def last_status(self) -> int:
        """Status code of the last solver step (-1 before any)."""
        info = self.solver.last_step
        return -1 if info is None else int(info.status)


#: the former name, kept for library callers
UAVController = FormationMPC
