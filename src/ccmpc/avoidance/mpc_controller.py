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
"""

from __future__ import annotations

import contextlib
import dataclasses
import enum
import math
import time
from collections import Counter, deque
from collections.abc import Sequence
from typing import cast

import numpy as np
from numba import njit

from ccmpc.avoidance.brake import evasion_push
from ccmpc.avoidance.config import ControllerConfig
from ccmpc.avoidance.formation_ocp import INACTIVE_SLOT, PAPER_VEHICLE, FormationParameters
from ccmpc.avoidance.neighbourhood import Neighbourhood
from ccmpc.avoidance.registry import get_method
from ccmpc.avoidance.slot_packing import SlotPacker
from ccmpc.components import ControlInfo, Reference
from ccmpc.errors import SolverError
from ccmpc.estimation.covariance import poly_covariance
from ccmpc.estimation.predictor import BodyPrediction, Estimate, SharedPlan, StackedPredictions
from ccmpc.ocp import CGMRES, OCP, compile_ocp
from ccmpc.ocp.cgmres import StepInfo
from ccmpc.ocp.eager import compile_calls, kernel_array
from ccmpc.ocp.progress import kernel_build
from ccmpc.ocp.status import SolverStatus
from ccmpc.vehicles import VehicleModel

__all__ = ["ControlMode", "FormationMPC", "UAVController"]

#: fraction of an input's range by which C/GMRES may overshoot a bound (the dummy-input
#: bound holds only up to the residual) before the step counts as a solver failure
INPUT_BOUND_SLACK = 0.05


#: max_residual while the first Newton iterations from a fresh initial guess run
_UNGUARDED = 1e300


def _stacked(
    predictions: Sequence[BodyPrediction],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The bodies as C-contiguous float arrays: positions (n, 3) m, velocities
    (n, 3) m/s and covariance cubics (n, 24); the arrays of a
    :class:`~ccmpc.estimation.predictor.StackedPredictions` as they are, when they
    are such arrays already (the compiled simulation step's are)."""
    n = len(predictions)
    if type(predictions) is StackedPredictions:
        positions, velocities = predictions.positions, predictions.velocities
        polys = predictions.covariance_polys
        if (
            positions.dtype == np.float64
            and velocities.dtype == np.float64
            and polys.dtype == np.float64
            and positions.flags.c_contiguous
            and velocities.flags.c_contiguous
            and polys.flags.c_contiguous
            and positions.flags.writeable
            and velocities.flags.writeable
            and polys.flags.writeable
        ):
            return positions, velocities, polys.reshape(n, 24)
    return (
        np.array([b.position for b in predictions], dtype=float).reshape(n, 3),
        np.array([b.velocity for b in predictions], dtype=float).reshape(n, 3),
        np.array([b.covariance_poly for b in predictions], dtype=float).reshape(n, 24),
    )


