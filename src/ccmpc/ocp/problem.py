"""Symbolic statement of a continuous-time optimal control problem (OCP).

An :class:`OCP` is stated once, with SymPy::

    minimise  phi(x(t+T), t+T) + integral_t^{t+T} L(x, u, p, tau) dtau
    subject to dx/dtau = f(x, u, p, tau),   lo_j <= u_j <= hi_j  (optional)
               h_c(x, u, p, tau) <= 0                               (optional)

Everything the C/GMRES method needs (the Hamiltonian's derivatives, the bound
rows, the terminal gradient) is derived from this statement by the machine in
:mod:`ccmpc.ocp.codegen`; nothing is typed in by hand.

Input bounds are handled as AutoGenU does: for each bounded input u_j a dummy
input v_j and a multiplier mu_j are appended to the stage's decision vector,
the equality ``(u_j - lo_j)(u_j - hi_j) + v_j^2 = 0`` is imposed, and the stage
cost receives ``-dummy_weight * v_j`` (a small linear reward that selects the
interior root, v_j > 0). An AutoGenU problem therefore ports line by line.

Inequality constraints h_c <= 0 are handled by the semi-smooth
Fischer-Burmeister (FB) function, also as AutoGenU does: each constraint gets a
multiplier mu_c in the stage's decision vector, ``mu_c h_c`` enters the
Hamiltonian, and the residual row of mu_c is

    FB(mu_c, -h_c) = sqrt(mu_c^2 + h_c^2 + eps_c) - (mu_c - h_c),

which is zero exactly when mu_c >= 0, h_c <= 0 and mu_c h_c = -eps_c / 2
(the complementarity conditions, relaxed by eps_c > 0). With
``bound_method="fb"`` the input bounds are imposed the same way, as the two
constraints lo_j - u_j <= 0 and u_j - hi_j <= 0, instead of by dummy inputs.

One stage's decision vector is z = [u (NU), mu_c (NC), v (NB), mu_b (NB)]:
the inputs, the constraint multipliers (NUC = NU + NC), then the dummy inputs
and the multipliers of the dummy-input bound rows.

About 475 lines: the problem statement and its validation (every argument is checked with a
message naming it).
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import sympy as sp

from ccmpc.errors import ProblemDefinitionError

__all__ = ["BOUND_METHODS", "OCP", "InputBound", "fischer_burmeister"]

#: Ways of imposing input bounds: AutoGenU's dummy inputs, or FB constraints.
BOUND_METHODS = ("dummy", "fb")


@dataclass(frozen=True)
class InputBound:
    """Box bound ``lower <= u[index] <= upper`` on one input (units of that input).

    Examples:
        >>> import ccmpc
        >>> bound = ccmpc.InputBound(index=0, lower=-0.5, upper=0.5)
        >>> bound.upper - bound.lower
        1.0
    """

    index: int
    lower: float
    upper: float


def _as_symbol_list(name: str, value: object, *, allow_empty: bool) -> tuple[sp.Symbol, ...]:
    if value is None:
        value = ()
    if isinstance(value, sp.MatrixBase):
        items = list(value)
    elif isinstance(value, sp.Symbol):
        items = [value]
    elif isinstance(value, Iterable) and not isinstance(value, str | bytes):
        items = list(value)
    else:
        raise ProblemDefinitionError(
            f"{name} must be a sequence of SymPy symbols, got {type(value).__name__}"
        )
    for k, item in enumerate(items):
        if not isinstance(item, sp.Symbol):
            raise ProblemDefinitionError(
                f"{name}[{k}] must be a SymPy Symbol, got {item!r} ({type(item).__name__})"
            )
    if not items and not allow_empty:
        raise ProblemDefinitionError(f"{name} must contain at least one symbol")
    if len(set(items)) != len(items):
        raise ProblemDefinitionError(f"{name} contains the same symbol twice")
    return tuple(items)


def _as_expression(name: str, value: object) -> sp.Expr:
    try:
        expr = sp.sympify(value)
    except (sp.SympifyError, TypeError) as exc:
        raise ProblemDefinitionError(f"{name} is not a SymPy expression: {value!r}") from exc
    if isinstance(expr, sp.MatrixBase):
        if expr.shape != (1, 1):
            raise ProblemDefinitionError(f"{name} must be a scalar, got a matrix of {expr.shape}")
        expr = expr[0, 0]
    if not isinstance(expr, sp.Expr):
        raise ProblemDefinitionError(f"{name} must be a scalar SymPy expression, got {expr!r}")
    return expr


def _check_symbols(name: str, expr: sp.Expr, allowed: set[sp.Symbol], allowed_text: str) -> None:
    stray = sorted(expr.free_symbols - allowed, key=str)
    if stray:
        names = ", ".join(str(s) for s in stray)
        raise ProblemDefinitionError(
            f"{name} contains the free symbol(s) {names}, which are not declared as "
            f"{allowed_text}; add them to `params` (or to `time`) or substitute numbers"
        )


def _parse_bounds(bounds: object, n_u: int) -> tuple[InputBound, ...]:
    if bounds is None:
        return ()
    if not isinstance(bounds, Sequence) or isinstance(bounds, str | bytes):
        raise ProblemDefinitionError(
            "input_bounds must be a list with one (lo, hi) pair or None per input"
        )
    if len(bounds) != n_u:
        raise ProblemDefinitionError(
            f"input_bounds has {len(bounds)} entries but the problem has {n_u} inputs; "
            "give one (lo, hi) pair or None per input"
        )
    parsed = []
    for j, entry in enumerate(bounds):
        if entry is None:
            continue
        try:
            lo, hi = (float(v) for v in entry)
        except (TypeError, ValueError) as exc:
            raise ProblemDefinitionError(
                f"input_bounds[{j}] must be a (lo, hi) pair of numbers or None, got {entry!r}"
            ) from exc
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise ProblemDefinitionError(f"input_bounds[{j}] = ({lo}, {hi}) must be finite")
        if lo >= hi:
            raise ProblemDefinitionError(f"input_bounds[{j}] = ({lo}, {hi}) needs lo < hi")
        parsed.append(InputBound(j, lo, hi))
    return tuple(parsed)


def fischer_burmeister(mu: sp.Expr, h: sp.Expr, eps: float) -> sp.Expr:
    """The semi-smooth FB row of a constraint h <= 0 with multiplier mu.

    ``sqrt(mu^2 + h^2 + eps) - (mu - h)``, i.e. phi(a, b) = sqrt(a^2 + b^2 + eps)
    - (a + b) at (a, b) = (mu, -h) (AutoGenU's form, eps not squared). For eps
    -> 0 it vanishes iff mu >= 0, h <= 0 and mu h = 0.
    """
    return sp.sqrt(mu**2 + h**2 + sp.Float(eps)) - (mu - h)


def _parse_constraints(
    constraints: object, allowed: set[sp.Symbol], text: str
) -> tuple[sp.Expr, ...]:
    if constraints is None:
        return ()
    if isinstance(constraints, sp.MatrixBase):
        if 1 not in constraints.shape and constraints.shape != (0, 0):
            raise ProblemDefinitionError(
                f"constraints must be a list or a column of scalar expressions, got a matrix "
                f"of shape {constraints.shape}"
            )
        items = list(constraints)
    elif isinstance(constraints, Iterable) and not isinstance(constraints, str | bytes):
        items = list(constraints)
    else:
        raise ProblemDefinitionError(
            "constraints must be a list of scalar SymPy expressions h(t, x, u, p) <= 0, "
            f"got {type(constraints).__name__}"
        )
    parsed = []
    for k, item in enumerate(items):
        if isinstance(item, sp.MatrixBase | list | tuple):
            shape = item.shape if isinstance(item, sp.MatrixBase) else (len(item),)
            raise ProblemDefinitionError(
                f"constraints[{k}] must be a scalar expression h <= 0, got a {type(item).__name__} "
                f"of shape {shape}; give one list entry per constraint"
            )
        if isinstance(item, sp.core.relational.Relational | bool):
            raise ProblemDefinitionError(
                f"constraints[{k}] = {item!r} is a relation; give the expression h of h <= 0 "
                "(e.g. x - 1 for x <= 1)"
            )
        expr = _as_expression(f"constraints[{k}]", item)
        _check_symbols(f"constraints[{k}]", expr, allowed, text)
        parsed.append(expr)
    return tuple(parsed)


def _parse_epsilon(value: object, n_rows: int, names: Sequence[str]) -> tuple[float, ...]:
    if isinstance(value, int | float) and not isinstance(value, bool):
        eps = [float(value)] * n_rows
    elif isinstance(value, Sequence) and not isinstance(value, str | bytes):
        if len(value) != n_rows:
            order = ", ".join(names) if names else "none"
            raise ProblemDefinitionError(
                f"fb_epsilon has {len(value)} entries but the problem has {n_rows} "
                f"FB constraint rows ({order}); give one float for all rows or one per row"
            )
        try:
            eps = [float(v) for v in value]
        except (TypeError, ValueError) as exc:
            raise ProblemDefinitionError(
                f"fb_epsilon must be a number or a sequence of numbers, got {value!r}"
            ) from exc
    else:
        raise ProblemDefinitionError(
            f"fb_epsilon must be a number or a sequence of numbers, got {value!r}"
        )
    for k, e in enumerate(eps):
        if not (math.isfinite(e) and e > 0.0):
            raise ProblemDefinitionError(
                f"fb_epsilon must be positive and finite (entry {k}, {names[k]}: {e}); it "
                "smooths the FB function, whose root is mu h = -eps / 2"
            )
    return tuple(eps)


class OCP:
    """A continuous-time optimal control problem stated with SymPy.

    Args:
        state: the n_x state symbols x (sequence or column matrix of Symbols).
        input: the n_u input symbols u.
        params: the n_p parameter symbols p (values supplied at every solver
            call, e.g. a reference, an obstacle position); may be empty.
        dynamics: f(x, u, p, t), n_x expressions (SymPy Matrix or sequence).
        stage_cost: L(x, u, p, t), a scalar expression.
        terminal_cost: phi(x, p, t), a scalar expression; it must not depend on u.
        time: optional Symbol for time-varying problems. Inside the horizon it
            takes the stage time t + tau; in the terminal cost it is t + T.
        input_bounds: optional list with one ``(lo, hi)`` or ``None`` per input,
            imposed by AutoGenU's dummy-input construction or as FB
            constraints, see ``bound_method`` (and the module docs).
        dummy_weight: weight of the linear reward ``-dummy_weight * v_j`` on
            each dummy input (AutoGenU's "dummy weight"; 0.1 in its examples).
            Must be positive.
        constraints: optional list of scalar expressions h_c(x, u, p, t), each
            imposed as ``h_c <= 0`` by the semi-smooth Fischer-Burmeister
            function (see module docs).
        fb_epsilon: FB smoothing eps > 0 (AutoGenU's ``fb_eps``; 0.01 in its
            mobile-robot example): one float for every FB row, or a sequence
            with one entry per row in the order of :meth:`inequality_constraints`
            (the user's constraints, then lower and upper row of each
            FB-imposed bound).
        bound_method: ``"dummy"`` (default, AutoGenU's dummy inputs) or
            ``"fb"``: every input bound becomes the two FB constraints
            ``lo_j - u_j <= 0`` and ``u_j - hi_j <= 0``, appended after
            ``constraints``; no dummy inputs are used.
        name: a short name used in generated code and messages.
        precompute_parameter_terms: single shooting computes the subexpressions
            of the stage gradients that depend on the stage time and the
            parameters alone once per stage and step, instead of in each of the
            kmax + 3 sweeps of a step (``stage_parameters``, docs/explanation/solver.md). It
            pays where those terms are a large share of the kernel: 17 % of a
            slotted formation OCP's update, whose body shapes and covariances
            are parameters, and 1 % of the paper's formation OCP. Results may
            move in their last bits (LLVM can fuse multiply-adds across the cut
            in the whole kernel, not in its parts), so it is off by default.

    Attributes:
        input_bounds: the bounds imposed by dummy inputs (empty with
            ``bound_method="fb"``); ``n_bounds`` counts these.
        fb_input_bounds: the bounds imposed as FB constraints (empty with
            ``bound_method="dummy"``).
        constraints: the user's constraint expressions h_c (<= 0).
        fb_epsilon: one eps per FB row (``n_constraints`` entries).

    Raises:
        ProblemDefinitionError: dimension mismatch, a free symbol that is neither
            state, input, parameter nor time, a terminal cost that depends on
            the input, bounds with lo >= hi, a non-positive dummy weight, a
            non-scalar constraint, a non-positive or wrongly sized fb_epsilon,
            or an unknown bound_method.

    Examples:
        An integrator x' = u with L = (x^2 + u^2)/2 and phi = x^2/2, whose Riccati
        solution is P = 1 for every horizon, so the optimal feedback is u = -x:

        >>> import sympy as sp
        >>> import ccmpc
        >>> x, u = sp.symbols("x u")
        >>> ocp = ccmpc.OCP([x], [u], [], [u], (x**2 + u**2) / 2, x**2 / 2, name="integrator")
        >>> ocp.n_x, ocp.n_u, ocp.n_p
        (1, 1, 0)
        >>> bounded = ccmpc.OCP([x], [u], [], [u], (x**2 + u**2) / 2, x**2 / 2,
        ...                    input_bounds=[(-0.5, 0.5)], name="bounded_integrator")
        >>> bounded.n_bounds
        1
    """

    def __init__(
        self,
        state: object,
        input: object,
        params: object,
        dynamics: object,
        stage_cost: object,
        terminal_cost: object,
        *,
        time: sp.Symbol | None = None,
        input_bounds: Sequence[tuple[float, float] | None] | None = None,
        dummy_weight: float = 0.1,
        constraints: Sequence[object] | None = None,
        fb_epsilon: float | Sequence[float] = 0.01,
        bound_method: str = "dummy",
        name: str = "ocp",
        precompute_parameter_terms: bool = False,
    ) -> None:
        # long, but only validation: every argument checked with a message naming it
        self.state = _as_symbol_list("state", state, allow_empty=False)
        self.input = _as_symbol_list("input", input, allow_empty=False)
        self.params = _as_symbol_list("params", params, allow_empty=True)
        if time is not None and not isinstance(time, sp.Symbol):
            raise ProblemDefinitionError(f"time must be a SymPy Symbol or None, got {time!r}")
        self.time = time
        groups = [*self.state, *self.input, *self.params, *([time] if time is not None else [])]
        if len(set(groups)) != len(groups):
            raise ProblemDefinitionError(
                "a symbol appears in more than one of state, input, params and time"
            )

        if isinstance(dynamics, sp.MatrixBase) or (
            isinstance(dynamics, Iterable) and not isinstance(dynamics, str | bytes)
        ):
            f_items = list(dynamics)
        else:
            raise ProblemDefinitionError(
                "dynamics must be a SymPy Matrix or a sequence with one expression per state"
            )
        if len(f_items) != len(self.state):
            raise ProblemDefinitionError(
                f"dynamics has {len(f_items)} entries but the state has {len(self.state)}"
            )
        self.dynamics = tuple(_as_expression(f"dynamics[{k}]", e) for k, e in enumerate(f_items))
        self.stage_cost = _as_expression("stage_cost", stage_cost)
        self.terminal_cost = _as_expression("terminal_cost", terminal_cost)

        allowed = set(groups)
        text = "state, input, params or time"
        for k, expr in enumerate(self.dynamics):
            _check_symbols(f"dynamics[{k}]", expr, allowed, text)
        _check_symbols("stage_cost", self.stage_cost, allowed, text)
        terminal_allowed = allowed - set(self.input)
        used_inputs = self.terminal_cost.free_symbols & set(self.input)
        if used_inputs:
            names = ", ".join(sorted(str(s) for s in used_inputs))
            raise ProblemDefinitionError(
                f"terminal_cost depends on the input(s) {names}; it may use only the "
                "state, params and time"
            )
        _check_symbols("terminal_cost", self.terminal_cost, terminal_allowed, text)

        self.constraints = _parse_constraints(constraints, allowed, text)
        if bound_method not in BOUND_METHODS:
            raise ProblemDefinitionError(
                f"bound_method must be one of {', '.join(map(repr, BOUND_METHODS))}, "
                f"got {bound_method!r}"
            )
        self.bound_method = bound_method
        bounds = _parse_bounds(input_bounds, len(self.input))
        self.input_bounds = bounds if bound_method == "dummy" else ()
        self.fb_input_bounds = bounds if bound_method == "fb" else ()
        row_names = [f"constraints[{k}]" for k in range(len(self.constraints))]
        for b in self.fb_input_bounds:
            row_names += [
                f"lower bound of {self.input[b.index]}",
                f"upper bound of {self.input[b.index]}",
            ]
        self.fb_epsilon = _parse_epsilon(fb_epsilon, len(row_names), row_names)
        dummy_weight = float(dummy_weight)
        if not (math.isfinite(dummy_weight) and dummy_weight > 0.0):
            raise ProblemDefinitionError(f"dummy_weight must be positive, got {dummy_weight}")
        self.dummy_weight = dummy_weight
        if not isinstance(name, str) or not name:
            raise ProblemDefinitionError("name must be a non-empty string")
        self.name = name
        if not isinstance(precompute_parameter_terms, bool):
            raise ProblemDefinitionError(
                f"precompute_parameter_terms must be True or False, got "
                f"{precompute_parameter_terms!r}"
            )
        self.precompute_parameter_terms = precompute_parameter_terms

    # ----------------------------------------------------------------- sizes
    @property
    def n_x(self) -> int:
        """Number of states."""
        return len(self.state)

    @property
    def n_u(self) -> int:
        """Number of (real) inputs."""
        return len(self.input)

    @property
    def n_p(self) -> int:
        """Number of parameters."""
        return len(self.params)

    @property
    def n_bounds(self) -> int:
        """Number of dummy-input bounds NB (each adds a dummy input and a multiplier)."""
        return len(self.input_bounds)

    @property
    def n_constraints(self) -> int:
        """Number of FB constraint rows NC: the user's, then two per FB-imposed bound."""
        return len(self.constraints) + 2 * len(self.fb_input_bounds)

    @property
    def n_uc(self) -> int:
        """NUC = NU + NC, the size of the [u, mu_c] block of a stage."""
        return self.n_u + self.n_constraints

    @property
    def n_stage(self) -> int:
        """Size NZ = NUC + 2 NB of one stage's decision vector z = [u, mu_c, v, mu_b]."""
        return self.n_uc + 2 * self.n_bounds

    # ---------------------------------------------------------- derived forms
    def stage_symbols(self) -> tuple[tuple[sp.Symbol, ...], tuple[sp.Symbol, ...]]:
        """Symbols for the dummy inputs v and the multipliers mu of the bounds."""
        v = tuple(sp.Symbol(f"_ccmpc_v{b.index}") for b in self.input_bounds)
        mu = tuple(sp.Symbol(f"_ccmpc_mu{b.index}") for b in self.input_bounds)
        return v, mu

    def constraint_symbols(self) -> tuple[sp.Symbol, ...]:
        """Symbols for the multipliers mu_c of the FB constraint rows (NC of them)."""
        return tuple(sp.Symbol(f"_ccmpc_muc{k}") for k in range(self.n_constraints))

    def inequality_constraints(self) -> tuple[sp.Expr, ...]:
        """All NC constraint expressions h_c (<= 0), in the order of the mu_c block.

        The user's ``constraints`` first, then for each FB-imposed bound on u_j
        the rows ``lo_j - u_j`` and ``u_j - hi_j``.
        """
        rows = list(self.constraints)
        for bound in self.fb_input_bounds:
            u = self.input[bound.index]
            rows += [sp.Float(bound.lower) - u, u - sp.Float(bound.upper)]
        return tuple(rows)

    def fb_rows(self) -> tuple[sp.Expr, ...]:
        """The NC residual rows FB(mu_c, -h_c) (see :func:`fischer_burmeister`)."""
        return tuple(
            fischer_burmeister(m, h, eps)
            for m, h, eps in zip(
                self.constraint_symbols(),
                self.inequality_constraints(),
                self.fb_epsilon,
                strict=True,
            )
        )

    def costate_symbols(self) -> tuple[sp.Symbol, ...]:
        """Symbols for the costate lambda (one per state)."""
        return tuple(sp.Symbol(f"_ccmpc_lam{k}") for k in range(self.n_x))

    def hamiltonian(self) -> sp.Expr:
        """H = L + lambda^T f + sum_c mu_c h_c + sum_j mu_j C_j - dummy_weight sum_j v_j.

        h_c are the FB constraints (:meth:`inequality_constraints`) and
        C_j = (u_j - lo_j)(u_j - hi_j) + v_j^2 the dummy-input bound rows (AutoGenU).
        """
        v, mu = self.stage_symbols()
        lam = self.costate_symbols()
        H = self.stage_cost + sum(
            (lk * fk for lk, fk in zip(lam, self.dynamics, strict=True)), sp.Integer(0)
        )
        for muc, hc in zip(self.constraint_symbols(), self.inequality_constraints(), strict=True):
            H += muc * hc
        for bound, vj, muj in zip(self.input_bounds, v, mu, strict=True):
            u = self.input[bound.index]
            C = (u - sp.Float(bound.lower)) * (u - sp.Float(bound.upper)) + vj**2
            H += muj * C - sp.Float(self.dummy_weight) * vj
        return H

    def cache_key(self) -> str:
        """A hash of the whole problem statement (SHA-256 hex digest), computed once."""
        cached = getattr(self, "_cache_key", None)
        if cached is not None and hasattr(self, "_statement_size"):
            return cached
        parts = [
            self.name,
            sp.srepr(self.state),
            sp.srepr(self.input),
            sp.srepr(self.params),
            sp.srepr(self.time),
            sp.srepr(self.dynamics),
            sp.srepr(self.stage_cost),
            sp.srepr(self.terminal_cost),
            repr(self.input_bounds),
            repr(self.dummy_weight),
            sp.srepr(self.constraints),
            repr(self.fb_input_bounds),
            repr(self.fb_epsilon),
            self.bound_method,
            repr(self.precompute_parameter_terms),
        ]
        statement = "\n".join(parts)
        self._statement_size = len(statement)
        self._cache_key = hashlib.sha256(statement.encode()).hexdigest()
        return self._cache_key

    @property
    def statement_size(self) -> int:
        """Characters of the problem statement that :meth:`cache_key` hashes: a
        measure of the problem's size (the compile-time estimate of
        :mod:`ccmpc.ocp.progress` reads it)."""
        self.cache_key()
        return self._statement_size

    def __repr__(self) -> str:
        return (
            f"OCP(name={self.name!r}, n_x={self.n_x}, n_u={self.n_u}, n_p={self.n_p}, "
            f"n_bounds={self.n_bounds}, n_constraints={self.n_constraints}, "
            f"bound_method={self.bound_method!r}, time_varying={self.time is not None})"
        )
