"""The formation controller's C/GMRES solver over a run: its life-cycle and the last good plan.

:func:`solver_options` maps a :class:`~ccmpc.avoidance.config.ControllerConfig`
to the solver's :class:`~ccmpc.ocp.options.SolverOptions` by field name.
:class:`SolverSession` takes the solver through a run: the first step
initializes it and refines the zero-horizon guess by Newton iterations, each
later step is one C/GMRES update; it counts the steps' statuses and keeps the
*last good plan* (the solution of the last step that started at ||F|| <=
``unconverged_residual``) that a recovery flies (:mod:`ccmpc.avoidance.recovery`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
from collections import Counter, deque
from typing import cast

import numpy as np

from ccmpc.avoidance.config import ControllerConfig, SolverSettings
from ccmpc.errors import SolverError
from ccmpc.ocp import CGMRES
from ccmpc.ocp.cgmres import StepInfo
from ccmpc.ocp.options import SolverOptions
from ccmpc.ocp.status import SolverStatus

__all__ = ["SolverSession", "solver_options"]

#: max_residual while the first Newton iterations from a fresh initial guess run
_UNGUARDED = 1e300
#: nominal steps whose median ||F|| is the usual level a recovery returns to
_USUAL_WINDOW = 50
#: the settings that are solver keywords: those of both SolverSettings and SolverOptions
_SHARED = tuple(
    sorted(
        {f.name for f in dataclasses.fields(SolverSettings)}
        & {f.name for f in dataclasses.fields(SolverOptions)}
    )
)


def solver_options(config: ControllerConfig) -> SolverOptions:
    """The solver's options of the controller settings: every setting of the
    :class:`SolverSettings` section that is a solver keyword, by name
    (``unconverged_residual = 0``, the monitor off, becomes inf)."""
    values = {name: getattr(config.solver, name) for name in _SHARED}
    values["unconverged_residual"] = config.unconverged_residual or math.inf
    return SolverOptions(**values)


class SolverSession:
    """One controller's solver over a run.

    Args:
        solver: the C/GMRES solver (built from :func:`solver_options`).
        config: the controller settings (initial Newton iterations, the UNCONVERGED
            monitor's threshold).

    Attributes:
        status_counts: SolverStatus name -> number of steps with that status.
        good: (time s, solution) of the last good step, None before one or after
            :meth:`restart`.
    """

    def __init__(self, solver: CGMRES, config: ControllerConfig) -> None:
        self.solver = solver
        self.config = config
        self.status_counts: Counter[str] = Counter()
        self.good: tuple[float, np.ndarray] | None = None
        self._needs_init = True
        # ||F| above which a taken step does not make a good plan (inf: every one does)
        self._good_residual = config.unconverged_residual or math.inf
        self._nominal_residuals: deque[float] = deque(maxlen=_USUAL_WINDOW)
        self._stage_dt = config.horizon / config.steps

    def step(self, t: float, x_hat: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, StepInfo]:
        """One C/GMRES step at time t (s) from the estimate x_hat with parameters p
        (initialize and refine first, on the first step of a run or after a restart):
        the OCP's first input and the step's info (counted). Raises SolverError when
        the solver refuses the step."""
        if self._needs_init:
            self.solver.initialize(t, x_hat, p)
            self._initial_refinement(t, x_hat, p)
            self._needs_init = False
        inputs = self.solver.update(t, x_hat, p)
        info = cast(StepInfo, self.solver.last_step)  # set by the update
        self.count(info)
        return inputs, info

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

    def check_converged(self, t: float, info: StepInfo) -> None:
        """Raise SolverError for an UNCONVERGED step (the continuation lost the solution)."""
        if info.status is SolverStatus.UNCONVERGED:
            cfg = self.config
            raise SolverError(
                f"||F|| = {info.residual:.3g} at t = {t:.4f} s, above "
                f"{cfg.unconverged_residual:g} for {cfg.unconverged_steps} "
                "steps: the continuation lost the solution"
            )

    def accept(self, t: float, info: StepInfo) -> None:
        """A nominal step at time t was flown: its plan is good if it started at
        ||F|| <= ``unconverged_residual`` (or if there is no good plan yet)."""
        residual = info.residual
        if residual <= self._good_residual or self.good is None:
            self.good = (t, self.solver.solution)
            self._nominal_residuals.append(residual)

    def mark_good(self, t: float) -> None:
        """The solver's current solution (re-converged at time t) is the good plan."""
        self.good = (t, self.solver.solution)

    def count(self, info: StepInfo | None) -> None:
        if info is not None:
            self.status_counts[info.status.name] += 1

    def restart(self) -> None:
        """Forget the good plan; the next :meth:`step` initializes the solver again."""
        self._needs_init = True
        self.good = None

    def usual_residual(self) -> float:
        """The median ||F|| of the last nominal steps (0 before any)."""
        residuals = self._nominal_residuals
        return float(np.median(residuals)) if residuals else 0.0

    def _good_plan(self) -> tuple[float, np.ndarray]:
        """(time, solution) of the last good step: set whenever a recovery runs."""
        return cast(tuple[float, np.ndarray], self.good)

    def stages_since_good(self, t: float) -> int:
        """Stages from the last good plan's time to t (s)."""
        return round((t - self._good_plan()[0]) / self._stage_dt)

    def shifted_good(self, t: float) -> np.ndarray:
        """The last good solution shifted to time t (last stage repeated)."""
        z = self._good_plan()[1]
        k = min(max(self.stages_since_good(t), 0), z.shape[0] - 1)
        return np.concatenate([z[k:], np.repeat(z[-1:], k, axis=0)])

    def good_inputs(self, stage: int) -> np.ndarray:
        """The OCP inputs of the last good plan at ``stage`` (its last stage beyond it)."""
        plan = self._good_plan()[1]
        return plan[min(stage, plan.shape[0] - 1), : self.solver.compiled.n_u]

    def predicted_states(self, t: float, x_hat: np.ndarray, p: np.ndarray) -> np.ndarray | None:
        """The states (N+1, n_x) of the solver's current plan, None before it has one."""
        try:
            return self.solver.predicted_states(t, x_hat, p)
        except SolverError:
            return None

    def warm_up(self, x: np.ndarray, p: np.ndarray, recovery_kmax: int) -> None:
        """Run initialize, two refine iterations (the second with ``recovery_kmax``,
        which sizes the Krylov arrays for a recovery) and an update on a placeholder
        problem, so that the first control step does the work of any later one. The
        solver's state is reset by the first :meth:`step` (the session's is untouched)."""
        with contextlib.suppress(SolverError):
            self.solver.initialize(0.0, x, p)
            self.solver.refine(0.0, x, p, iterations=1)
            self.solver.refine(0.0, x, p, iterations=1, kmax=recovery_kmax)
            self.solver.update(0.0, x, p)
