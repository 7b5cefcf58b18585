"""One closed-loop run of a scenario: assemble the components, run the loop, collect.

See :mod:`ccmpc.sim.loop` for what happens each control period and
:mod:`ccmpc.sim.assembly` for how the scenario becomes components and random
streams.
"""

from __future__ import annotations

import dataclasses
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ccmpc.analysis.encounters import has_contact, record_clearance
from ccmpc.avoidance.config import ControllerConfig
from ccmpc.avoidance.registry import get_method
from ccmpc.errors import ConfigError, ScenarioError
from ccmpc.scenarios.sections import Scenario
from ccmpc.sim.assembly import assemble
from ccmpc.sim.command_pool import checked_threads
from ccmpc.sim.components import RunStatus
from ccmpc.sim.log import RunLog
from ccmpc.sim.loop import run_loop
from ccmpc.sim.records import EncounterRecorder, slot_assignments

__all__ = ["RunResult", "RunStatus", "simulate", "with_plant"]


@dataclass
class RunResult:
    """Time histories of one run (shapes as in trajectory.npz) and run facts.

    Examples:
        >>> import ccmpc
        >>> scenario = ccmpc.builtin_scenario("paper-dynamic-obstacles")
        >>> result = ccmpc.simulate(scenario, seed=1, duration=0.5)
        >>> float(result.t[-1]), result.fallbacks
        (0.5, 0)
        >>> sorted(result.arrays())[:4]
        ['command_time', 'control_mode', 'obstacle_axes', 'obstacle_p']
    """

    scenario: Scenario
    method: str
    seed: int
    t: np.ndarray  # (K,)
    p: np.ndarray  # (K, n, 3) true positions
    p_hat: np.ndarray  # (K, n, 3) estimates
    target: np.ndarray  # (K, n, 3)
    u: np.ndarray  # (K, n, n_u) commands (n_u = 4 for the paper's multirotor)
    uav_radius: np.ndarray  # (n,)
    obstacle_p: np.ndarray  # (K, n_o, 3)
    obstacle_axes: np.ndarray  # (n_o, 3)
    obstacle_rotation: np.ndarray  # (n_o, 3, 3) world -> body
    solve_time: np.ndarray  # (K, n) s, the controller's decision (ControlInfo.decision_seconds)
    residual: np.ndarray  # (K, n)
    fallbacks: int = 0  # brakes (the last resort)
    fallback_events: list = field(default_factory=list)
    recoveries: int = 0  # recovery episodes after refused solver steps
    status_counts: dict = field(default_factory=dict)  # SolverStatus name -> steps
    solver_status: np.ndarray | None = None  # (K, n) int8 SolverStatus code of each step
    control_mode: np.ndarray | None = None  # (K, n) int8 ControlMode of each command
    planned_last_position: np.ndarray | None = None  # (K, n, 3) float32 m, plan's end
    command_time: np.ndarray | None = None  # (K, n) s, the whole controller call
    chance_margin_first: float = 0.0  # m, mean over steps, UAVs and partners
    chance_margin_last: float = 0.0
    status: RunStatus = RunStatus.COMPLETED  # how the run ended
    records: dict = field(default_factory=dict)  # per-step encounter records (sim/records.py)
    delta_in_force: np.ndarray | None = None  # (K, n) delta of each command (relaxation on)

    def arrays(self) -> dict[str, np.ndarray]:
        """The trajectory.npz contents (docs/reference/output-files.md), plus
        ``solver_status`` (K, n) (the :class:`~ccmpc.ocp.status.SolverStatus` code of each
        UAV's step, -1 before any), ``control_mode`` (K, n) (0 nominal, 1 recovery, 2
        brake) and ``planned_last_position`` (K, n, 3) (float32, m: where the plan at each
        step ends, NaN without a plan) and ``command_time`` (K, n) (s: the whole
        controller call, diagnostics for the logs included; ``solve_time`` is the decision
        only)."""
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
        if self.planned_last_position is not None:
            arrays["planned_last_position"] = self.planned_last_position
        if self.command_time is not None:
            arrays["command_time"] = self.command_time
        if self.delta_in_force is not None:
            arrays["delta_in_force"] = self.delta_in_force
        arrays.update(self.records)
        return arrays


