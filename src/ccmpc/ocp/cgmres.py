"""The C/GMRES solver (Ohtsuka 2004), single shooting, as AutoGenU implements it.

Each sampling instant does one continuation step instead of an iterative
optimisation: the time derivative dU/dt of the input sequence is chosen so that
the optimality residual F(U, x, t) decays as dF/dt = -zeta F. The linear
system for dU/dt is solved by GMRES with forward-difference products
(step ``fd_epsilon``), warm-started with the previous dU/dt, and
``U += T_s dU/dt``. The state derivative it needs comes from the model
(x + h f(x, u0)), never from differencing measurements.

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
"""

from __future__ import annotations

import math

import numpy as np

from ccmpc.errors import InvalidArgumentError, ProblemDefinitionError, SolverError
from ccmpc.ocp.codegen import CompiledOCP, compile_ocp
from ccmpc.ocp.problem import OCP

__all__ = ["CGMRES"]

_ADVICE = (
    "try a smaller sampling time, zeta about 1/sampling_time, a smaller kmax "
    "(5-10) if the cost has barrier terms, or a better initial guess"
)


def _positive(name: str, value: float) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError) as exc:
        raise ProblemDefinitionError(f"{name} must be a number, got {value!r}") from exc
    if not (math.isfinite(value) and value > 0.0):
        raise ProblemDefinitionError(f"{name} must be positive and finite, got {value}")
    return value


