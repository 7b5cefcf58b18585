"""Step status codes shared by the generated solver kernels and Python.

The generated modules (single and multiple shooting) import the integer
constants below, so that a kernel and :class:`SolverStatus` can never disagree
on what a code means. Codes below ``FIRST_FAILURE`` describe a step that was
taken (the solution moved); codes from ``FIRST_FAILURE`` on describe a step
that was refused, leaving the solution as it was before the call.

Each status carries a message that says what to try (diffrax's habit).
"""

from __future__ import annotations

import enum

__all__ = [
    "FIRST_FAILURE",
    "STATUS_DIVERGED",
    "STATUS_NONFINITE_RESIDUAL",
    "STATUS_NONFINITE_SOLUTION",
    "STATUS_OK",
    "STATUS_RESIDUAL_GROWTH",
    "STATUS_SOLUTION_TOO_LARGE",
    "STATUS_STEP_LIMITED",
    "STATUS_UNCONVERGED",
    "STATUS_WRONG_BRANCH",
    "SolverStatus",
]

#: the step was taken as computed
STATUS_OK = 0
#: the step was taken, shortened by the fraction-to-boundary rule so that every
#: dummy input and multiplier stays positive (informational, not a failure)
STATUS_STEP_LIMITED = 1
#: the step was taken but ||F|| grew by more than the allowed factor over the
#: last steps (a warning: the continuation is losing track of the solution)
STATUS_RESIDUAL_GROWTH = 2
#: the step was taken but ||F|| has stayed above ``unconverged_residual`` for
#: ``unconverged_steps`` steps in a row: the continuation has lost the solution
#: (a warning from the solver; the formation controller re-converges on it)
STATUS_UNCONVERGED = 3
#: codes from here on are refused steps
FIRST_FAILURE = 8
#: ||F|| is NaN or infinite
STATUS_NONFINITE_RESIDUAL = 8
#: ||F|| exceeds ``max_residual``
STATUS_DIVERGED = 9
#: the updated solution holds NaN or infinite entries
STATUS_NONFINITE_SOLUTION = 10
#: an updated entry exceeds ``max_abs_solution``
STATUS_SOLUTION_TOO_LARGE = 11
#: a dummy input or a bound multiplier is <= 0 (the interior branch is lost)
STATUS_WRONG_BRANCH = 12


class SolverStatus(enum.IntEnum):
    """Outcome of one C/GMRES step (see :attr:`CGMRES.last_step`).

    Examples:
        >>> import ccmpc
        >>> ccmpc.SolverStatus.OK.failed, ccmpc.SolverStatus.DIVERGED.failed
        (False, True)
        >>> isinstance(ccmpc.SolverStatus.DIVERGED.message, str)
        True
    """

    OK = STATUS_OK
    STEP_LIMITED = STATUS_STEP_LIMITED
    RESIDUAL_GROWTH = STATUS_RESIDUAL_GROWTH
    UNCONVERGED = STATUS_UNCONVERGED
    NONFINITE_RESIDUAL = STATUS_NONFINITE_RESIDUAL
    DIVERGED = STATUS_DIVERGED
    NONFINITE_SOLUTION = STATUS_NONFINITE_SOLUTION
    SOLUTION_TOO_LARGE = STATUS_SOLUTION_TOO_LARGE
    WRONG_BRANCH = STATUS_WRONG_BRANCH

    @property
    def failed(self) -> bool:
        """True if the step was refused (the solution did not move)."""
        return int(self) >= FIRST_FAILURE

    @property
    def message(self) -> str:
        """What happened and what to try."""
        return _MESSAGES[self]


_MESSAGES = {
    SolverStatus.OK: "step taken",
    SolverStatus.STEP_LIMITED: (
        "step shortened so that the dummy inputs and multipliers stay positive, or an "
        "input projected back onto its bound; frequent limiting means the bounds are "
        "active most of the time: widen them or raise dummy_weight (FB bounds: raise "
        "fb_epsilon)"
    ),
    SolverStatus.RESIDUAL_GROWTH: (
        "the optimality residual grew over the last steps; the continuation is losing the "
        "solution: lower kmax on non-convex costs, use zeta about 1/sampling_time, or "
        "re-converge with refine()"
    ),
    SolverStatus.UNCONVERGED: (
        "the optimality residual has stayed above unconverged_residual for "
        "unconverged_steps steps: the continuation tracks no solution; re-converge with "
        "refine() from a plan that was good (the formation controller does this as a "
        "recovery), or lower kmax and raise regularization on barrier costs"
    ),
    SolverStatus.NONFINITE_RESIDUAL: (
        "the optimality residual is not finite; check the model and cost for divisions by "
        "zero or singular points (tan, sqrt of a negative) along the predicted trajectory"
    ),
    SolverStatus.DIVERGED: (
        "the optimality residual exceeds max_residual; try a smaller sampling time, zeta "
        "about 1/sampling_time, a smaller kmax (5-10) on barrier costs, or a better initial "
        "guess"
    ),
    SolverStatus.NONFINITE_SOLUTION: (
        "the updated input sequence is not finite; the GMRES system is singular: make the "
        "stage cost strictly convex in the input"
    ),
    SolverStatus.SOLUTION_TOO_LARGE: (
        "the updated input sequence exceeds max_abs_solution; the continuation is diverging: "
        "see the advice for DIVERGED"
    ),
    SolverStatus.WRONG_BRANCH: (
        "a dummy input or bound multiplier is not positive, so the solution left the interior "
        "branch of the bound construction; keep min_dummy > 0 and the fraction-to-boundary "
        "rule on, or raise dummy_weight"
    ),
}


# Layout of the float64 statistics array every step kernel fills (length N_STATS).
#: the status code of the step (one of the STATUS_* values)
STAT_STATUS = 0
#: ||F|| at the start of the step (before the solution moved)
STAT_RESIDUAL = 1
#: ||F|| after the step at the predicted next point, NaN unless it was measured
STAT_RESIDUAL_AFTER = 2
#: GMRES's own residual estimate of the linear system
STAT_GMRES_RESIDUAL = 3
#: smallest dummy input over all stages after the step (inf without dummy bounds)
STAT_MIN_DUMMY = 4
#: smallest bound multiplier over all stages after the step (inf without dummy bounds)
STAT_MIN_MULTIPLIER = 5
#: GMRES iterations used
STAT_ITERATIONS = 6
#: fraction of the computed step that was taken (1 unless the step was limited)
STAT_STEP_FRACTION = 7
N_STATS = 8
