"""The per-UAV OCP (cost eqs. 6-8 + barrier + penalty) and its run-time controller.

Each UAV solves its own OCP (decentralised). Its run-time parameters are, in
this order (see :class:`ParamLayout`):

``t_now`` (s); the target ``p_ref`` (m) and its velocity ``v_ref`` (m/s) at
t_now, extrapolated linearly over the horizon; the cubic coefficients of the
UAV's own position covariance over the horizon (4 x 6); ``kappa`` =
erfinv(1 - 2 delta) (a parameter, so that a sweep over delta reuses one
compiled problem); and for every
obstacle and every other UAV: its estimated position (m) and velocity (m/s)
at t_now (predicted at constant velocity) and the cubic of its position
covariance (4 x 6). Inside the OCP the stage time is the OCP's time symbol t,
so ``tau = t - t_now`` and a body's predicted position is ``c + v tau``.

The collision terms are written symbolically and differentiated by SymPy:

* CCMPC (eqs. 9-10): g = ||p~|| - b - erfinv(1 - 2 delta) sqrt(2 a^T Sigma~ a)
  with a = p~/||p~|| evaluated at the predicted positions inside the
  optimisation (not frozen before it);
* deterministic (eq. 17, same structure): g = ||d|| - d_safe between UAVs, and
  for obstacles g = ||Omega_det (p - p_o)|| - 1 with the obstacle's axes
  enlarged by d_safe, so the constraint never admits overlap with the true
  extent;
* both: the relaxed barrier l2 sum B(g) and the smooth penalty l1 sum P(g^P).

If a C/GMRES step is refused (see :class:`ccmpc.ocp.status.SolverStatus`) or
returns an input more than 5 % of the input range outside the bounds,
:class:`UAVController` does not brake: it keeps flying the last good plan,
shifted to the current time, while damped Newton-GMRES iterations with a larger
kmax re-converge the solver from that shifted plan (a *recovery*). Only when
the shifted plan runs out (``recovery_max_steps``) without re-convergence does
it brake (the last resort, counted as a *fallback*), and its brake pushes away
from any body predicted to come near instead of steering into it. Inputs within
the slack are clipped to the bounds (the actuator's limits).
"""

from __future__ import annotations

import contextlib
import enum
import functools
import math
from collections import Counter, deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import sympy as sp

from ccmpc.avoidance.barrier import penalty, raw_inverse_square, relaxed_inverse_square
from ccmpc.avoidance.config import ControllerConfig
from ccmpc.errors import ProblemDefinitionError, SolverError
from ccmpc.ocp import CGMRES, OCP, compile_ocp
from ccmpc.ocp.cgmres import StepInfo
from ccmpc.uav.model import UAVParameters, uav_dynamics
from ccmpc.world.obstacles import Ellipsoid

__all__ = [
    "ControlMode",
    "ParamLayout",
    "UAVController",
    "brake_command",
    "build_uav_ocp",
    "evasion_push",
]

_BODY = 3 + 3 + 24  # position, velocity, covariance cubic
#: fraction of an input's range by which C/GMRES may overshoot a bound (the dummy-input
#: bound holds only up to the residual) before the step counts as a solver failure
INPUT_BOUND_SLACK = 0.05
#: added under the square root of the chance margin so that a zero covariance (a body
#: known exactly) keeps the term differentiable; 1e-12 m^2 changes no margin visibly
_SQRT_FLOOR = sp.Float(1e-12)