def _positive_int(name: str, value: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ProblemDefinitionError(f"{name} must be a positive integer, got {value!r}")
    if value < 1:
        raise ProblemDefinitionError(f"{name} must be a positive integer, got {value}")
    return int(value)


class CGMRES:
    """Continuation/GMRES nonlinear MPC solver for an :class:`~ccmpc.ocp.OCP`.

    Args:
        ocp: the problem (an :class:`OCP`, or a :class:`CompiledOCP` to share
            generated kernels between solvers).
        horizon: final horizon length T_f (s), > 0.
        steps: number of discretisation stages N over the horizon, >= 1.
        sampling_time: controller period T_s (s), > 0; also the Euler step of
            the continuation U += T_s dU/dt.
        zeta: stabilisation gain of dF/dt = -zeta F (1/s). Keep
            ``zeta * sampling_time <= 1``; zeta = 1/T_s is the usual choice.
        kmax: GMRES iterations per update (>= 1; clipped to N * n_stage). A
            tuning value: see the module notes on barrier terms.
        alpha: horizon growth rate (1/s): T(t) = T_f (1 - exp(-alpha (t - t0)))
            if alpha > 0, fixed T_f if alpha = 0 (AutoGenU's convention).
        fd_epsilon: forward-difference step h for the Jacobian products.
        max_residual: ||F|| above which :meth:`update` raises SolverError
            (divergence guard).
        max_abs_solution: |U| entries above which :meth:`update` raises
            SolverError (exploding input guard).
        condense_bounds: eliminate the dummy inputs and multipliers of the
            input bounds from the GMRES system (default). GMRES then works on
            the N * n_u inputs alone (the exact step is identical, the vectors
            are shorter). Off by default: with a truncated GMRES run (kmax <
            dimension) the two systems regularise differently, and on the
            cart-pole swing-up the saddle-point system of AutoGenU in
            [u, v, mu] was the more robust one (measured, see docs/solver.md).
        warm_start: start GMRES from the previous dU/dt (Ohtsuka, AutoGenU). With
            False GMRES starts from zero each step, which forgets a wrong
            direction instead of carrying it on (useful under measurement noise).
        min_dummy: lower clip on the dummy inputs after each update (0 = off,
            AutoGenU's behaviour). v = 0 is the singular point of the
            dummy-input construction.
        cache_dir: where generated code is cached (see :mod:`ccmpc.ocp.codegen`).

    Raises:
        ProblemDefinitionError: non-positive horizon, steps, sampling time, zeta,
            kmax or fd_epsilon, negative alpha, or zeta * sampling_time > 1.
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
        fd_epsilon: float = 1e-8,
        max_residual: float = 1e8,
        max_abs_solution: float = 1e8,
        condense_bounds: bool = False,
        min_dummy: float = 0.0,
        warm_start: bool = True,
        cache_dir: str | None = None,
    ) -> None:
        self.horizon = _positive("horizon", horizon)
        self.steps = _positive_int("steps", steps)
        self.sampling_time = _positive("sampling_time", sampling_time)
        self.zeta = _positive("zeta", zeta)
        kmax = _positive_int("kmax", kmax)
        alpha = float(alpha)
        if not (math.isfinite(alpha) and alpha >= 0.0):
            raise ProblemDefinitionError(f"alpha must be >= 0 and finite, got {alpha}")
        self.alpha = alpha
        self.fd_epsilon = _positive("fd_epsilon", fd_epsilon)
        self.max_residual = _positive("max_residual", max_residual)
        self.max_abs_solution = _positive("max_abs_solution", max_abs_solution)
        self.min_dummy = float(min_dummy)
        self.warm_start = bool(warm_start)
        if not (math.isfinite(self.min_dummy) and self.min_dummy >= 0.0):
            raise ProblemDefinitionError(f"min_dummy must be >= 0, got {min_dummy}")
        if self.zeta * self.sampling_time > 1.0 + 1e-12:
            raise ProblemDefinitionError(
                f"zeta * sampling_time = {self.zeta * self.sampling_time:g} > 1: the residual "
                "dynamics F <- (1 - zeta Ts) F would overshoot; use zeta <= 1/sampling_time"
            )
        self.compiled = compile_ocp(ocp, cache_dir=cache_dir)
        self.ocp = self.compiled.ocp
        n_z = self.compiled.n_stage
        dim = self.steps * n_z
        self.condense_bounds = bool(condense_bounds) and self.ocp.n_bounds > 0
        gmres_dim = self.steps * self.compiled.n_u if self.condense_bounds else dim
        self.kmax = min(kmax, gmres_dim)
        nb = self.ocp.n_bounds
        self._rwork = np.zeros((5, self.steps * self.compiled.n_u))
        self._bder = np.zeros((4, max(self.steps * nb, 1)))
        self._bbuf = np.zeros((4, max(nb, 1)))
        self._dim = dim
        self._z = np.zeros(dim)
        self._dz = np.zeros(dim)
        self._work = np.zeros((6, dim))
        self._states = np.zeros((self.steps + 1, self.compiled.n_x))
        self._lam = np.zeros(self.compiled.n_x)
        self._fbuf = np.zeros(self.compiled.n_x)
        self._hxbuf = np.zeros(self.compiled.n_x)
        self._xdot = np.zeros(self.compiled.n_x)
        self._xh = np.zeros(self.compiled.n_x)
        kdim = max(self.kmax, n_z)
        self._basis = np.zeros((kdim + 1, max(dim, n_z)))
        self._hess = np.zeros((kdim + 1, kdim))
        self._cos = np.zeros(kdim)
        self._sin = np.zeros(kdim)
        self._g = np.zeros(kdim + 1)
        self._y = np.zeros(kdim)
        self._t0: float | None = None
        self._residual = math.nan
        self._gmres_residual = math.nan
        self._initial_residual = math.nan

    # ------------------------------------------------------------ validation
    def _vector(self, name: str, value: object, size: int) -> np.ndarray:
        try:
            arr = np.ascontiguousarray(value, dtype=np.float64).reshape(-1)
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

    def _checked(self, what: str, t: float, x: object, params: object):
        """(t, x, p) validated, after checking that the solver was initialised."""
        if self._t0 is None:
            raise SolverError(f"call initialize(t0, x0, params) before {what}()")
        x = self._vector("x", x, self.compiled.n_x)
        p = self._vector("params", params, self.compiled.n_p)
        return float(t), x, p

    # -------------------------------------------------------------- the API
    def initialize(
        self,
        t0: float,
        x0: object,
        params: object = (),
        *,
        u_guess: object | None = None,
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
        zs = np.concatenate([u, v, mu])
        residual, iterations = comp.module.zero_horizon_newton(
            t0,
            x0,
            zs,
            p,
            self.fd_epsilon,
            float(tol),
            int(max_iter),
            self._lam,
            self._hxbuf,
            self._basis,
            self._hess,
            self._cos,
            self._sin,
            self._g,
            self._y,
        )
        if not (math.isfinite(residual) and residual <= max(tol, 1e3 * tol)) or not np.all(
            np.isfinite(zs)
        ):
            raise SolverError(
                f"zero-horizon Newton for '{self.ocp.name}' stopped at residual {residual:.3g} "
                f"after {iterations} iterations (tolerance {tol:g}); give a better u_guess or "
                "make the stage cost strictly convex in the input"
            )
        self._z[:] = np.tile(zs, self.steps)
        self._dz[:] = 0.0
        self._t0 = t0
        self._initial_residual = float(residual)
        self._residual = float(residual)
        return float(residual)

    def update(self, t: float, x: object, params: object = ()) -> np.ndarray:
        """One continuation step at time t and measured/estimated state x.

        Returns:
            The input u(t) to apply (n_u,), the first stage of the updated sequence.

        Raises:
            SolverError: non-finite or diverging residual, or an exploding input;
                the solver state is left as it was before the call.
            InvalidArgumentError: wrong shapes or non-finite x or params.
        """
        comp = self.compiled
        t, x, p = self._checked("update", t, x, params)
        if not self.warm_start:
            self._dz[:] = 0.0
        status, residual, gres = self._step(t, x, p, self.sampling_time, self.zeta, False)
        if status != 0:
            raise SolverError(self._failure_message(status, residual, t))
        self._residual = float(residual)
        self._gmres_residual = float(gres)
        return self._z[: comp.n_u].copy()

    def refine(
        self, t: float, x: object, params: object = (), *, iterations: int = 10, tol: float = 1e-8
    ) -> float:
        """Newton-GMRES iterations on the full-horizon F(U, x, t) = 0 at fixed (t, x).

        Useful right after :meth:`initialize` with alpha = 0, whose zero-horizon
        solution is far from optimal for the full horizon: a few iterations
        bring ||F|| down before the first continuation step. Each iteration
        costs about one update. Returns the residual norm before the last
        iteration (or the one that met ``tol``).

        Raises:
            SolverError: as :meth:`update`.
        """
        t, x, p = self._checked("refine", t, x, params)
        residual = math.inf
        for _ in range(int(iterations)):
            self._dz[:] = 0.0
            status, residual, _ = self._step(t, x, p, 1.0, 1.0, True)
            if status != 0:
                self._dz[:] = 0.0
                raise SolverError(self._failure_message(status, residual, t))
            if residual <= tol:
                break
        self._dz[:] = 0.0
        self._residual = float(residual)
        return float(residual)

    def _step(self, t, x, p, sampling_time, zeta, newton):
        """One kernel call; returns (status, residual, GMRES residual)."""
        comp = self.compiled
        common_tail = (
            self._states,
            self._lam,
            self._fbuf,
            self._hxbuf,
            self._xdot,
            self._xh,
            self._basis,
            self._hess,
            self._cos,
            self._sin,
            self._g,
            self._y,
        )
        settings = (
            self.fd_epsilon,
            self.kmax,
            self.max_residual,
            self.max_abs_solution,
            self.min_dummy,
            newton,
        )
        if self.condense_bounds:
            return comp.module.continuation_step_condensed(
                t,
                t - self._t0,
                x,
                p,
                self._z,
                self._dz,
                comp.bounded,
                self.steps,
                self.horizon,
                self.alpha,
                sampling_time,
                zeta,
                *settings,
                self._work,
                self._rwork,
                self._bder,
                self._bbuf,
                *common_tail,
            )
        return comp.module.continuation_step(
            t,
            t - self._t0,
            x,
            p,
            self._z,
            self._dz,
            self.steps,
            self.horizon,
            self.alpha,
            sampling_time,
            zeta,
            *settings,
            self._work,
            *common_tail,
        )

    def _failure_message(self, status: int, residual: float, t: float) -> str:
        what = {
            1: f"the optimality residual is not finite ({residual})",
            2: f"the optimality residual {residual:.3g} exceeds max_residual "
            f"{self.max_residual:.3g} (diverging)",
            3: "the updated input sequence is not finite",
            4: f"the updated input sequence exceeds max_abs_solution {self.max_abs_solution:.3g}",
        }.get(status, f"unknown status {status}")
        return f"C/GMRES failed at t = {t:.4f} s for '{self.ocp.name}': {what}; {_ADVICE}"

    # ------------------------------------------------------------ read-outs
    @property
    def residual_norm(self) -> float:
        """||F(U, x, t)|| at the start of the last update (before U moved), or
        after :meth:`initialize` the zero-horizon residual."""
        return self._residual

    @property
    def gmres_residual(self) -> float:
        """GMRES's own residual estimate for dU/dt at the last update."""
        return self._gmres_residual

    @property
    def inputs(self) -> np.ndarray:
        """Current input sequence, (N, n_u) (a copy)."""
        z = self._z.reshape(self.steps, self.compiled.n_stage)
        return z[:, : self.compiled.n_u].copy()

    @property
    def dummy_inputs(self) -> np.ndarray:
        """Dummy inputs v of the bounded inputs, (N, n_bounds)."""
        z = self._z.reshape(self.steps, self.compiled.n_stage)
        nu, nb = self.compiled.n_u, self.ocp.n_bounds
        return z[:, nu : nu + nb].copy()

    @property
    def multipliers(self) -> np.ndarray:
        """Multipliers mu of the bound rows, (N, n_bounds)."""
        z = self._z.reshape(self.steps, self.compiled.n_stage)
        nu, nb = self.compiled.n_u, self.ocp.n_bounds
        return z[:, nu + nb :].copy()

    @property
    def solution(self) -> np.ndarray:
        """The whole decision sequence z = [u, v, mu] per stage, (N, n_stage) (a copy)."""
        return self._z.reshape(self.steps, self.compiled.n_stage).copy()

    def horizon_at(self, t: float) -> float:
        """Horizon length T(t) (s)."""
        if self._t0 is None:
            raise SolverError("call initialize() first")
        if self.alpha > 0.0:
            return self.horizon * (1.0 - math.exp(-self.alpha * (float(t) - self._t0)))
        return self.horizon

    def predicted_states(self, t: float, x: object, params: object = ()) -> np.ndarray:
        """States predicted over the horizon from x along the current inputs, (N+1, n_x)."""
        comp = self.compiled
        t, x, p = self._checked("predicted_states", t, x, params)
        states = np.zeros((self.steps + 1, comp.n_x))
        comp.module.predict(
            t,
            t - self._t0,
            x,
            p,
            self._z,
            self.steps,
            self.horizon,
            self.alpha,
            states,
            self._fbuf,
        )
        return states

    def optimality_residual(self, t: float, x: object, params: object = ()) -> np.ndarray:
        """F(U, x, t) for the current U, (N, n_stage) (one extra evaluation)."""
        comp = self.compiled
        t, x, p = self._checked("optimality_residual", t, x, params)
        F = np.zeros(self._dim)
        comp.module.evaluate_residual(
            t,
            t - self._t0,
            x,
            p,
            self._z,
            self.steps,
            self.horizon,
            self.alpha,
            self._states,
            self._lam,
            self._fbuf,
            self._hxbuf,
            F,
        )
        return F.reshape(self.steps, comp.n_stage)

    def set_solution(self, z: object) -> None:
        """Replace the decision sequence (N, n_stage) and reset dU/dt (warm start)."""
        arr = self._vector("z", z, self._dim)
        self._z[:] = arr
        self._dz[:] = 0.0

    def __repr__(self) -> str:
        return (
            f"CGMRES({self.ocp.name!r}, horizon={self.horizon}, steps={self.steps}, "
            f"sampling_time={self.sampling_time}, zeta={self.zeta}, kmax={self.kmax}, "
            f"alpha={self.alpha})"
        )
