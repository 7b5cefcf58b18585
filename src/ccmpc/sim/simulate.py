"""Closed-loop multi-UAV simulation: plant, noise, sensors, estimators, controllers.

Per control period Ts (DESIGN 2, 4):

1. sensors: each UAV measures [p, s_x, s_y, v_z] (s is the lagged horizontal
   sensor velocity) with noise; each obstacle's position is measured with noise;
2. estimators: the UAV Kalman filters and the obstacle constant-velocity
   filters correct with the measurements;
3. prediction: every UAV's own position covariance over the horizon, the
   obstacles' and the other UAVs' constant-velocity predictions (means and
   covariance cubics) are formed once, before the solves;
4. control: each UAV's C/GMRES update (or the fallback) gives its input;
5. plant: each UAV's true state is integrated by RK4 with ``plant_substeps``
   steps per period, the input held, then process noise is added to the
   acceleration states; obstacles move at constant velocity;
6. the filters predict with the applied inputs.

Every random draw comes from a generator seeded by the run's seed, in a fixed
order and of a fixed size whatever the method does, so that the same seed gives
identical results bit for bit and both methods of ``compare`` see identical
noise sequences.
"""

from __future__ import annotations

import dataclasses
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import sympy as sp

from ccmpc.avoidance.config import ControllerConfig
from ccmpc.avoidance.controller import UAVController, build_uav_ocp
from ccmpc.avoidance.registry import method_names
from ccmpc.errors import ScenarioError
from ccmpc.plants import ModelPlant
from ccmpc.scenarios.schema import Scenario
from ccmpc.uav.estimator import (
    ObstacleFilter,
    UAVFilter,
    cv_position_covariance_poly,
    poly_covariance,
)
from ccmpc.uav.model import UAVParameters, uav_dynamics
from ccmpc.world.formation import FormationPath, UAVTarget, target
from ccmpc.world.obstacles import Ellipsoid

__all__ = ["RunResult", "simulate"]


@dataclass
class RunResult:
    """Time histories of one run (shapes as in trajectory.npz) and run facts."""

    scenario: Scenario
    method: str
    seed: int
    t: np.ndarray  # (K,)
    p: np.ndarray  # (K, n, 3) true positions
    p_hat: np.ndarray  # (K, n, 3) estimates
    target: np.ndarray  # (K, n, 3)
    u: np.ndarray  # (K, n, 4)
    uav_radius: np.ndarray  # (n,)
    obstacle_p: np.ndarray  # (K, n_o, 3)
    obstacle_axes: np.ndarray  # (n_o, 3)
    obstacle_rotation: np.ndarray  # (n_o, 3, 3) world -> body
    solve_time: np.ndarray  # (K, n) s
    residual: np.ndarray  # (K, n)
    fallbacks: int = 0  # brakes (the last resort)
    fallback_events: list = field(default_factory=list)
    recoveries: int = 0  # recovery episodes after refused solver steps
    status_counts: dict = field(default_factory=dict)  # SolverStatus name -> steps
    solver_status: np.ndarray | None = None  # (K, n) int8 SolverStatus code of each step
    control_mode: np.ndarray | None = None  # (K, n) int8 ControlMode of each command
    chance_margin_first: float = 0.0  # m, mean over steps, UAVs and partners
    chance_margin_last: float = 0.0

    def arrays(self) -> dict[str, np.ndarray]:
        """The trajectory.npz contents (DESIGN 4), plus ``solver_status`` (K, n) (the
        :class:`~ccmpc.ocp.status.SolverStatus` code of each UAV's step, -1 before
        any) and ``control_mode`` (K, n) (0 nominal, 1 recovery, 2 brake)."""
        arrays = {
            "t": self.t,
            "p": self.p,
            "p_hat": self.p_hat,
            "target": self.target,
            "u": self.u,
            "uav_radius": self.uav_radius,
            "obstacle_p": self.obstacle_p,
            "obstacle_axes": self.obstacle_axes,
            "obstacle_rotation": self.obstacle_rotation,
            "solve_time": self.solve_time,
            "residual": self.residual,
        }
        if self.solver_status is not None:
            arrays["solver_status"] = self.solver_status
        if self.control_mode is not None:
            arrays["control_mode"] = self.control_mode
        return arrays


def _state_matrix(params: UAVParameters) -> np.ndarray:
    x = sp.symbols("x0:11")
    u = sp.symbols("u0:4")
    f = uav_dynamics(x, u, params)
    J = f.jacobian(x)
    if any(s in J.free_symbols for s in u):  # pragma: no cover - model property
        raise ScenarioError("the UAV model is not linear in the state")
    return np.array(J.tolist(), dtype=float)


