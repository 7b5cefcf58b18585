"""Symbolic statement of a continuous-time optimal control problem (OCP).

An :class:`OCP` is stated once, with SymPy::

    minimise  phi(x(t+T), t+T) + integral_t^{t+T} L(x, u, p, tau) dtau
    subject to dx/dtau = f(x, u, p, tau),   lo_j <= u_j <= hi_j  (optional)

Everything the C/GMRES method needs (the Hamiltonian's derivatives, the bound
rows, the terminal gradient) is derived from this statement by the machine in
:mod:`ccmpc.ocp.codegen`; nothing is typed in by hand.

Input bounds are handled as AutoGenU does: for each bounded input u_j a dummy
input v_j and a multiplier mu_j are appended to the stage's decision vector,
the equality ``(u_j - lo_j)(u_j - hi_j) + v_j^2 = 0`` is imposed, and the stage
cost receives ``-dummy_weight * v_j`` (a small linear reward that selects the
interior root, v_j > 0). An AutoGenU problem therefore ports line by line.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import sympy as sp

from ccmpc.errors import ProblemDefinitionError

__all__ = ["OCP", "InputBound"]


@dataclass(frozen=True)
class InputBound:
    """Box bound ``lower <= u[index] <= upper`` on one input (units of that input)."""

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
            imposed by AutoGenU's dummy-input construction (see module docs).
        dummy_weight: weight of the linear reward ``-dummy_weight * v_j`` on
            each dummy input (AutoGenU's "dummy weight"; 0.1 in its examples).
            Must be positive.
        name: a short name used in generated code and messages.

    Raises:
        ProblemDefinitionError: dimension mismatch, a free symbol that is neither
            state, input, parameter nor time, a terminal cost that depends on
            the input, bounds with lo >= hi, or a non-positive dummy weight.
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
        name: str = "ocp",
    ) -> None:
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

        self.input_bounds = _parse_bounds(input_bounds, len(self.input))
        dummy_weight = float(dummy_weight)
        if not (math.isfinite(dummy_weight) and dummy_weight > 0.0):
            raise ProblemDefinitionError(f"dummy_weight must be positive, got {dummy_weight}")
        self.dummy_weight = dummy_weight
        if not isinstance(name, str) or not name:
            raise ProblemDefinitionError("name must be a non-empty string")
        self.name = name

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
        """Number of bounded inputs (each adds a dummy input and a multiplier)."""
        return len(self.input_bounds)

    @property
    def n_stage(self) -> int:
        """Size of one stage's decision vector z = [u, v (dummies), mu (multipliers)]."""
        return self.n_u + 2 * self.n_bounds

    # ---------------------------------------------------------- derived forms
    def stage_symbols(self) -> tuple[tuple[sp.Symbol, ...], tuple[sp.Symbol, ...]]:
        """Symbols for the dummy inputs v and the multipliers mu of the bounds."""
        v = tuple(sp.Symbol(f"_ccmpc_v{b.index}") for b in self.input_bounds)
        mu = tuple(sp.Symbol(f"_ccmpc_mu{b.index}") for b in self.input_bounds)
        return v, mu

    def costate_symbols(self) -> tuple[sp.Symbol, ...]:
        """Symbols for the costate lambda (one per state)."""
        return tuple(sp.Symbol(f"_ccmpc_lam{k}") for k in range(self.n_x))

    def hamiltonian(self) -> sp.Expr:
        """H = L + lambda^T f + sum_j mu_j C_j - dummy_weight sum_j v_j.

        C_j = (u_j - lo_j)(u_j - hi_j) + v_j^2 are the bound rows (AutoGenU).
        """
        v, mu = self.stage_symbols()
        lam = self.costate_symbols()
        H = self.stage_cost + sum(
            (lk * fk for lk, fk in zip(lam, self.dynamics, strict=True)), sp.Integer(0)
        )
        for bound, vj, muj in zip(self.input_bounds, v, mu, strict=True):
            u = self.input[bound.index]
            C = (u - sp.Float(bound.lower)) * (u - sp.Float(bound.upper)) + vj**2
            H += muj * C - sp.Float(self.dummy_weight) * vj
        return H

    def cache_key(self) -> str:
        """A hash of the whole problem statement (SHA-256 hex digest), computed once."""
        cached = getattr(self, "_cache_key", None)
        if cached is not None:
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
        ]
        self._cache_key = hashlib.sha256("\n".join(parts).encode()).hexdigest()
        return self._cache_key

    def __repr__(self) -> str:
        return (
            f"OCP(name={self.name!r}, n_x={self.n_x}, n_u={self.n_u}, n_p={self.n_p}, "
            f"n_bounds={self.n_bounds}, time_varying={self.time is not None})"
        )