@dataclass(frozen=True)
class ParamLayout:
    """Offsets of the blocks in a UAV OCP's parameter vector."""

    n_obstacles: int
    n_neighbours: int

    t_now = 0
    p_ref = slice(1, 4)
    v_ref = slice(4, 7)
    own_cov = slice(7, 31)
    kappa = 31

    def body(self, k: int) -> int:
        """Start of body k (obstacles first, then neighbours)."""
        return 32 + _BODY * k

    @property
    def size(self) -> int:
        return 32 + _BODY * (self.n_obstacles + self.n_neighbours)

    def pack(
        self,
        t_now: float,
        p_ref: np.ndarray,
        v_ref: np.ndarray,
        own_cov: np.ndarray,
        bodies: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]],
        kappa: float = 0.0,
        out: np.ndarray | None = None,
    ) -> np.ndarray:
        """Fill the parameter vector; ``bodies`` are (position, velocity, cov cubic);
        ``kappa`` = erfinv(1 - 2 delta) (unused by the deterministic method)."""
        p = np.empty(self.size) if out is None else out
        p[0] = t_now
        p[self.kappa] = kappa
        p[self.p_ref] = p_ref
        p[self.v_ref] = v_ref
        p[self.own_cov] = np.asarray(own_cov).reshape(-1)
        for k, (c, v, cov) in enumerate(bodies):
            s = self.body(k)
            p[s : s + 3] = c
            p[s + 3 : s + 6] = v
            p[s + 6 : s + _BODY] = np.asarray(cov).reshape(-1)
        return p


