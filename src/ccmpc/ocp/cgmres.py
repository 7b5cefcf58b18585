"""The C/GMRES solver (Ohtsuka 2004), single or multiple shooting, as AutoGenU implements it.

Each sampling instant does one continuation step instead of an iterative
optimisation: the time derivative dU/dt of the input sequence is chosen so that
the optimality residual F(U, x, t) decays as dF/dt = -zeta F. The linear
system for dU/dt is solved by GMRES with forward-difference products
(step ``fd_epsilon``), warm-started with the previous dU/dt, and
``U += T_s dU/dt``. The state derivative it needs comes from the model
(x + h f(x, u0)), never from differencing measurements.

Two discretisations share this API (``shooting=``): single shooting (GMRES
on the whole stage vectors, states and costates re-simulated from x at every
evaluation) and multiple shooting (AutoGenU's ``MultipleShootingCGMRESSolver``:
GMRES on the inputs and constraint multipliers only; states, costates, dummy
inputs and bound multipliers are unknowns of their own, condensed out and driven
by the same zeta).

Every step reports what happened (:attr:`CGMRES.last_step`, a
:class:`StepInfo` with a :class:`~ccmpc.ocp.status.SolverStatus`). Refused
steps (non-finite or diverging residual, exploding solution, a dummy input or
multiplier off the interior branch) raise :class:`SolverError` carrying that
record, and leave the solution as it was.

Tuning, learned the hard way:

* ``zeta * sampling_time`` must stay at or below 1 (zeta about 1/T_s). The
  residual follows the Euler discretisation of dF/dt = -zeta F, i.e.
  F <- (1 - zeta T_s) F per step: above 1 it overshoots and oscillates, above 2
  it diverges. :class:`CGMRES` refuses zeta * T_s > 1.
* ``kmax`` is a tuning value, not "larger is better". With non-convex terms
  (barrier functions, obstacle penalties) the Jacobian of F becomes indefinite
  during an encounter; a long GMRES run then follows the indefinite directions
  and the continuation can diverge, where a short run (5-10 iterations) acts
  as a regulariser. Start with 5-10 and increase only if the residual stays
  large on a convex problem. (``benchmarks/solver.py`` shows the effect.)
* ``fd_epsilon`` (h) about 1e-8 for problems scaled near 1.
* The dummy-input bounds stay on their interior branch by construction here:
  ``min_dummy`` (AutoGenU's 1e-3 by default), the fraction-to-boundary rule
  (``fraction_to_boundary`` = 0.995: no dummy input or bound multiplier loses
  more than 99.5 % of its value in one step). Without them, a step carrying v
  through zero lands on the mirror root with mu < 0: a wrong KKT point,
  reported as WRONG_BRANCH instead of going on silently.

About 750 lines: the one public facade over both cores (its docstrings and argument checks are
most of it); the numerics live in the cores and templates.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from ccmpc.errors import InvalidArgumentError, ProblemDefinitionError, SolverError
from ccmpc.ocp import status as stats_layout
from ccmpc.ocp._checks import positive_int
from ccmpc.ocp.codegen import CompiledOCP, compile_ocp
from ccmpc.ocp.eager import compile_calls, kernel_array
from ccmpc.ocp.problem import OCP
from ccmpc.ocp.progress import KernelBuild, kernel_build
from ccmpc.ocp.single_shooting import ShootingSettings, SingleShootingCore
from ccmpc.ocp.status import FIRST_FAILURE, SolverStatus

if TYPE_CHECKING:
    from ccmpc.ocp.multiple_shooting import MultipleShootingCore

__all__ = ["AUTOGENU_SINGLE_SHOOTING", "CGMRES", "SHOOTING_METHODS", "StepInfo"]

_FLOAT64 = np.dtype(np.float64)
_STATUS_OF_CODE = {int(s): s for s in SolverStatus}

#: the discretisations :class:`CGMRES` offers
SHOOTING_METHODS = ("single", "multiple")

#: Keywords that make single shooting update as AutoGenU's
#: ``SingleShootingCGMRESSolver::update`` does: ``U += T_s dU/dt`` as GMRES returns
#: it, no clip of the dummy inputs, no fraction-to-boundary rule, no projection of
#: inputs or multipliers, no condensing, and a step that takes a dummy input or bound
#: multiplier through zero is taken (the mirror root v < 0, mu < 0), not refused.
#: ``CGMRES(ocp, ..., **AUTOGENU_SINGLE_SHOOTING)``; docs/explanation/solver.md
#: ("Single shooting and AutoGenU") compares the two step by step.
AUTOGENU_SINGLE_SHOOTING: Mapping[str, object] = MappingProxyType(
    {
        "shooting": "single",
        "min_dummy": 0.0,
        "fraction_to_boundary": 0.0,
        "project_inputs": False,
        "project_multipliers": False,
        "refuse_wrong_branch": False,
        "condense_bounds": False,
        "input_step_limit": 0.0,
        "regularization": 0.0,
        "warm_start": True,
    }
)
#: residual-growth monitor: ||F|| above this factor times the smallest ||F|| of the
#: last ``_GROWTH_WINDOW`` steps (and above ``residual_growth_floor``) is reported
_GROWTH_WINDOW = 20


@dataclass(frozen=True)
class StepInfo:
    """What one :meth:`CGMRES.update` (or refine iteration) did.

    Attributes:
        t: time of the step (s).
        status: the outcome; ``status.failed`` means the step was refused.
        residual: ||F|| at the start of the step.
        residual_after: ||F|| after the step at the predicted next point, NaN unless
            ``measure_residual_after`` is on.
        gmres_residual: GMRES's residual estimate of the linear system.
        min_dummy: smallest dummy input v over the horizon (inf without bounds).
        min_multiplier: smallest bound multiplier mu (inf without bounds).
        iterations: GMRES iterations used.
        step_fraction: fraction of the computed step taken (fraction-to-boundary).

    Examples:
        >>> import numpy as np
        >>> import sympy as sp
        >>> import ccmpc
        >>> x, u = sp.symbols("x u")
        >>> ocp = ccmpc.OCP([x], [u], [], [u], (x**2 + u**2) / 2, x**2 / 2, name="integrator")
        >>> solver = ccmpc.CGMRES(ocp, horizon=1.0, steps=20, sampling_time=0.01, zeta=100.0,
        ...                       kmax=5)
        >>> _ = solver.initialize(0.0, np.array([1.0]))
        >>> _ = solver.update(0.0, np.array([1.0]))
        >>> info = solver.last_step
        >>> isinstance(info, ccmpc.StepInfo), info.status.failed, info.iterations
        (True, False, 5)
    """

    t: float
    status: SolverStatus
    residual: float
    residual_after: float
    gmres_residual: float
    min_dummy: float
    min_multiplier: float
    iterations: int
    step_fraction: float

    @classmethod
    def from_stats(cls, t: float, stats: np.ndarray) -> StepInfo:
        s = stats.tolist()
        code = int(s[stats_layout.STAT_STATUS])
        iterations = s[stats_layout.STAT_ITERATIONS]
        # the fields set directly (what the frozen dataclass's __init__ would do
        # through object.__setattr__, at a fraction of the cost: once per step)
        info = object.__new__(cls)
        info.__dict__.update(
            t=float(t),
            status=_STATUS_OF_CODE[code] if code in _STATUS_OF_CODE else SolverStatus(code),
            residual=s[stats_layout.STAT_RESIDUAL],
            residual_after=s[stats_layout.STAT_RESIDUAL_AFTER],
            gmres_residual=s[stats_layout.STAT_GMRES_RESIDUAL],
            min_dummy=s[stats_layout.STAT_MIN_DUMMY],
            min_multiplier=s[stats_layout.STAT_MIN_MULTIPLIER],
            iterations=int(iterations) if math.isfinite(iterations) else 0,
            step_fraction=s[stats_layout.STAT_STEP_FRACTION],
        )
        return info

    def with_status(self, status: SolverStatus) -> StepInfo:
        return StepInfo(**{**self.__dict__, "status": status})


def _single_shooting_option(name: str, value: float, shooting: str) -> float:
    """A setting that is >= 0 (0 = off) and implemented for single shooting only."""
    number = float(value)
    if not (math.isfinite(number) and number >= 0.0):
        raise ProblemDefinitionError(f"{name} must be >= 0 (0 = off), got {value}")
    if number > 0.0 and shooting == "multiple":
        raise ProblemDefinitionError(f"{name} is implemented for single shooting")
    return number


def _positive(name: str, value: float, *, infinite_allowed: bool = False) -> float:
    """A positive, finite number (``infinite_allowed``: inf too, a monitor that is off)."""
    try:
        value = float(value)
    except (TypeError, ValueError) as exc:
        raise ProblemDefinitionError(f"{name} must be a number, got {value!r}") from exc
    if infinite_allowed:
        if not value > 0.0:
            raise ProblemDefinitionError(f"{name} must be positive (inf = off), got {value}")
    elif not (math.isfinite(value) and value > 0.0):
        raise ProblemDefinitionError(f"{name} must be positive and finite, got {value}")
    return value


def _fraction(name: str, value: float, *, closed_one: bool) -> float:
    value = float(value)
    upper_ok = value <= 1.0 if closed_one else value < 1.0
    if not (math.isfinite(value) and value >= 0.0 and upper_ok):
        bound = "[0, 1]" if closed_one else "[0, 1)"
        raise ProblemDefinitionError(f"{name} must lie in {bound}, got {value}")
    return value


class CGMRES:
    """Continuation/GMRES nonlinear MPC solver for an :class:`~ccmpc.ocp.OCP`.

    Construction generates the problem's kernels (or loads them from the code
    cache) and compiles every kernel the solver calls, for the argument types its
    methods pass: :meth:`initialize`, :meth:`update`, :meth:`refine` and the
    read-outs never compile (a cold build takes seconds to minutes, a warm one
    about a second, see ``benchmarks/construction_time.py``). The build is reported
    on the logger ``ccmpc.compile`` (:mod:`ccmpc.ocp.progress`).

    Args:
        ocp: the problem (an :class:`OCP`, or a :class:`CompiledOCP` to share
            generated kernels between solvers).
        horizon: final horizon length T_f (s), > 0.
        steps: number of discretisation stages N over the horizon, >= 1.
        sampling_time: controller period T_s (s), > 0; also the Euler step of
            the continuation U += T_s dU/dt.
        zeta: stabilisation gain of dF/dt = -zeta F (1/s). Keep
            ``zeta * sampling_time <= 1``; zeta = 1/T_s is the usual choice.
        kmax: GMRES iterations per update (>= 1; clipped to the GMRES size). A
            tuning value: see the module notes on barrier terms.
        alpha: horizon growth rate (1/s): T(t) = T_f (1 - exp(-alpha (t - t0)))
            if alpha > 0, fixed T_f if alpha = 0 (AutoGenU's convention).
        shooting: ``"single"`` (default) or ``"multiple"`` (see the module notes).
        fd_epsilon: forward-difference step h for the Jacobian products.
        max_residual: ||F|| above which a step is refused (DIVERGED).
        max_abs_solution: |U| entries above which a step is refused.
        condense_bounds: single shooting: eliminate the dummy inputs and bound
            multipliers from the GMRES system, which then works on the
            [u, mu_c] block alone (the exact step is identical). Off by default:
            with a truncated GMRES run the two systems regularise differently
            (measured, see docs/explanation/solver.md). Multiple shooting always condenses.
        min_dummy: lower clip on the dummy inputs after each step (AutoGenU's
            ``min_dummy``, default 1e-3; 0 turns the clip off).
        fraction_to_boundary: tau in [0, 1): no dummy input or bound multiplier
            loses more than the fraction tau of its value in one step (0 turns
            the rule off).
        project_multipliers: after each step set every bound multiplier to the
            solution of its own row, mu = dummy_weight / (2 v) (off by default:
            on the cart-pole swing-up it fought the continuation's own dmu and
            diverged, measured in docs/explanation/solver.md). With every safeguard off, a
            step that leaves v or mu non-positive is refused as WRONG_BRANCH
            (AutoGenU's raw behaviour, made visible).
        project_inputs: after each step, bring every bounded input that lies
            outside its bound back onto the bound circle (u - c)^2 + v^2 = r^2 by a
            radial scaling of (u - c, v) (on by default). The dummy-input bound
            holds only where its row's residual is zero; while the continuation
            lags (||F|| of tens in an encounter) an input can overshoot its bound
            by 10-15 %, and with the projection it cannot: every stage's input, the
            applied one included, stays within its bounds. Bounds imposed by FB
            rows (``bound_method="fb"``) have no dummy input; there an input
            outside its bound is clipped onto it. Measured in docs/explanation/solver.md.
        refuse_wrong_branch: refuse a step that leaves a dummy input or bound
            multiplier non-positive, as WRONG_BRANCH (on by default). Single
            shooting can turn it off: the step is then taken, as AutoGenU takes it
            (the solution may move to the mirror root v < 0, mu < 0 at some stages;
            :attr:`StepInfo.min_dummy` and ``min_multiplier`` show it). Part of
            :data:`AUTOGENU_SINGLE_SHOOTING`.
        input_step_limit: single shooting: scale a step down so that no bounded
            input of any stage changes by more than this fraction of its range
            in one sampling period (0 = off, the default; a step-length
            safeguard against the wild steps of an indefinite Jacobian).
        regularization: single shooting: a Levenberg-Marquardt shift lambda >= 0
            on the input rows of the GMRES matrix, (F_U + lambda I) dU/dt = rhs
            (0 = off, the default). The solution of F = 0 is unchanged; the step
            is shortened and turned towards the residual's descent direction
            where F_U is indefinite (barrier costs in an encounter), in the
            units of F_U. Measured on the formation OCP in docs/explanation/solver.md.
        warm_start: start GMRES from the previous dU/dt (Ohtsuka, AutoGenU). With
            False GMRES starts from zero each step.
        measure_residual_after: also evaluate ||F|| at the predicted next point
            after each step (one more residual evaluation per step).
        residual_growth_factor: a taken step whose ||F|| exceeds this factor times
            the smallest ||F|| of the last 20 steps is reported as RESIDUAL_GROWTH.
        residual_growth_floor: ... but only when ||F|| is also above this value.
        unconverged_residual: a taken step whose ||F|| and the ``unconverged_steps - 1``
            taken steps' before it all exceed this value is reported as UNCONVERGED
            (inf, the default: never). A sustained residual far above the problem's
            usual level means the continuation has lost the solution even though
            every step was taken.
        unconverged_steps: how many steps in a row (>= 1).
        cache_dir: where generated code is cached (see :mod:`ccmpc.ocp.codegen`).

    Raises:
        ProblemDefinitionError: non-positive horizon, steps, sampling time, zeta,
            kmax or fd_epsilon, negative alpha, zeta * sampling_time > 1, or an
            unknown shooting method.

    Examples:
        The integrator of :class:`OCP`'s example (optimal feedback u = -x):

        >>> import numpy as np
        >>> import sympy as sp
        >>> import ccmpc
        >>> x, u = sp.symbols("x u")
        >>> ocp = ccmpc.OCP([x], [u], [], [u], (x**2 + u**2) / 2, x**2 / 2, name="integrator")
        >>> solver = ccmpc.CGMRES(ocp, horizon=1.0, steps=20, sampling_time=0.01, zeta=100.0,
        ...                       kmax=5)
        >>> solver.initialize(0.0, np.array([1.0])) < 1e-8  # the zero-horizon Newton's residual
        True
        >>> u0 = solver.update(0.0, np.array([1.0]))
        >>> bool(abs(u0[0] + 1.0) < 0.05), solver.last_step.status.name  # u0 close to -x0
        (True, 'OK')
    """

    def __init__(
        self,
        ocp: OCP | CompiledOCP,
        *,
        horizon: float,
        steps: int,
        sampling_time: float,
        zeta: float,
        kmax: int,
        alpha: float = 0.0,
        shooting: str = "single",
        fd_epsilon: float = 1e-8,
        max_residual: float = 1e8,
        max_abs_solution: float = 1e8,
        condense_bounds: bool = False,
        min_dummy: float = 1e-3,
        fraction_to_boundary: float = 0.995,
        project_multipliers: bool = False,
        project_inputs: bool = True,
        refuse_wrong_branch: bool = True,
        input_step_limit: float = 0.0,
        regularization: float = 0.0,
        warm_start: bool = True,
        measure_residual_after: bool = False,
        residual_growth_factor: float = 100.0,
        residual_growth_floor: float = 1e-2,
        unconverged_residual: float = math.inf,
        unconverged_steps: int = 10,
        cache_dir: str | None = None,
    ) -> None:
        # long, but only validation: every keyword checked with a message naming it
        self.horizon = _positive("horizon", horizon)
        self.steps = positive_int("steps", steps)
        self.sampling_time = _positive("sampling_time", sampling_time)
        self.zeta = _positive("zeta", zeta)
        kmax = positive_int("kmax", kmax)
        alpha = float(alpha)
        if not (math.isfinite(alpha) and alpha >= 0.0):
            raise ProblemDefinitionError(f"alpha must be >= 0 and finite, got {alpha}")
        self.alpha = alpha
        if shooting not in SHOOTING_METHODS:
            raise ProblemDefinitionError(
                f"shooting must be one of {SHOOTING_METHODS}, got {shooting!r}"
            )
        self.shooting = shooting
        self.fd_epsilon = _positive("fd_epsilon", fd_epsilon)
        self.max_residual = _positive("max_residual", max_residual)
        self.max_abs_solution = _positive("max_abs_solution", max_abs_solution)
        self.min_dummy = float(min_dummy)
        if not (math.isfinite(self.min_dummy) and self.min_dummy >= 0.0):
            raise ProblemDefinitionError(f"min_dummy must be >= 0, got {min_dummy}")
        self.fraction_to_boundary = _fraction(
            "fraction_to_boundary", fraction_to_boundary, closed_one=False
        )
        self.project_multipliers = bool(project_multipliers)
        self.project_inputs = bool(project_inputs)
        self.refuse_wrong_branch = bool(refuse_wrong_branch)
        if not self.refuse_wrong_branch and shooting == "multiple":
            raise ProblemDefinitionError(
                "refuse_wrong_branch=False is implemented for single shooting"
            )
        self.input_step_limit = _single_shooting_option(
            "input_step_limit", input_step_limit, shooting
        )
        self.regularization = _single_shooting_option("regularization", regularization, shooting)
        self.warm_start = bool(warm_start)
        self.measure_residual_after = bool(measure_residual_after)
        self.residual_growth_factor = _positive("residual_growth_factor", residual_growth_factor)
        self.residual_growth_floor = float(residual_growth_floor)
        self.unconverged_residual = _positive(
            "unconverged_residual", unconverged_residual, infinite_allowed=True
        )
        self.unconverged_steps = positive_int("unconverged_steps", unconverged_steps)
        if self.zeta * self.sampling_time > 1.0 + 1e-12:
            raise ProblemDefinitionError(
                f"zeta * sampling_time = {self.zeta * self.sampling_time:g} > 1: the residual "
                "dynamics F <- (1 - zeta Ts) F would overshoot; use zeta <= 1/sampling_time"
            )
        problem = ocp.ocp if isinstance(ocp, CompiledOCP) else ocp
        if not isinstance(problem, OCP):
            raise ProblemDefinitionError(f"expected an ccmpc.ocp.OCP, got {type(ocp).__name__}")
        with kernel_build(problem.name, problem.statement_size, ("generate", shooting)) as build:
            self.compiled = compile_ocp(ocp, cache_dir=cache_dir)
            self._build_core(build, kmax, bool(condense_bounds))

    def _build_core(self, build: KernelBuild, kmax: int, condense_bounds: bool) -> None:
        """The solver core and its state, and every kernel it calls compiled (or
        loaded from the cache, reported to ``build``): after construction no call
        of the solver compiles."""
        self.ocp = self.compiled.ocp
        comp = self.compiled
        multiple = self.shooting == "multiple"
        self.condense_bounds = multiple or (condense_bounds and comp.n_bounds > 0)
        gmres_dim = self.steps * (comp.n_uc if self.condense_bounds else comp.n_stage)
        self.kmax = min(kmax, gmres_dim)
        settings = ShootingSettings(
            n_steps=self.steps,
            horizon=self.horizon,
            alpha=self.alpha,
            h=self.fd_epsilon,
            kmax=self.kmax,
            max_residual=self.max_residual,
            max_abs=self.max_abs_solution,
            min_dummy=self.min_dummy,
            tau=self.fraction_to_boundary,
            dummy_weight=float(self.ocp.dummy_weight),
            project=self.project_multipliers,
            condensed=self.condense_bounds,
            check_after=self.measure_residual_after,
            input_step_limit=self.input_step_limit,
            regularization=self.regularization,
            project_inputs=self.project_inputs,
        )
        self._core: SingleShootingCore | MultipleShootingCore
        if multiple:
            from ccmpc.ocp.multiple_shooting import MultipleShootingCore

            self._core = MultipleShootingCore(comp, settings)
        else:
            self._core = SingleShootingCore(comp, settings)
            self._core.refuse_wrong_branch = self.refuse_wrong_branch
        self._t0: float | None = None
        self._residual = math.nan
        self._initial_residual = math.nan
        self._last: StepInfo | None = None
        # a taken step is recorded as its raw statistics (a copy of the kernel's
        # array), its time and its status; last_step builds the StepInfo on access
        self._last_stats: np.ndarray | None = None
        self._last_t = math.nan
        self._last_status = 0
        self._recent: deque[float] = deque(maxlen=_GROWTH_WINDOW)
        self._steps_above = 0  # taken steps in a row with ||F|| > unconverged_residual
        self._n_x = comp.n_x
        self._n_p = comp.n_p
        self._no_params = np.zeros(0)
        self._u0 = self._core.solution_view()[0, : comp.n_u]
        compile_calls(self._core.entry_point_calls(), build)

    # ------------------------------------------------------------ validation
    def _vector(self, name: str, value: object, size: int) -> np.ndarray:
        try:
            arr = kernel_array(value).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise InvalidArgumentError(f"{name} must be a vector of {size} numbers") from exc
        if arr.shape[0] != size:
            raise InvalidArgumentError(
                f"{name} has {arr.shape[0]} entries but the problem '{self.ocp.name}' "
                f"expects {size}"
            )
        if not np.all(np.isfinite(arr)):
            raise InvalidArgumentError(f"{name} contains NaN or infinite entries: {arr}")
        return arr

    def _checked(
        self, what: str, t: float, x: object, params: object
    ) -> tuple[float, np.ndarray, np.ndarray]:
        """(t, x, p) validated, after checking that the solver was initialised."""
        if self._t0 is None:
            raise SolverError(f"call initialize(t0, x0, params) before {what}()")
        x = self._vector("x", x, self.compiled.n_x)
        p = self._vector("params", params, self.compiled.n_p)
        return float(t), x, p

    def _step_arguments(
        self, what: str, t: float, x: object, params: object
    ) -> tuple[float, np.ndarray, np.ndarray]:
        """(t, x, p) for a kernel step: x and p as given when they already are 1-D
        C-contiguous, writeable float64 arrays of the right sizes (the types the
        kernels were compiled for; their finiteness is checked by the kernel, see
        :meth:`_advance`), else through :meth:`_checked`."""
        if self._t0 is None:
            raise SolverError(f"call initialize(t0, x0, params) before {what}()")
        if (
            type(x) is np.ndarray
            and x.dtype is _FLOAT64
            and x.shape == (self._n_x,)
            and x.flags.c_contiguous
            and x.flags.writeable
        ):
            if type(params) is np.ndarray:
                if (
                    params.dtype is _FLOAT64
                    and params.shape == (self._n_p,)
                    and params.flags.c_contiguous
                    and params.flags.writeable
                ):
                    return float(t), x, params
            elif type(params) is tuple and not params and self._n_p == 0:
                return float(t), x, self._no_params
        return self._checked(what, t, x, params)

    def _advance(
        self, t: float, x: np.ndarray, p: np.ndarray, sampling_time: float, zeta: float,
        newton: bool, kmax: int,
    ) -> int:  # fmt: skip
        """One kernel step; non-finite x or p raise as :meth:`_vector` would."""
        elapsed = t - cast(float, self._t0)  # set: the callers checked it
        status = self._core.advance(t, elapsed, x, p, sampling_time, zeta, newton, kmax)
        if status < 0:
            self._vector("x", x, self._n_x)  # raises InvalidArgumentError for x ...
            self._vector("params", p, self._n_p)  # ... or for p
            raise SolverError(f"internal error: kernel returned status {status}")
        return status

    # -------------------------------------------------------------- the API
    def initialize(
        self,
        t0: float,
        x0: object,
        params: object = (),
        *,
        u_guess: object | None = None,
        multiplier_guess: object | None = None,
        tol: float = 1e-8,
        max_iter: int = 100,
    ) -> float:
        """Initialise U by Newton-GMRES on the zero-horizon problem (Ohtsuka, AutoGenU).

        Solves H_z(x0, z, phi_x(x0)) = 0 for one stage, starting from ``u_guess``
        (default: zero, or the middle of the bounds for bounded inputs), and
        copies the solution to all N stages; dU/dt starts at zero.

        Args:
            t0: initial time (s); the horizon grows from here when alpha > 0.
            x0: initial state (n_x,).
            params: parameter vector (n_p,).
            u_guess: initial guess of the input (n_u,); bounded entries must lie
                strictly inside their bounds.
            multiplier_guess: initial guess of the FB constraint multipliers
                (n_constraints,), default 0.01 each.
            tol: residual norm at which Newton stops.
            max_iter: maximum Newton iterations.

        Returns:
            The zero-horizon residual norm reached.

        Raises:
            InvalidArgumentError: wrong shapes, non-finite values, or a guess
                outside its bounds.
            SolverError: Newton did not reach ``tol`` (singular or badly scaled
                zero-horizon problem).
        """
        # long: the zero-horizon Newton for both cores with its checks and status record
        comp = self.compiled
        x0 = self._vector("x0", x0, comp.n_x)
        p = self._vector("params", params, comp.n_p)
        t0 = float(t0)
        if not math.isfinite(t0):
            raise InvalidArgumentError(f"t0 must be finite, got {t0}")
        if u_guess is None:
            u = np.zeros(comp.n_u)
            u[comp.bounded] = 0.5 * (comp.lower + comp.upper)
        else:
            u = self._vector("u_guess", u_guess, comp.n_u)
        if multiplier_guess is None:
            mu_c = np.full(comp.n_constraints, 0.01)
        else:
            mu_c = self._vector("multiplier_guess", multiplier_guess, comp.n_constraints)
        ub = u[comp.bounded]
        inside = (ub > comp.lower) & (ub < comp.upper)
        if not np.all(inside):
            j = int(comp.bounded[np.argmin(inside)])
            raise InvalidArgumentError(
                f"u_guess[{j}] = {u[j]} is not strictly inside its bounds; "
                "the dummy input needs (u - lo)(u - hi) < 0"
            )
        v = np.sqrt(-(ub - comp.lower) * (ub - comp.upper))
        mu = self.ocp.dummy_weight / (2.0 * v)
        zs = np.concatenate([u, mu_c, v, mu])
        residual, iterations, zs = self._core.zero_horizon(t0, x0, p, zs, tol, max_iter)
        if not (math.isfinite(residual) and residual <= max(tol, 1e3 * tol)) or not np.all(
            np.isfinite(zs)
        ):
            raise SolverError(
                f"zero-horizon Newton for '{self.ocp.name}' stopped at residual {residual:.3g} "
                f"after {iterations} iterations (tolerance {tol:g}); give a better u_guess or "
                "make the stage cost strictly convex in the input"
            )
        self._core.reset(t0, x0, p, zs)
        self._t0 = t0
        self._initial_residual = float(residual)
        self._residual = float(residual)
        self._recent.clear()
        self._steps_above = 0
        self._last = None
        self._last_stats = None
        return float(residual)

    def update(self, t: float, x: object, params: object = ()) -> np.ndarray:
        """One continuation step at time t and measured/estimated state x.

        Returns:
            The input u(t) to apply (n_u,), the first stage of the updated sequence.
            What the step did is in :attr:`last_step`.

        Raises:
            SolverError: the step was refused (its :class:`StepInfo` is the error's
                ``info`` and :attr:`last_step`); the solver state is left as it was.
            InvalidArgumentError: wrong shapes or non-finite x or params.
        """
        t, x, p = self._step_arguments("update", t, x, params)
        if not self.warm_start:
            self._core.forget_rate()
        status = self._advance(t, x, p, self.sampling_time, self.zeta, False, self._core.kmax)
        self._record(t, status)
        return self._u0.copy()

    def refine(
        self,
        t: float,
        x: object,
        params: object = (),
        *,
        iterations: int = 10,
        tol: float = 1e-8,
        kmax: int | None = None,
        damping: float = 1.0,
    ) -> float:
        """Newton-GMRES iterations on the full-horizon F(U, x, t) = 0 at fixed (t, x).

        Useful right after :meth:`initialize` with alpha = 0, whose zero-horizon
        solution is far from optimal for the full horizon, and to re-converge
        after a disturbance: each iteration costs about one update (kmax + 2
        residual evaluations) and keeps the bound safeguards.

        Args:
            iterations: Newton iterations at most.
            tol: stop once ||F|| <= tol.
            kmax: GMRES iterations per Newton step (default: the solver's kmax).
            damping: step length in (0, 1]: U += damping * dU (damped Newton).

        Returns:
            The residual norm before the last iteration (or the one that met ``tol``).

        Raises:
            SolverError: as :meth:`update`.
        """
        t, x, p = self._step_arguments("refine", t, x, params)
        damping = float(damping)
        if not (0.0 < damping <= 1.0):
            raise InvalidArgumentError(f"damping must lie in (0, 1], got {damping}")
        residual = math.inf
        for _ in range(int(iterations)):
            self._core.forget_rate()
            k = self._core._kmax_for(kmax)
            try:
                status = self._advance(t, x, p, 1.0, damping, True, k)
                residual = self._record(t, status, monitor=False)
            finally:
                self._core.forget_rate()
            if residual <= tol:
                break
        self._residual = float(residual)
        if residual <= self.unconverged_residual:
            self._steps_above = 0  # re-converged: the next updates count afresh
        return float(residual)

    def _record(self, t: float, status: int, *, monitor: bool = True) -> float:
        """Record the kernel's statistics as :attr:`last_step`; raise on a refused step.

        Returns:
            ||F|| at the start of the step.
        """
        stats = self._core.stats
        if status >= FIRST_FAILURE:
            info = StepInfo.from_stats(t, stats)
            self._last = info
            self._last_stats = None
            raise SolverError(
                f"C/GMRES step refused at t = {t:.4f} s for '{self.ocp.name}' "
                f"({info.status.name}, ||F|| = {info.residual:.3g}): {info.status.message}",
                info=info,
            )
        residual = float(stats[stats_layout.STAT_RESIDUAL])
        if monitor:
            recent = self._recent
            self._steps_above = self._steps_above + 1 if residual > self.unconverged_residual else 0
            if self._steps_above >= self.unconverged_steps:
                status = SolverStatus.UNCONVERGED
            elif (
                recent
                and residual > self.residual_growth_factor * min(recent)
                and residual > self.residual_growth_floor
            ):
                status = SolverStatus.RESIDUAL_GROWTH
            recent.append(residual)
        self._last = None
        self._last_stats = stats.copy()
        self._last_t = t
        self._last_status = status
        self._residual = residual
        return residual

    def configure(self, **changes: float) -> None:
        """Change kernel settings after construction (``max_residual``,
        ``max_abs_solution``, ``min_dummy``, ``fraction_to_boundary``); for tests
        and for provoking failures on purpose."""
        names = {
            "max_residual": "max_residual",
            "max_abs_solution": "max_abs",
            "min_dummy": "min_dummy",
            "fraction_to_boundary": "tau",
        }
        unknown = set(changes) - set(names)
        if unknown:
            raise InvalidArgumentError(f"cannot configure {sorted(unknown)}; use {sorted(names)}")
        for name, value in changes.items():
            setattr(self, name, float(value))
        kernel_values: dict[str, Any] = {names[k]: float(v) for k, v in changes.items()}
        self._core.settings = self._core.settings._replace(**kernel_values)

    # ------------------------------------------------------------ read-outs
    @property
    def last_step(self) -> StepInfo | None:
        """What the last :meth:`update` or refine iteration did (None before any)."""
        if self._last is None and self._last_stats is not None:
            info = StepInfo.from_stats(self._last_t, self._last_stats)
            if info.status != self._last_status:  # the growth or convergence monitor's verdict
                info = info.with_status(SolverStatus(self._last_status))
            self._last = info
        return self._last

    @property
    def residual_norm(self) -> float:
        """||F(U, x, t)|| at the start of the last update (before U moved), or
        after :meth:`initialize` the zero-horizon residual."""
        return self._residual

    @property
    def gmres_residual(self) -> float:
        """GMRES's own residual estimate for dU/dt at the last update."""
        info = self.last_step
        return math.nan if info is None else info.gmres_residual

    @property
    def inputs(self) -> np.ndarray:
        """Current input sequence, (N, n_u) (a copy)."""
        return self._core.solution[:, : self.compiled.n_u].copy()

    @property
    def constraint_multipliers(self) -> np.ndarray:
        """Multipliers mu_c of the Fischer-Burmeister constraint rows, (N, n_constraints)."""
        c = self.compiled
        return self._core.solution[:, c.n_u : c.n_uc].copy()

    @property
    def dummy_inputs(self) -> np.ndarray:
        """Dummy inputs v of the bounded inputs, (N, n_bounds)."""
        c = self.compiled
        return self._core.solution[:, c.n_uc : c.n_uc + c.n_bounds].copy()

    @property
    def multipliers(self) -> np.ndarray:
        """Multipliers mu of the dummy-input bound rows, (N, n_bounds)."""
        c = self.compiled
        return self._core.solution[:, c.n_uc + c.n_bounds :].copy()

    @property
    def solution(self) -> np.ndarray:
        """The whole decision sequence z = [u, mu_c, v, mu] per stage, (N, n_stage) (a copy)."""
        return self._core.solution.copy()

    def horizon_at(self, t: float) -> float:
        """Horizon length T(t) (s)."""
        if self._t0 is None:
            raise SolverError("call initialize() first")
        if self.alpha > 0.0:
            return self.horizon * (1.0 - math.exp(-self.alpha * (float(t) - self._t0)))
        return self.horizon

    def predicted_states(self, t: float, x: object, params: object = ()) -> np.ndarray:
        """States predicted over the horizon from x along the current inputs, (N+1, n_x)."""
        t, x, p = self._checked("predicted_states", t, x, params)
        return self._core.predicted_states(t, t - cast(float, self._t0), x, p)

    def optimality_residual(self, t: float, x: object, params: object = ()) -> np.ndarray:
        """F(U, x, t) for the current U, (N, n_stage) (one extra evaluation); with
        multiple shooting, the [u, mu_c, v, mu] rows of the stacked residual."""
        t, x, p = self._checked("optimality_residual", t, x, params)
        F = self._core.residual_vector(t, t - cast(float, self._t0), x, p)
        return F[: self.steps * self.compiled.n_stage].reshape(self.steps, self.compiled.n_stage)

    def set_solution(self, z: object) -> None:
        """Replace the decision sequence (N, n_stage) and reset dU/dt (warm start)."""
        arr = self._vector("z", z, self.steps * self.compiled.n_stage)
        self._core.set_solution(arr)
        self._steps_above = 0

    def shift_solution(self, steps: int = 1) -> None:
        """Shift the decision sequence forward by ``steps`` stages in time (the last
        stage is repeated) and reset dU/dt: the warm start of a plan that has been
        followed for ``steps`` stage lengths."""
        k = max(0, min(int(steps), self.steps - 1))
        if not k:
            return
        if self.shooting == "multiple":
            core = cast("MultipleShootingCore", self._core)
            core.shift(k)  # states and costates shift with the inputs
            return
        z = self._core.solution
        shifted = np.concatenate([z[k:], np.repeat(z[-1:], k, axis=0)])
        self._core.set_solution(shifted.reshape(-1))

    def __repr__(self) -> str:
        return (
            f"CGMRES({self.ocp.name!r}, horizon={self.horizon}, steps={self.steps}, "
            f"sampling_time={self.sampling_time}, zeta={self.zeta}, kmax={self.kmax}, "
            f"alpha={self.alpha}, shooting={self.shooting!r})"
        )