def simulate(
    scenario: Scenario,
    *,
    method: str | None = None,
    seed: int | None = None,
    duration: float | None = None,
    progress: Callable[[float], None] | None = None,
    uav_params: UAVParameters = UAVParameters(),
    record_timing: bool = True,
) -> RunResult:
    """Run one closed-loop simulation of ``scenario``.

    Args:
        method: "ccmpc" or "deterministic" (default: the scenario's).
        seed: noise seed (default: the scenario's).
        duration: simulated time (s) (default: the scenario's).
        progress: called with the fraction done (0..1) every control step.
        record_timing: log the wall-clock solve time per UAV-step. It is the only
            output that differs between two runs with the same seed; with False it
            is written as zeros, and the run's files are identical byte for byte.
    """
    cfg = scenario.controller
    if method is not None:
        cfg = _with_method(cfg, method)
    seed = scenario.seed if seed is None else int(seed)
    duration = scenario.duration if duration is None else float(duration)
    if duration <= 0:
        raise ScenarioError(f"duration must be > 0, got {duration}")
    ts = cfg.sampling_time
    n_steps = round(duration / ts)
    n = len(scenario.uavs)
    f = scenario.formation
    path = FormationPath(f.start, f.goal, f.speed, f.ramp_time, f.endless)
    targets = [
        UAVTarget(u.offset, u.target_offset, f.change_start, f.change_duration)
        for u in scenario.uavs
    ]
    obstacles = [Ellipsoid(o.center, o.velocity, o.axes, o.euler) for o in scenario.obstacles]
    n_o = len(obstacles)
    radii = np.array([u.radius for u in scenario.uavs])
    noise = scenario.noise

    # controllers (UAVs with the same radii share generated code)
    controllers = []
    for i in range(n):
        others = [radii[j] for j in range(n) if j != i]
        ocp, layout = build_uav_ocp(radii[i], others, obstacles, cfg, uav_params)
        sizes = [float(np.max(o.axes)) + radii[i] for o in obstacles]
        sizes += [r + radii[i] for r in others]
        controllers.append(UAVController(ocp, layout, cfg, uav_params, body_sizes=sizes))
    plant = ModelPlant(uav_params)
    forcing = plant.forcing
    plant_step = plant.step

    A = _state_matrix(uav_params)
    q_acc = noise.process_acceleration_std**2
    Q = np.diag([q_acc] * 3 + [1e-10] * 8)
    streams = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(4)]
    rng_init, rng_process, rng_sensor, rng_obstacle = streams

    x_true = np.zeros((n, 11))
    frame0, _ = path.frame(0.0)
    for i, tg in enumerate(targets):
        x_true[i, 6:9] = frame0 + np.asarray(tg.offset)  # start at the initial offset
    # the UAVs start at rest: acceleration and velocity are known to about 1 cm/s
    P0 = np.diag([1e-4] * 3 + [1e-4] * 3 + [noise.position_std**2] * 3 + [1e-4] * 2)
    filters = []
    init_noise = rng_init.normal(size=(n, 11)) * np.sqrt(np.diag(P0))
    sensor_std = np.array([noise.position_std] * 3 + [noise.velocity_std] * 3)
    for i in range(n):
        filters.append(UAVFilter(A, forcing, ts, Q, sensor_std, x_true[i] + init_noise[i], P0))
    obs_first = rng_obstacle.normal(size=(n_o, 3)) * noise.obstacle_position_std
    obs_filters = []
    for k, o in enumerate(obstacles):
        P = np.diag([noise.obstacle_position_std**2] * 3 + [1.0] * 3)
        obs_filters.append(
            ObstacleFilter(
                np.concatenate([o.center + obs_first[k], np.zeros(3)]),
                P,
                noise.obstacle_acceleration_std,
                noise.obstacle_position_std,
            )
        )

    K = n_steps + 1
    log_t = ts * np.arange(K)
    log_p = np.empty((K, n, 3))
    log_phat = np.empty((K, n, 3))
    log_target = np.empty((K, n, 3))
    log_u = np.zeros((K, n, 4))
    log_obs = np.empty((K, n_o, 3))
    log_solve = np.zeros((K, n))
    log_res = np.zeros((K, n))
    log_status = np.zeros((K, n), dtype=np.int8)
    log_mode = np.zeros((K, n), dtype=np.int8)
    kappa = cfg.erfinv_term
    ccmpc = cfg.method == "ccmpc"
    margin_sum = np.zeros(2)
    margin_count = 0
    substeps = scenario.simulation.plant_substeps
    h = ts / substeps
    T = cfg.horizon

    for k in range(K):
        t = log_t[k]
        # 1-2. sensors and estimators (fixed-size draws every step)
        y_noise = rng_sensor.normal(size=(n, 6)) * sensor_std
        o_noise = rng_obstacle.normal(size=(n_o, 3)) * noise.obstacle_position_std
        w_noise = rng_process.normal(size=(n, 11)) * np.sqrt(np.diag(Q))
        for i in range(n):
            xt = x_true[i]
            y = np.array([xt[6], xt[7], xt[8], xt[9], xt[10], xt[5]]) + y_noise[i]
            filters[i].correct(y)
        obs_true = np.array([o.position(t) for o in obstacles]).reshape(n_o, 3)
        for j, of in enumerate(obs_filters):
            if k > 0:
                of.predict(ts)
            of.correct(obs_true[j] + o_noise[j])
        # 3. predictions over the horizon
        own_cov = [fl.horizon_covariance_poly(T, cfg.steps) for fl in filters]
        obs_bodies = [
            (of.x[:3].copy(), of.x[3:].copy(), of.horizon_covariance_poly()) for of in obs_filters
        ]
        nbr_bodies = []
        for fl in filters:
            Pv = np.empty((6, 6))
            idx = [6, 7, 8, 3, 4, 5]
            Pv[:, :] = fl.P[np.ix_(idx, idx)]
            nbr_bodies.append(
                (
                    fl.x[6:9].copy(),
                    fl.x[3:6].copy(),
                    cv_position_covariance_poly(Pv, cfg.neighbour_acceleration_std),
                )
            )
        # 4. control
        for i in range(n):
            p_ref, v_ref = target(path, targets[i], t)
            bodies = obs_bodies + [nbr_bodies[j] for j in range(n) if j != i]
            ctl = controllers[i]
            params = ctl.layout.pack(t, p_ref, v_ref, own_cov[i], bodies, kappa)
            start = time.perf_counter()
            u = ctl.command(t, filters[i].x, params)
            if record_timing:
                log_solve[k, i] = time.perf_counter() - start
            log_res[k, i] = ctl.residual_norm
            log_status[k, i] = ctl.last_status
            log_mode[k, i] = ctl.mode
            log_u[k, i] = u
            log_target[k, i] = p_ref
            if ccmpc:
                p_i = filters[i].x[6:9]
                for c, _, cov in bodies:
                    d = p_i - c
                    nd = np.linalg.norm(d)
                    if nd == 0:
                        continue
                    nrm = d / nd
                    for stage, tau in enumerate((0.0, T)):
                        S = poly_covariance(own_cov[i], tau) + poly_covariance(cov, tau)
                        margin_sum[stage] += kappa * np.sqrt(2.0 * nrm @ S @ nrm)
                    margin_count += 1
        log_p[k] = x_true[:, 6:9]
        log_phat[k] = np.array([fl.x[6:9] for fl in filters])
        log_obs[k] = obs_true
        if k == K - 1:
            break
        # 5. plant
        for i in range(n):
            x = x_true[i]
            for _ in range(substeps):
                x = plant_step(x, log_u[k, i], h)
            x_true[i] = x + w_noise[i]
        # 6. filter prediction
        for i in range(n):
            filters[i].predict(log_u[k, i])
        if progress is not None:
            progress((k + 1) / (K - 1))

    margins = margin_sum / margin_count if margin_count else np.zeros(2)
    events = [(i + 1, t_e, msg) for i, c in enumerate(controllers) for t_e, msg in c.events]
    return RunResult(
        scenario=scenario,
        method=cfg.method,
        seed=seed,
        t=log_t,
        p=log_p,
        p_hat=log_phat,
        target=log_target,
        u=log_u,
        uav_radius=radii,
        obstacle_p=log_obs,
        obstacle_axes=np.array([o.axes for o in obstacles]).reshape(n_o, 3),
        obstacle_rotation=np.array([o.rotation for o in obstacles]).reshape(n_o, 3, 3),
        solve_time=log_solve,
        residual=log_res,
        fallbacks=sum(c.fallbacks for c in controllers),
        fallback_events=events,
        recoveries=sum(c.recoveries for c in controllers),
        status_counts=dict(sum((c.status_counts for c in controllers), Counter())),
        solver_status=log_status,
        control_mode=log_mode,
        chance_margin_first=float(margins[0]),
        chance_margin_last=float(margins[1]),
    )


def _with_method(cfg: ControllerConfig, method: str) -> ControllerConfig:
    if method not in method_names():
        raise ScenarioError(f"unknown method {method!r}; choose one of {', '.join(method_names())}")
    return dataclasses.replace(cfg, method=method)