def simulate(
    scenario: Scenario,
    *,
    method: str | None = None,
    seed: int | None = None,
    duration: float | None = None,
    progress: Callable[[float], None] | None = None,
    record_timing: bool = True,
    plant: str | None = None,
    compiled_step: bool = True,
    threads: int | None = 1,
) -> RunResult:
    """Run one closed-loop simulation of ``scenario``.

    Args:
        method: a registered avoidance method (default: the scenario's).
        seed: noise seed (default: the scenario's).
        duration: simulated time (s) (default: the scenario's).
        progress: called with the fraction done (0..1) every control step.
        record_timing: log the wall-clock solve time per UAV-step. It is the only
            output that differs between two runs with the same seed; with False it
            is written as zeros, and the run's files are identical byte for byte.
        plant: the true vehicle, ``"model"`` or ``"rotorpy"`` (default: the
            scenario's ``[plant] model``).
        compiled_step: advance plants, sensors, filters and records by the compiled
            step where every component has a compiled form (:mod:`ccmpc.sim.fast_loop`;
            the same results bit for bit); False calls the Python components one by
            one (the reference the compiled step is checked against).
        threads: the compiled step's threads for the UAVs' commands of a step (the
            same results bit for bit; :mod:`ccmpc.sim.command_pool`); None: the cores
            this process may run on. One by default: the Python parts of the commands
            hold the GIL, and with them most of a step's time. The Python loop uses one.

    Examples:
        >>> import ccmpc
        >>> scenario = ccmpc.builtin_scenario("paper-dynamic-obstacles")
        >>> result = ccmpc.simulate(scenario, method="deterministic", seed=1, duration=0.5)
        >>> result.status, result.p.shape  # (steps + 1, UAVs, xyz)
        (<RunStatus.COMPLETED: 'completed'>, (51, 3, 3))
    """
    threads = checked_threads(threads)
    scenario, cfg, seed, t = _prepared(scenario, method, seed, duration, plant)
    loop = assemble(scenario, cfg, seed, t)
    controllers = [v.controller for v in loop.vehicles]
    log = _new_log(scenario, cfg, t, controllers, len(loop.obstacles), record_timing)
    status = run_loop(loop, log, progress, compiled=compiled_step, threads=threads)
    result = _result(scenario, cfg.method, seed, log, loop, status)
    arrays = result.arrays()
    result.records["record_clearance"] = record_clearance(arrays)
    if status is RunStatus.COMPLETED and has_contact(arrays):
        result.status = RunStatus.COLLISION
    return result


def _prepared(
    scenario: Scenario,
    method: str | None,
    seed: int | None,
    duration: float | None,
    plant: str | None,
) -> tuple[Scenario, ControllerConfig, int, np.ndarray]:
    """The scenario with its plant and this seed's UAVs, the controller settings of
    ``method``, the seed and the control times (s) of :func:`simulate`'s arguments."""
    if plant is not None:
        scenario = with_plant(scenario, plant)
    cfg = scenario.controller
    if method is not None:
        try:
            cfg = cfg.with_method(method)
        except ConfigError as exc:
            raise ScenarioError(f"--method: {exc.reason}") from None
    seed = scenario.seed if seed is None else int(seed)
    scenario = scenario.for_seed(seed)  # [random_transitions]: this seed's UAVs
    duration = scenario.duration if duration is None else float(duration)
    if duration <= 0:
        raise ScenarioError(f"duration must be > 0, got {duration}")
    ts = cfg.sampling_time
    return scenario, cfg, seed, ts * np.arange(round(duration / ts) + 1)


def _new_log(
    scenario: Scenario,
    cfg: ControllerConfig,
    t: np.ndarray,
    controllers: list,
    n_obstacles: int,
    record_timing: bool,
) -> RunLog:
    """An empty log of the run at times t, with its encounter records (of the bodies
    each controller's OCP holds: :func:`~ccmpc.sim.records.slot_assignments`)."""
    obstacles = [o.ellipsoid() for o in scenario.obstacles]
    n_vehicles = len(controllers)
    records = EncounterRecorder(
        t.size,
        n_vehicles,
        [o.transform for o in obstacles],
        [u.radius for u in scenario.uavs],
        cfg.erfinv_term,
        cfg.horizon,
        kept=slot_assignments(controllers),
    )
    log = RunLog(t, n_vehicles, scenario.vehicle.n_u, n_obstacles, record_timing, records)
    if cfg.avoidance.delta_ceiling > 0 and get_method(cfg.method).chance_margin:
        log.delta_in_force = np.full((t.size, n_vehicles), np.nan)
    return log


def with_plant(scenario: Scenario, plant: str) -> Scenario:
    """``scenario`` flown by ``plant`` (``"model"`` or ``"rotorpy"``); the scenario's
    own checks refuse a plant it cannot fly (ScenarioError naming ``--plant``)."""
    try:
        return scenario.replace(plant=dataclasses.replace(scenario.plant, model=plant))
    except ConfigError as exc:
        raise ScenarioError(f"--plant: {exc.reason}") from None


def _result(scenario, method, seed, log, loop, status) -> RunResult:
    controllers = [v.controller for v in loop.vehicles]
    first, last = log.mean_margins
    return RunResult(
        scenario=scenario,
        method=method,
        seed=seed,
        t=log.t,
        p=log.p,
        p_hat=log.p_hat,
        target=log.target,
        u=log.u,
        uav_radius=np.array([u.radius for u in scenario.uavs]),
        obstacle_p=log.obstacle_p,
        obstacle_axes=np.array([o.axes for o in scenario.obstacles]).reshape(-1, 3),
        obstacle_rotation=_rotations(scenario),
        solve_time=log.solve_time,
        residual=log.residual,
        fallbacks=sum(c.fallbacks for c in controllers),
        fallback_events=[(i + 1, t_e, m) for i, c in enumerate(controllers) for t_e, m in c.events],
        recoveries=sum(c.recoveries for c in controllers),
        status_counts=dict(sum((c.status_counts for c in controllers), Counter())),
        solver_status=log.solver_status,
        control_mode=log.control_mode,
        planned_last_position=log.planned_last_position,
        command_time=log.command_time,
        chance_margin_first=first,
        chance_margin_last=last,
        status=status,
        records=log.records.arrays() if log.records is not None else {},
        delta_in_force=log.delta_in_force,
    )


def _rotations(scenario: Scenario) -> np.ndarray:
    from ccmpc.world.shapes import euler_to_world_to_body

    return np.array([euler_to_world_to_body(o.euler) for o in scenario.obstacles]).reshape(-1, 3, 3)