def _sym_cov(coeffs: Sequence[sp.Symbol], tau: sp.Expr) -> sp.Matrix:
    c = [
        coeffs[j] + tau * (coeffs[6 + j] + tau * (coeffs[12 + j] + tau * coeffs[18 + j]))
        for j in range(6)
    ]
    xx, yy, zz, xy, xz, yz = c
    return sp.Matrix([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def _norm(v: sp.Matrix) -> sp.Expr:
    return sp.sqrt((v.T * v)[0])


def build_uav_ocp(
    radius: float,
    neighbour_radii: Sequence[float],
    obstacles: Sequence[Ellipsoid],
    config: ControllerConfig,
    params: UAVParameters = UAVParameters(),
) -> tuple[OCP, ParamLayout]:
    """The OCP of one UAV among ``len(neighbour_radii)`` others and the obstacles.

    Only the obstacles' shapes (axes, orientation) enter the OCP; their motion is
    a run-time parameter. Results are memoised per process, since building the
    symbolic problem takes seconds and every run of a sweep needs the same ones.
    """
    shapes = tuple((tuple(map(float, o.axes)), tuple(map(float, o.euler))) for o in obstacles)
    return _build_cached(float(radius), tuple(map(float, neighbour_radii)), shapes, config, params)


@functools.lru_cache(maxsize=32)
def _build_cached(
    radius: float,
    neighbour_radii: tuple[float, ...],
    shapes: tuple[tuple[tuple[float, ...], tuple[float, ...]], ...],
    config: ControllerConfig,
    params: UAVParameters,
) -> tuple[OCP, ParamLayout]:
    obstacles = [Ellipsoid(np.zeros(3), np.zeros(3), axes, euler) for axes, euler in shapes]
    x = sp.symbols("ax ay az vx vy vz px py pz sx sy")
    u_model = sp.symbols("phi_c theta_c psi_c w_c")
    dynamics = uav_dynamics(x, u_model, params)
    bounds = params.input_bounds()
    if config.yaw_mode == "hold":
        # psi_c only rotates the commanded acceleration: held at 0 it is no spare
        # actuator, and no dummy input sits next to its singular point
        dynamics = dynamics.subs(u_model[2], 0)
        u = (u_model[0], u_model[1], sp.Symbol("_unused_yaw"), u_model[3])
        inputs = (u_model[0], u_model[1], u_model[3])
        bounds = [bounds[0], bounds[1], bounds[3]]
    elif config.yaw_mode == "bounded":
        u = inputs = u_model
    else:
        raise ProblemDefinitionError(
            f"yaw_mode must be 'hold' or 'bounded', got {config.yaw_mode!r}"
        )
    t = sp.Symbol("t")
    layout = ParamLayout(len(obstacles), len(neighbour_radii))
    P = sp.symbols(f"q0:{layout.size}")
    tau = t - P[0]
    p = sp.Matrix(x[6:9])
    v = sp.Matrix(x[3:6])
    a = sp.Matrix(x[0:3])
    p_ref = sp.Matrix(P[1:4]) + sp.Matrix(P[4:7]) * tau
    v_ref = sp.Matrix(P[4:7]) if config.track_frame_velocity else sp.zeros(3, 1)
    own_cov = _sym_cov(P[7:31], tau)
    kappa = P[layout.kappa]
    ccmpc = config.method == "ccmpc"
    if config.barrier_form not in ("relaxed", "raw"):
        raise ProblemDefinitionError(
            f"barrier_form must be 'relaxed' or 'raw', got {config.barrier_form!r}"
        )

    def barrier_of(g: sp.Expr) -> sp.Expr:
        if config.barrier_form == "raw":
            return raw_inverse_square(g)
        return relaxed_inverse_square(g, config.barrier_g_min)

    barrier = sp.Integer(0)
    pen = sp.Integer(0)
    for k, obs in enumerate(obstacles):
        s = layout.body(k)
        p_o = sp.Matrix(P[s : s + 3]) + sp.Matrix(P[s + 3 : s + 6]) * tau
        d = p - p_o
        R = sp.Matrix(obs.rotation)
        if ccmpc:
            omega = sp.diag(*[1 / sp.Float(ax + radius) for ax in obs.axes]) * R
            pt = omega * d
            n = _norm(pt)
            cov = omega * (own_cov + _sym_cov(P[s + 6 : s + _BODY], tau)) * omega.T
            g = n - 1 - kappa * sp.sqrt(2 * (pt.T * cov * pt)[0] + _SQRT_FLOOR) / n
        else:
            omega = sp.diag(*[1 / sp.Float(ax + config.d_safe) for ax in obs.axes]) * R
            g = _norm(omega * d) - 1
        barrier += barrier_of(g)
        margins = config.obstacle_safety_margin
        omega_safe = (
            R.T
            * sp.diag(
                *[
                    1 / sp.Float(radius + ax + m) ** 2
                    for ax, m in zip(obs.axes, margins, strict=True)
                ]
            )
            * R
        )
        pen += penalty(1 - (d.T * omega_safe * d)[0], config.penalty_form, config.penalty_sharpness)
    for j, r_j in enumerate(neighbour_radii):
        s = layout.body(len(obstacles) + j)
        p_j = sp.Matrix(P[s : s + 3]) + sp.Matrix(P[s + 3 : s + 6]) * tau
        d = p - p_j
        n = _norm(d)
        if ccmpc:
            cov = own_cov + _sym_cov(P[s + 6 : s + _BODY], tau)
            g = (
                n
                - sp.Float(radius + r_j)
                - kappa * sp.sqrt(2 * (d.T * cov * d)[0] + _SQRT_FLOOR) / n
            )
        else:
            g = n - sp.Float(config.d_safe)
        barrier += barrier_of(g)
        omega_safe = sp.diag(
            *[1 / sp.Float(radius + r_j + m) ** 2 for m in config.uav_safety_margin]
        )
        pen += penalty(1 - (d.T * omega_safe * d)[0], config.penalty_form, config.penalty_sharpness)

    e_p = p - p_ref
    e_v = v - v_ref
    tracking = config.q_position * (e_p.T * e_p)[0] + config.q_velocity * (e_v.T * e_v)[0]
    tracking += config.q_acceleration * (a.T * a)[0]
    effort = config.r_tilt * (u[0] ** 2 + u[1] ** 2) + config.r_vertical * u[3] ** 2
    if config.yaw_mode == "bounded":
        effort += config.r_yaw * u[2] ** 2
    stage = tracking + effort + config.penalty_weight * pen + config.barrier_weight * barrier
    terminal = config.s_position * (e_p.T * e_p)[0] + config.s_velocity * (e_v.T * e_v)[0]
    ocp = OCP(
        state=x,
        input=inputs,
        params=P,
        dynamics=dynamics,
        stage_cost=stage,
        terminal_cost=terminal,
        time=t,
        input_bounds=bounds,
        bound_method=config.bound_method,
        dummy_weight=config.dummy_weight,
        name=f"formation_{config.method}",
    )
    return ocp, layout


#: gain of the brake's push away from nearby bodies (1/s^2 per m of intrusion)
_EVADE_GAIN = 4.0
#: a body whose surface is predicted within this distance (m) over the next
#: second pushes the braking UAV away
_EVADE_DISTANCE = 1.0


class ControlMode(enum.IntEnum):
    """What produced a UAV's command at one step (logged as ``control_mode``)."""

    NOMINAL = 0  # a C/GMRES step that was taken
    RECOVERY = 1  # the shifted last good plan while the solver re-converges
    BRAKE = 2  # the safe brake (last resort)


def brake_command(
    v: np.ndarray, params: UAVParameters, push: np.ndarray | None = None
) -> np.ndarray:
    """Safe command: tilt for the acceleration a = -v (1/s) + push (m/s^2), zero yaw,
    climb rate -v_z + push_z (m/s) (push: away from nearby bodies, default none)."""
    g = params.gravity
    tilt = params.max_tilt
    a = -np.asarray(v, dtype=float)
    if push is not None:
        a = a + push
    phi = np.clip(np.arctan(-a[1] / g) / params.roll_gain, -tilt, tilt)
    theta = np.clip(np.arctan(a[0] / g) / params.pitch_gain, -tilt, tilt)
    w = np.clip(a[2], -params.max_vertical_speed, params.max_vertical_speed)
    return np.array([phi, theta, 0.0, w])


def evasion_push(
    position: np.ndarray,
    velocity: np.ndarray,
    bodies: Sequence[tuple[np.ndarray, np.ndarray, float]],
    horizon: float = 1.0,
) -> np.ndarray:
    """Acceleration (m/s^2) pushing away from bodies predicted to come near.

    ``bodies`` are (position m, velocity m/s, size m: the body's largest semi-axis
    or radius plus the UAV's radius). Each body is predicted at constant velocity,
    as is the braking UAV (decelerating), over ``horizon`` s; where the smallest
    predicted surface distance is under ``_EVADE_DISTANCE`` the push grows
    linearly with the intrusion, along the direction from the body's present
    position to the UAV (the closest-approach direction is undefined for a
    head-on approach).
    """
    push = np.zeros(3)
    taus = np.linspace(0.0, horizon, 11)
    for c, vb, size in bodies:
        now = position - c
        rel = now[None, :] + taus[:, None] * (0.5 * velocity - vb)[None, :]
        gap = float(np.min(np.linalg.norm(rel, axis=1))) - size
        distance = float(np.linalg.norm(now))
        if gap < _EVADE_DISTANCE and distance > 0.0:
            push += _EVADE_GAIN * (_EVADE_DISTANCE - gap) * now / distance
    return push


class UAVController:
    """One UAV's C/GMRES controller with recovery and a last-resort brake.

    Args:
        ocp, layout, config, params: the UAV's OCP, its parameter layout, the
            controller settings and the vehicle parameters.
        body_sizes: per body of the layout (obstacles first, then neighbours),
            its size for the brake's evasion (m: largest semi-axis or radius plus
            this UAV's radius); default 0.5 m each.

    Attributes:
        fallbacks: number of brakes (the last resort).
        recoveries: number of recovery episodes (entered after a refused step).
        status_counts: SolverStatus name -> number of steps with that status.
        events: (time, message) of each refused step, recovery end and brake.
        mode: the :class:`ControlMode` of the last command.
    """

    def __init__(
        self,
        ocp: OCP,
        layout: ParamLayout,
        config: ControllerConfig,
        params: UAVParameters = UAVParameters(),
        body_sizes: Sequence[float] | None = None,
    ):
        self.layout = layout
        self.config = config
        self.params = params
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
            max_residual=config.max_residual,
        )
        n_bodies = layout.n_obstacles + layout.n_neighbours
        self.body_sizes = [0.5] * n_bodies if body_sizes is None else [float(b) for b in body_sizes]
        self.fallbacks = 0
        self.recoveries = 0
        self.status_counts: Counter[str] = Counter()
        self.events: list[tuple[float, str]] = []
        self.mode = ControlMode.NOMINAL
        self._needs_init = True
        self._good: tuple[float, np.ndarray] | None = None  # (time, solution) of the last good step
        self._nominal_residuals: deque[float] = deque(maxlen=50)  # ||F|| of nominal steps
        self._recovery_start: float | None = None
        bounds = np.array(params.input_bounds())
        self._lower, self._upper = bounds[:, 0], bounds[:, 1]
        self._stage_dt = config.horizon / config.steps
        self._load_machine_code()

    def _load_machine_code(self) -> None:
        """Call the kernels once so that loading numba's cached code (or compiling
        it) is not counted as the first step's solve time."""
        x = np.zeros(self.compiled.n_x)
        p = np.zeros(self.compiled.n_p)
        p[self.layout.kappa] = 1.0
        for k in range(self.layout.n_obstacles + self.layout.n_neighbours):
            p[self.layout.body(k)] = 10.0 + k  # bodies away from the UAV
        with contextlib.suppress(SolverError):
            self.solver.initialize(0.0, x, p)
            self.solver.refine(0.0, x, p, iterations=1)
            self.solver.refine(0.0, x, p, iterations=1, kmax=self.config.recovery_kmax)
            self.solver.update(0.0, x, p)

    # ------------------------------------------------------------ the command
    def command(self, t: float, x_hat: np.ndarray, p: np.ndarray) -> np.ndarray:
        """Input to apply at time t for the estimate x_hat and parameter vector p."""
        if self._recovery_start is not None:
            return self._recover(t, x_hat, p)
        try:
            if self._needs_init:
                self.solver.initialize(t, x_hat, p)
                if self.config.init_newton_iterations > 0:
                    self.solver.refine(t, x_hat, p, iterations=self.config.init_newton_iterations)
                self._needs_init = False
            u = self._command_of(self.solver.update(t, x_hat, p))
            self._count(self.solver.last_step)
            self._check_bounds(t, u)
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
        self._good = (t, self.solver.solution)
        self._nominal_residuals.append(self.solver.last_step.residual)
        self.mode = ControlMode.NOMINAL
        return np.clip(u, self._lower, self._upper)

    def _check_bounds(self, t: float, u: np.ndarray) -> None:
        span = self._upper - self._lower
        if np.any(u < self._lower - INPUT_BOUND_SLACK * span) or np.any(
            u > self._upper + INPUT_BOUND_SLACK * span
        ):
            raise SolverError(
                f"C/GMRES returned u = {np.round(u, 3)} at t = {t:.4f} s, outside the "
                "input bounds by more than the dummy-input tolerance (diverging)"
            )

    def _count(self, info: StepInfo | None) -> None:
        if info is not None:
            self.status_counts[info.status.name] += 1

    def _stages_since_good(self, t: float) -> int:
        return round((t - self._good[0]) / self._stage_dt)

    def _shifted_good(self, t: float) -> np.ndarray:
        """The last good solution shifted to time t (last stage repeated)."""
        z = self._good[1]
        k = min(max(self._stages_since_good(t), 0), z.shape[0] - 1)
        return np.concatenate([z[k:], np.repeat(z[-1:], k, axis=0)])

    def _recover(self, t: float, x_hat: np.ndarray, p: np.ndarray) -> np.ndarray:
        """One recovery step: damped Newton-GMRES from the shifted plan; fly that plan."""
        cfg = self.config
        k = self._stages_since_good(t)
        steps = round((t - self._recovery_start) / cfg.sampling_time)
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
            return np.clip(u, self._lower, self._upper)
        self.mode = ControlMode.RECOVERY
        u_plan = self._good[1][min(k, self._good[1].shape[0] - 1), : self.compiled.n_u]
        return np.clip(self._command_of(u_plan), self._lower, self._upper)

    def _command_of(self, u: np.ndarray) -> np.ndarray:
        """The vehicle command [phi_c, theta_c, psi_c, w_c] of the OCP's input vector
        (with ``yaw_mode = "hold"`` the OCP has no yaw input: psi_c = 0)."""
        if self.compiled.n_u == 3:
            return np.array([u[0], u[1], 0.0, u[2]])
        return np.asarray(u, dtype=float)

    def _brake(self, t: float, x_hat: np.ndarray, p: np.ndarray, why: str) -> np.ndarray:
        """Last resort: brake, pushing away from bodies predicted to come near."""
        self.fallbacks += 1
        self.events.append((t, f"brake: {why}"))
        self._needs_init = True
        self._good = None
        self.mode = ControlMode.BRAKE
        position, velocity = x_hat[6:9], x_hat[3:6]
        bodies = []
        for k, size in enumerate(self.body_sizes):
            s = self.layout.body(k)
            bodies.append((p[s : s + 3], p[s + 3 : s + 6], size))
        push = evasion_push(position, velocity, bodies)
        return brake_command(velocity, self.params, push)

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