@njit(cache=True, error_model="numpy")
def _chance_margins(position, centres, polys, own, kappa, horizon):
    """(m, 2) chance margins kappa sqrt(2 n^T Sigma n) (m) at tau = 0 and at the
    horizon for the bodies at ``centres`` (n, 3) with covariance cubics ``polys``
    (n, 4, 6), the UAV at ``position`` with its own cubic ``own`` (4, 6); bodies at
    exactly the UAV's position are left out (m <= n). The operations of the NumPy
    route :meth:`FormationMPC._margins`, in its order (the same bits, tested)."""
    n = centres.shape[0]
    out = np.empty((n, 2))
    m = 0
    for b in range(n):
        d0 = position[0] - centres[b, 0]
        d1 = position[1] - centres[b, 1]
        d2 = position[2] - centres[b, 2]
        nd = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        if not nd > 0:
            continue
        x, y, z = d0 / nd, d1 / nd, d2 / nd
        q = (x * x, y * y, z * z, 2 * x * y, 2 * x * z, 2 * y * z)
        for j, tau in enumerate((0.0, horizon)):
            total = 0.0
            for e in range(6):
                c0 = polys[b, 0, e] + own[0, e]
                c1 = polys[b, 1, e] + own[1, e]
                c2 = polys[b, 2, e] + own[2, e]
                c3 = polys[b, 3, e] + own[3, e]
                total += q[e] * (c0 + tau * (c1 + tau * (c2 + tau * c3)))
            out[m, j] = kappa * np.sqrt(2.0 * total)
        m += 1
    return out[:m]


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
        # ||F|| above which a taken step does not make a good plan (inf: every one does)
        self._good_residual = config.unconverged_residual or math.inf
        self.kappa = config.erfinv_term
        self.chance_margin = get_method(config.method).chance_margin
        #: (own cubic, per-body cubics): fixed covariances packed instead of the live
        #: ones (the ``deterministic-matched`` method), None: the live ones
        self.fixed_covariances: tuple[np.ndarray, list[np.ndarray]] | None = None
        self.fallbacks = 0
        self.recoveries = 0
        self.status_counts: Counter[str] = Counter()
        self.events: list[tuple[float, str]] = []
        self.mode = ControlMode.NOMINAL
        self._plan_states: tuple[float, np.ndarray] | None = None  # (t, states) of `plan`
        self._needs_init = True
        self._good: tuple[float, np.ndarray] | None = None  # (time, solution) of the last good step
        self._nominal_residuals: deque[float] = deque(maxlen=50)  # ||F|| of nominal steps
        self._recovery_start: float | None = None
        self._predictions: Sequence[BodyPrediction] = ()
        bounds = np.array(vehicle.input_bounds())
        self._lower, self._upper = bounds[:, 0], bounds[:, 1]
        slack = INPUT_BOUND_SLACK * (self._upper - self._lower)
        # (low, high) per input with the slack, as floats: checked every step in Python,
        # where a loop over a few floats costs a fifth of four NumPy comparisons
        self._slack_bounds = list(
            zip((self._lower - slack).tolist(), (self._upper + slack).tolist(), strict=True)
        )
        # OCP inputs -> vehicle command: the held inputs (yaw) are 0
        held = set(vehicle.input.symbols()) - {s for s in ocp.input}
        free = [i for i, s in enumerate(vehicle.input.symbols()) if s not in held]
        #: where the OCP's inputs go in the command (an index array: a list would be
        #: converted at every step)
        self._free = np.array(free, dtype=np.intp)
        self._n_command = vehicle.n_u  # (a property that sums the layout's blocks)
        self._stage_dt = config.horizon / config.steps
        # one build, reported on the logger ccmpc.compile (ccmpc.ocp.progress): the
        # OCP's kernels, the solver's and this controller's own, all compiled here
        parts = ("generate", config.shooting, "controller")
        with kernel_build(ocp.name, ocp.statement_size, parts) as build:
            self.compiled = compile_ocp(ocp)
            self.solver = CGMRES(
                self.compiled,
                horizon=config.horizon,
                steps=config.steps,
                sampling_time=config.sampling_time,
                zeta=config.zeta,
                kmax=config.kmax,
                alpha=config.alpha,
                fd_epsilon=config.fd_epsilon,
                shooting=config.shooting,
                condense_bounds=config.condense_bounds,
                warm_start=config.warm_start,
                min_dummy=config.min_dummy,
                fraction_to_boundary=config.fraction_to_boundary,
                input_step_limit=config.input_step_limit,
                project_inputs=config.project_inputs,
                regularization=config.regularization,
                max_residual=config.max_residual,
                unconverged_residual=config.unconverged_residual or math.inf,
                unconverged_steps=config.unconverged_steps,
            )
            compile_calls(self._kernel_calls(), build)
            self._load_machine_code()

    def _kernel_calls(self) -> list[tuple[object, tuple]]:
        """This controller's own compiled kernels (the solver compiles its kernels
        itself), each with arguments of the types :meth:`command` passes."""
        calls: list[tuple[object, tuple]] = [
            (_chance_margins, (
                np.zeros(3), np.zeros((1, 3)), np.zeros((1, 4, 6)), np.zeros((4, 6)), 0.0, 0.0,
            )),
        ]  # fmt: skip
        if self.neighbourhood is not None and self._packer is not None:
            calls += self.neighbourhood.entry_point_calls()
            calls += self._packer.entry_point_calls(self.neighbourhood.assignment)
        return calls

    def _load_machine_code(self) -> None:
        """Run initialize, two refine iterations (the second with the recovery's
        kmax, which sizes the Krylov arrays for it) and an update on a placeholder
        problem, so that the first control step does the work of any later one.
        Every kernel is compiled before this (nothing here compiles); the solver's
        state is reset by the first :meth:`command`."""
        x = np.zeros(self.compiled.n_x)
        p = np.zeros(self.compiled.n_p)
        if self.layout.slotted:
            p = self.layout.pack_slots(
                0.0, x[:3], x[:3], np.zeros((4, 6)), [INACTIVE_SLOT] * self.layout.n_bodies
            )
        p[self.layout.slice("kappa")] = 1.0
        for k in range(self.layout.n_bodies):
            p[self.layout.slice(f"body{k}.position").start] = 10.0 + k  # bodies away
        with contextlib.suppress(SolverError):
            self.solver.initialize(0.0, x, p)
            self.solver.refine(0.0, x, p, iterations=1)
            self.solver.refine(0.0, x, p, iterations=1, kmax=self.config.recovery_kmax)
            self.solver.update(0.0, x, p)

    # ------------------------------------------------------------ the command
    def command(
        self,
        t: float,
        estimate: Estimate,
        reference: Reference,
        predictions: Sequence[BodyPrediction],
    ) -> tuple[np.ndarray, ControlInfo]:
        """The vehicle command at time t (s) and what happened (the Controller protocol).

        ``predictions``: the obstacles, then the other UAVs, in the OCP's body order.
        The info's ``decision_seconds`` covers the packing, the solver step and any
        recovery; the margins and the plan's end, computed after it for the logs, are
        not in it.
        """
        start = time.perf_counter()
        if self.fixed_covariances is not None:
            own, covariances = self.fixed_covariances
            estimate = Estimate(estimate.x, own)
            predictions = [
                dataclasses.replace(b, covariance_poly=c)
                for b, c in zip(predictions, covariances, strict=True)
            ]
        if self.neighbourhood is None or self._packer is None:
            stacked = None
            p = self.layout.pack(
                t,
                reference.position,
                reference.velocity,
                estimate.position_covariance_poly,
                predictions,
                self.kappa,
            )
        else:  # stacked once: the selection, the packing and the margins below share them
            stacked = _stacked(predictions)
            positions, velocities, stacked_covariances = stacked
            assignment = self.neighbourhood.assign(
                self.vehicle.position(estimate.x), self.vehicle.velocity(estimate.x),
                positions, velocities,
            )  # fmt: skip
            p = self._packer.pack(
                t,
                reference.position,
                reference.velocity,
                estimate.position_covariance_poly,
                positions,
                velocities,
                stacked_covariances,
                assignment,
                self.kappa,
            )
        self._predictions = predictions
        u = self.command_from_parameters(t, estimate.x, p)
        decided = time.perf_counter() - start
        self._x_hat = estimate.x
        margins: tuple[tuple[float, float], ...] = ()
        if stacked is None and type(predictions) is StackedPredictions:
            stacked = _stacked(predictions)  # for the margins: the loop's arrays as they are
        if self.chance_margin:
            # all bodies at once (a third of the time of the per-body loop, the same
            # values to 1e-15; the loop stays as the reference it is tested against)
            margins = self._margins_batch(estimate, predictions, stacked)
        info = ControlInfo(
            self.residual_norm,
            self.last_status,
            int(self.mode),
            margins,
            self._planned_last(t, p),
            decided,
        )
        return u, info

    def _planned_last(self, t: float, p: np.ndarray) -> np.ndarray:
        """The position (m) the solver's current plan reaches at the end of the
        horizon (NaN before the solver has a plan). The plan becomes :attr:`plan`
        (what the UAV shares) only when the UAV flies it: not after a brake, and not
        while recovering (it then flies its last good plan, not the solver's)."""
        self._plan_states = None
        try:
            states = self.solver.predicted_states(t, self._x_hat, p)
        except SolverError:
            return np.full(3, np.nan)
        if self.mode is ControlMode.NOMINAL:
            self._plan_states = (t, states)
        return np.array(self.vehicle.position(states[-1]))

    @property
    def plan(self) -> SharedPlan | None:
        """The plan of the last command (what the UAV shares with ``[communication]
        neighbours = "plan"``), None unless that command was a nominal C/GMRES step.
        Built when asked for: most runs never share a plan."""
        if self._plan_states is None:
            return None
        t, states = self._plan_states
        return SharedPlan(
            t,
            self.solver.horizon_at(t) / self.config.steps,
            self.vehicle.position(states).copy(),
            self.vehicle.velocity(states).copy(),
        )

    def _margins(
        self, estimate: Estimate, predictions: Sequence[BodyPrediction]
    ) -> tuple[tuple[float, float], ...]:
        """Per body, the chance margin kappa sqrt(2 n^T Sigma n) (m) at the first and
        the last stage, with n the unit vector from the body to the UAV now and Sigma
        the sum of both position covariances (world frame; for obstacles the OCP
        applies the same tightening in the space of the enlarged ellipsoid)."""
        p_i = self.vehicle.position(estimate.x)
        out = []
        for body in predictions:
            d = p_i - body.position
            nd = np.linalg.norm(d)
            if nd == 0:
                continue
            nrm = d / nd
            stages = []
            for tau in (0.0, self.config.horizon):
                S = poly_covariance(estimate.position_covariance_poly, tau) + poly_covariance(
                    body.covariance_poly, tau
                )
                stages.append(self.kappa * np.sqrt(2.0 * nrm @ S @ nrm))
            out.append((stages[0], stages[1]))
        return tuple(out)

    def _margins_batch(
        self,
        estimate: Estimate,
        predictions: Sequence[BodyPrediction],
        stacked: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    ) -> tuple[tuple[float, float], ...]:
        """:meth:`_margins` for every body at once (what :meth:`command` logs: for a
        slotted OCP every body, not only the slotted ones); ``stacked``: the bodies
        as :func:`_stacked` gives them, if the caller has them already."""
        if not predictions:
            return ()
        if stacked is None:
            positions = np.array([b.position for b in predictions], dtype=float)
            covariances = np.array([b.covariance_poly for b in predictions], dtype=float)
        else:
            positions, covariances = stacked[0], stacked[2].reshape(-1, 4, 6)
        margins = _chance_margins(
            kernel_array(self.vehicle.position(estimate.x)),
            kernel_array(positions),
            kernel_array(covariances),
            kernel_array(estimate.position_covariance_poly),
            float(self.kappa),
            float(self.config.horizon),
        )
        return tuple(map(tuple, margins.tolist()))

    def command_from_parameters(self, t: float, x_hat: np.ndarray, p: np.ndarray) -> np.ndarray:
        """The vehicle command at time t for the estimate x_hat and a packed parameter
        vector p (brake evasion then sees the bodies of the last :meth:`command`)."""
        if self._recovery_start is not None:
            return self._recover(t, x_hat, p)
        try:
            if self._needs_init:
                self.solver.initialize(t, x_hat, p)
                self._initial_refinement(t, x_hat, p)
                self._needs_init = False
            u = self._command_of(self.solver.update(t, x_hat, p))
            info = cast(StepInfo, self.solver.last_step)  # set by the update
            self._count(info)
            self._check_bounds(t, u)
            if info.status is SolverStatus.UNCONVERGED:
                raise SolverError(
                    f"||F|| = {info.residual:.3g} at t = {t:.4f} s, above "
                    f"{self.config.unconverged_residual:g} for {self.config.unconverged_steps} "
                    "steps: the continuation lost the solution"
                )
        except SolverError as exc:
            if exc.info is not None:
                self._count(exc.info)
            self.events.append((t, str(exc)))
            if self._good is None:
                return self._brake(t, x_hat, p, "no good plan to follow")
            self.recoveries += 1
            self._recovery_start = t
            self.solver.set_solution(self._shifted_good(t))
            return self._recover(t, x_hat, p)
        residual = info.residual
        if residual <= self._good_residual or self._good is None:
            self._good = (t, self.solver.solution)
            self._nominal_residuals.append(residual)
        self.mode = ControlMode.NOMINAL
        return self._clipped(u)

    def _initial_refinement(self, t: float, x_hat: np.ndarray, p: np.ndarray) -> None:
        """Newton iterations from the zero-horizon guess of :meth:`CGMRES.initialize`.

        That guess ignores where the bodies will be over the horizon, so its ||F||
        can start above ``max_residual`` (a chance margin that swallows the hover
        plan at the far stages): the divergence guard is for a solver that had
        converged, so it is lifted while these iterations run. The first C/GMRES
        step after them is guarded again, and refused if ||F|| is still too large.
        """
        iterations = self.config.init_newton_iterations
        if iterations <= 0:
            return
        guard = self.solver.max_residual
        self.solver.configure(max_residual=_UNGUARDED)
        try:
            self.solver.refine(t, x_hat, p, iterations=iterations)
        finally:
            self.solver.configure(max_residual=guard)

    def _check_bounds(self, t: float, u: np.ndarray) -> None:
        for value, (low, high) in zip(u.tolist(), self._slack_bounds, strict=True):
            if value < low or value > high:
                raise SolverError(
                    f"C/GMRES returned u = {np.round(u, 3)} at t = {t:.4f} s, outside the "
                    "input bounds by more than the dummy-input tolerance (diverging)"
                )

    def _count(self, info: StepInfo | None) -> None:
        if info is not None:
            self.status_counts[info.status.name] += 1

    def _good_plan(self) -> tuple[float, np.ndarray]:
        """(time, solution) of the last good step: set whenever a recovery runs."""
        return cast(tuple[float, np.ndarray], self._good)

    def _stages_since_good(self, t: float) -> int:
        return round((t - self._good_plan()[0]) / self._stage_dt)

    def _shifted_good(self, t: float) -> np.ndarray:
        """The last good solution shifted to time t (last stage repeated)."""
        z = self._good_plan()[1]
        k = min(max(self._stages_since_good(t), 0), z.shape[0] - 1)
        return np.concatenate([z[k:], np.repeat(z[-1:], k, axis=0)])

    def _recover(self, t: float, x_hat: np.ndarray, p: np.ndarray) -> np.ndarray:
        """One recovery step: damped Newton-GMRES from the shifted plan; fly that plan."""
        cfg = self.config
        k = self._stages_since_good(t)
        steps = round((t - cast(float, self._recovery_start)) / cfg.sampling_time)
        if steps >= cfg.recovery_max_steps or k >= cfg.steps - 1:
            self._recovery_start = None
            return self._brake(t, x_hat, p, f"no re-convergence within {steps} steps")
        # re-converged: ||F|| back near its usual level (median of the last nominal steps)
        usual = float(np.median(self._nominal_residuals)) if self._nominal_residuals else 0.0
        threshold = max(cfg.recovery_residual, cfg.recovery_factor * usual)
        try:
            residual = self.solver.refine(
                t,
                x_hat,
                p,
                iterations=cfg.recovery_iterations,
                tol=threshold,
                kmax=cfg.recovery_kmax,
                damping=cfg.recovery_damping,
            )
            self._count(self.solver.last_step)
            u = self._command_of(self.solver.inputs[0])
            converged = residual <= threshold
            if converged:
                self._check_bounds(t, u)
        except SolverError as exc:
            if exc.info is not None:
                self._count(exc.info)
            self.solver.set_solution(self._shifted_good(t))
            converged = False
        if converged:
            self.events.append((t, f"recovered after {steps} steps (||F|| = {residual:.3g})"))
            self._recovery_start = None
            self._good = (t, self.solver.solution)
            self.mode = ControlMode.NOMINAL
            return self._clipped(u)
        self.mode = ControlMode.RECOVERY
        plan = self._good_plan()[1]
        u_plan = plan[min(k, plan.shape[0] - 1), : self.compiled.n_u]
        return self._clipped(self._command_of(u_plan))

    def _clipped(self, u: np.ndarray) -> np.ndarray:
        """u clipped to the input bounds (np.clip's result, at a third of its cost)."""
        return np.minimum(np.maximum(u, self._lower), self._upper)

    def _command_of(self, u: np.ndarray) -> np.ndarray:
        """The vehicle command of the OCP's input vector (held inputs, such as the yaw
        with ``yaw_mode = "hold"``, are 0)."""
        command = np.zeros(self._n_command)
        command[self._free] = u
        return command

    def _brake(self, t: float, x_hat: np.ndarray, p: np.ndarray, why: str) -> np.ndarray:
        """Last resort: brake, pushing away from bodies predicted to come near."""
        self.fallbacks += 1
        self.events.append((t, f"brake: {why}"))
        self._needs_init = True
        self._good = None
        self.mode = ControlMode.BRAKE
        position, velocity = self.vehicle.position(x_hat), self.vehicle.velocity(x_hat)
        bodies = [(b.position, b.velocity, b.size + self.radius) for b in self._predictions]
        push = evasion_push(position, velocity, bodies)
        return self.vehicle.safe_command(velocity, push)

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
