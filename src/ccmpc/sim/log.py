"""What the closed loop records each step, as the arrays of trajectory.npz."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ccmpc.components import ControlInfo
from ccmpc.estimation.predictor import BodyPrediction, Estimate
from ccmpc.sim.records import EncounterRecorder

__all__ = ["RunLog"]


class RunLog:
    """Preallocated time histories of a run of K steps, n vehicles, n_o obstacles.

    Shapes as in trajectory.npz (docs/reference/output-files.md); ``u`` is (K, n, n_u)
    with the vehicle model's input count (4 for the paper's multirotor).
    ``planned_last_position`` (K, n, 3), float32, m: where each controller's plan at
    step k puts its vehicle at the end of the horizon
    (:attr:`ControlInfo.planned_last_position`; NaN where a controller reported none),
    for viewers (``ccmpc view``); float32 keeps it small.
    """

    def __init__(
        self,
        t: np.ndarray,
        n: int,
        n_u: int,
        n_o: int,
        record_timing: bool,
        records: EncounterRecorder | None = None,
    ) -> None:
        K = t.size
        self.t = t
        self.p = np.empty((K, n, 3))
        self.p_hat = np.empty((K, n, 3))
        self.target = np.empty((K, n, 3))
        self.u = np.zeros((K, n, n_u))
        self.obstacle_p = np.empty((K, n_o, 3))
        self.solve_time = np.zeros((K, n))
        self.command_time = np.zeros((K, n))
        self.residual = np.zeros((K, n))
        self.solver_status = np.zeros((K, n), dtype=np.int8)
        self.control_mode = np.zeros((K, n), dtype=np.int8)
        self.planned_last_position = np.full((K, n, 3), np.nan, dtype=np.float32)
        self.record_timing = record_timing
        self.margin_first = 0.0  # sums of the chance margins (m), Python floats: cheaper
        self.margin_last = 0.0  # per addition than entries of an array, the same sums
        self.margin_count = 0
        self.steps = K  # recorded steps (fewer when a run stops early)
        self.records = records
        #: (K, n) the delta each command's chance constraints used, with the risk
        #: relaxation on (None: off, every command used the configured delta)
        self.delta_in_force: np.ndarray | None = None

    def command(
        self,
        k: int,
        i: int,
        u: np.ndarray,
        info: ControlInfo,
        seconds: float,
        whole_seconds: float,
        target: np.ndarray,
    ) -> None:
        """Vehicle i's command at step k, what its controller reported, its solve time
        (the decision, s) and the time of the whole controller call (s)."""
        if self.record_timing:
            self.solve_time[k, i] = seconds
            self.command_time[k, i] = whole_seconds
        self.residual[k, i] = info.residual
        self.solver_status[k, i] = info.status
        self.control_mode[k, i] = info.mode
        self.u[k, i] = u
        self.target[k, i] = target
        if info.planned_last_position is not None:
            self.planned_last_position[k, i] = info.planned_last_position
        if self.delta_in_force is not None:
            self.delta_in_force[k, i] = info.delta_in_force
        if info.margins:
            first_sum, last_sum = self.margin_first, self.margin_last
            for first, last in info.margins:
                first_sum += first
                last_sum += last
            self.margin_first, self.margin_last = first_sum, last_sum
            self.margin_count += len(info.margins)

    def encounters(
        self,
        k: int,
        i: int,
        estimate: Estimate,
        position: np.ndarray,
        bodies: Sequence[BodyPrediction],
        info: ControlInfo,
    ) -> None:
        """Vehicle i's encounter records at step k (see :mod:`ccmpc.sim.records`)."""
        if self.records is not None:
            last = info.planned_last_position
            last = np.full(3, np.nan) if last is None else last
            self.records.record(k, i, estimate, position, bodies, last)

    def team_encounters(
        self,
        k: int,
        own_polys: np.ndarray,
        own_positions: np.ndarray,
        infos: Sequence[ControlInfo],
        positions: np.ndarray,
        velocities: np.ndarray,
        polys: np.ndarray,
    ) -> None:
        """Every vehicle's encounter records at step k at once, from the stacked
        arrays of the compiled step (:meth:`EncounterRecorder.record_team`)."""
        if self.records is not None:
            lasts = [info.planned_last_position for info in infos]
            self.records.record_team(
                k, own_polys, own_positions, lasts, positions, velocities, polys
            )

    def state(self, k: int, p: np.ndarray, p_hat: np.ndarray, obstacle_p: np.ndarray) -> None:
        """True and estimated positions (n, 3) and obstacle centres (n_o, 3) at step k."""
        self.p[k] = p
        self.p_hat[k] = p_hat
        self.obstacle_p[k] = obstacle_p
        if self.records is not None:
            self.records.truth(k, p, obstacle_p)

    def truncate(self, steps: int) -> None:
        """Keep the first ``steps`` steps (a run that stopped early)."""
        self.steps = steps
        for name in ("t", "p", "p_hat", "target", "u", "obstacle_p", "solve_time",
                     "command_time", "residual",
                     "solver_status", "control_mode", "planned_last_position"):  # fmt: skip
            setattr(self, name, getattr(self, name)[:steps])
        if self.delta_in_force is not None:
            self.delta_in_force = self.delta_in_force[:steps]
        if self.records is not None:
            self.records.truncate(steps)

    @property
    def mean_margins(self) -> tuple[float, float]:
        """Mean chance margin (m) at the first and the last stage over steps, vehicles
        and bodies (0 when no controller reported one)."""
        if not self.margin_count:
            return 0.0, 0.0
        return (
            float(self.margin_first / self.margin_count),
            float(self.margin_last / self.margin_count),
        )
