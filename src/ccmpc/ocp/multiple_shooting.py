"""Multiple-shooting C/GMRES core (the method of AutoGenU's ``MultipleShootingCGMRESSolver``).

:class:`MultipleShootingCore` owns the arrays of one multiple-shooting solver
and calls the numba kernels of ``_multiple_shooting_template.py`` (generated
per problem by :meth:`CompiledOCP.module_for`). It validates little: the
public front end is :class:`~ccmpc.ocp.cgmres.CGMRES` with
``shooting="multiple"``, which checks arguments and turns status codes into
exceptions.

Unknowns (see the template's docs for the equations):

* ``solution`` (N, NZ): z_i = [u, mu_c, v, mu_b] per stage;
* ``states`` (N+1, NX): row 0 is the measured state of the last call, rows
  1..N the states x_1..x_N (unknowns of their own, not a simulation);
* ``costates`` (N, NX): row i is lam_{i+1}, the costate used by stage i; the
  last row is lam_N, tied to phi_x(x_N).

GMRES works on the [u, mu_c] blocks (N * NUC unknowns); states, costates,
dummy inputs and bound multipliers are condensed out and follow the same
decay dF/dt = -zeta F. ``residual_vector`` returns all of F in the order
[H_z rows of every stage (N * NZ), state rows (N * NX), costate rows (N * NX)].

About 460 lines: the multiple-shooting core's Python side (workspace, validation, views); its
numerics are in the template.
"""

from __future__ import annotations

import math

import numpy as np

from ccmpc.errors import InvalidArgumentError, ProblemDefinitionError
from ccmpc.ocp._arena import Arena
from ccmpc.ocp._checks import positive_int
from ccmpc.ocp._layouts import (
    MS_FLOAT_FIELDS,
    MS_KRYLOV_FIELDS,
    MSSettings,
    MSState,
    MSWorkspace,
    ShootingSettings,
)
from ccmpc.ocp.codegen import CompiledOCP, compile_ocp
from ccmpc.ocp.eager import kernel_array

__all__ = ["MSSettings", "MSState", "MSWorkspace", "MultipleShootingCore"]


def _setting(name: str, value: float, *, low: float, strict: bool, high: float = math.inf) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError) as exc:
        raise ProblemDefinitionError(f"{name} must be a number, got {value!r}") from exc
    ok = math.isfinite(value) and (value > low if strict else value >= low) and value < high
    if not ok:
        bound = f"> {low}" if strict else f">= {low}"
        upper = f" and < {high}" if math.isfinite(high) else ""
        raise ProblemDefinitionError(f"{name} must be finite, {bound}{upper}; got {value}")
    return value


class MultipleShootingCore:
    """Arrays and kernel calls of one multiple-shooting C/GMRES solver.

    Args:
        compiled: the problem (an OCP is compiled on the fly).
        steps: number of stages N -- or a settings namedtuple with the fields of
            :data:`MSSettings` (e.g. the single-shooting core's
            ``ShootingSettings``), which then supplies every setting below.
        horizon: final horizon length T_f (s).
        alpha: horizon growth rate (1/s): T = T_f (1 - exp(-alpha elapsed)); 0 = fixed.
        kmax: GMRES iterations per step (clipped to N * NUC).
        fd_epsilon: forward-difference step h.
        max_residual: ||F|| above which a step is refused (STATUS_DIVERGED).
        max_abs_solution: |entry| of z, x or lam above which a step is refused.
        min_dummy: lower clip of the dummy inputs after a step (0 = off).
        tau: fraction-to-boundary parameter in [0, 1): after a step every v and
            mu_b keeps at least (1 - tau) of its value. A continuation step is
            scaled as a whole to keep it; a Newton step (``newton=True``, as
            :meth:`CGMRES.refine` takes them) is cut per entry: an entry whose
            step would go further stops there, the other unknowns take their
            exact step. 0 turns the rule off.
        project: after a step set each mu_b to w / (2 v) (the solution of its
            own row; w = the problem's dummy weight).
        check_after: measure ||F|| after each step at the predicted next point
            (STAT_RESIDUAL_AFTER; one more residual evaluation), else NaN.
        cache_dir: accepted for symmetry with the single-shooting core and
            ignored (the multiple-shooting module lives beside ``compiled``'s).

    Attributes:
        settings: the settings namedtuple; assigning a new one (e.g. with
            ``settings._replace(max_residual=...)``) takes effect at the next
            step (``n_steps`` cannot change).
    """

    def __init__(
        self,
        compiled: CompiledOCP,
        steps: int | tuple,
        horizon: float | None = None,
        alpha: float = 0.0,
        *,
        kmax: int = 5,
        fd_epsilon: float = 1e-8,
        max_residual: float = 1e8,
        max_abs_solution: float = 1e8,
        min_dummy: float = 1e-3,
        tau: float = 0.995,
        project: bool = False,
        check_after: bool = False,
        cache_dir: object = None,
    ) -> None:
        # long, but only validation and the workspace's allocation
        del cache_dir
        self.compiled = compile_ocp(compiled)
        self.module = mod = self.compiled.module_for("multiple")
        if isinstance(steps, tuple) and hasattr(steps, "n_steps"):
            settings = steps
        else:
            if horizon is None:
                raise ProblemDefinitionError("horizon must be given")
            settings = MSSettings(
                n_steps=steps,
                horizon=horizon,
                alpha=alpha,
                h=fd_epsilon,
                kmax=kmax,
                max_residual=max_residual,
                max_abs=max_abs_solution,
                min_dummy=min_dummy,
                tau=tau,
                dummy_weight=float(self.compiled.ocp.dummy_weight),
                project=project,
                condensed=True,
                check_after=check_after,
            )
        self.steps = n = positive_int("steps", settings.n_steps)
        self.n_x = nx = int(mod.NX)
        self.n_u = int(mod.NU)
        self.n_uc = nuc = int(mod.NUC)
        self.n_bounds = int(mod.NB)
        self.n_stage = nz = int(mod.NZ)
        self.n_p = self.compiled.n_p
        self.dim = n * nuc
        nb = max(self.n_bounds, 1)
        shapes = {
            "z": (n, nz),
            "du": (self.dim,),
            "x": (n + 1, nx),
            "lam": (n, nx),
            "zb": (mod.N_ZB, n, nz),
            "xb": (mod.N_XB, n + 1, nx),
            "lb": (mod.N_LB, n, nx),
            "vb": (mod.N_VB, self.dim),
            "bb": (mod.N_BB, n, nb),
            "bbuf": (4, nb),
            "nb": (mod.N_NB, nx),
            "sb": (n, max(int(mod.NT), 1)),  # shared stage terms (NT per stage)
            "cfg": (mod.N_CFG,),
            "stats": (mod.N_STATS,),
        }
        self._arena = Arena([(name, shapes[name]) for name in MS_FLOAT_FIELDS])
        views = self._arena.views
        views["bb"][:] = 1.0
        views["stats"][:] = np.nan
        self._bidx = np.zeros(nb, dtype=np.int64)
        self._bidx[: self.n_bounds] = self.compiled.bounded
        self._cfg = views["cfg"]
        self._stats = views["stats"]
        self._state = MSState(*(views[f] for f in MSState._fields))
        self._kdim = 0
        self._zero = None  # one-stage single-shooting core for the zero-horizon problem
        self.settings = settings
        self._krylov_arena(self.kmax)
        self._residual_out = np.zeros(n * nz + 2 * n * nx)

    @property
    def settings(self) -> MSSettings | ShootingSettings:
        """The settings namedtuple (see the class docs)."""
        return self._settings

    @settings.setter
    def settings(self, settings: MSSettings | ShootingSettings) -> None:
        mod = self.module
        if positive_int("n_steps", settings.n_steps) != self.steps:
            raise ProblemDefinitionError(
                f"n_steps cannot change after construction ({self.steps} -> {settings.n_steps})"
            )
        cfg = np.zeros(mod.N_CFG)
        cfg[mod.CFG_HORIZON] = _setting("horizon", settings.horizon, low=0.0, strict=True)
        cfg[mod.CFG_ALPHA] = _setting("alpha", settings.alpha, low=0.0, strict=False)
        cfg[mod.CFG_FD_EPSILON] = _setting("fd_epsilon", settings.h, low=0.0, strict=True)
        cfg[mod.CFG_MAX_RESIDUAL] = _setting(
            "max_residual", settings.max_residual, low=0.0, strict=True
        )
        cfg[mod.CFG_MAX_ABS] = _setting("max_abs_solution", settings.max_abs, low=0.0, strict=True)
        cfg[mod.CFG_MIN_DUMMY] = _setting("min_dummy", settings.min_dummy, low=0.0, strict=False)
        cfg[mod.CFG_TAU] = _setting("tau", settings.tau, low=0.0, strict=False, high=1.0)
        cfg[mod.CFG_PROJECT] = 1.0 if settings.project else 0.0
        cfg[mod.CFG_DUMMY_WEIGHT] = float(self.compiled.ocp.dummy_weight)
        cfg[mod.CFG_CHECK_AFTER] = 1.0 if settings.check_after else 0.0
        cfg[mod.CFG_PROJECT_INPUTS] = 1.0 if getattr(settings, "project_inputs", False) else 0.0
        kmax = min(positive_int("kmax", settings.kmax), self.dim)
        self._cfg[:] = cfg
        self.kmax = kmax
        self._settings = settings
        if hasattr(self, "_args"):
            self._ensure_krylov(kmax)

    @property
    def dimension(self) -> int:
        """Number of unknowns GMRES works on (N * NUC)."""
        return self.dim

    def _krylov_arena(self, kmax: int) -> None:
        """(Re)allocate the Krylov arrays for kmax iterations and rebuild the workspace."""
        k = self._kdim = kmax
        shapes = {
            "basis": (k + 1, self.dim),
            "hess": (k + 1, k),
            "rot": (self.module.N_ROT, k + 1),
        }
        self._krylov = Arena([(name, shapes[name]) for name in MS_KRYLOV_FIELDS])
        views = {**self._arena.views, **self._krylov.views, "bidx": self._bidx}
        self._ws = MSWorkspace(*(views[f] for f in MSWorkspace._fields))
        # the kernels' arguments: cfg, the state's arrays, the workspace's, stats
        self._args = (self._cfg, *self._state, *self._ws, self._stats)

    def _one_stage_core(self):
        """A one-stage single-shooting core for the zero-horizon problem, with the
        current settings."""
        from ccmpc.ocp.single_shooting import ShootingSettings, SingleShootingCore

        s = self.settings
        one_stage = ShootingSettings(
            n_steps=1,
            horizon=s.horizon,
            alpha=s.alpha,
            h=s.h,
            kmax=self.n_stage,
            max_residual=s.max_residual,
            max_abs=s.max_abs,
            min_dummy=s.min_dummy,
            tau=s.tau,
            dummy_weight=float(self.compiled.ocp.dummy_weight),
            project=False,
            condensed=False,
            check_after=False,
        )
        return SingleShootingCore(self.compiled, one_stage)

    def entry_point_calls(self) -> list[tuple[object, tuple]]:
        """As :meth:`SingleShootingCore.entry_point_calls`: every generated entry point
        the methods below call (the zero-horizon Newton's in the single-shooting
        module too), with arguments of the types they pass."""
        m, a = self.module, self._args
        x = np.zeros(self.n_x)
        p = np.zeros(self.n_p)
        zero = self._zero if self._zero is not None else self._one_stage_core()
        zero_horizon = [c for c in zero.entry_point_calls() if c[0] is zero.module.run_zero_horizon]
        return [
            *zero_horizon,
            (m.run_rollout, (0.0, 0.0, x, p, *a)),
            (m.run_step, (0.0, 0.0, x, p, 0.0, 0.0, False, self.kmax, False, *a)),
            (m.run_residual, (0.0, 0.0, x, p, self._residual_out, *a)),
            (m.run_predict, (0.0, 0.0, x, p, np.zeros((self.steps + 1, self.n_x)), *a)),
        ]

    def check_layout(self) -> None:
        """As :meth:`SingleShootingCore.check_layout` (called by the tests, not at
        construction): RuntimeError unless the kernels see this object's arrays."""
        cfg, st, ws, stats = self.module.workspace_views(*self._args)
        mine = (self._cfg, *self._state, *self._ws, self._stats)
        theirs = (cfg, *st, *ws, stats)
        for a, b in zip(mine, theirs, strict=True):
            if a.shape != b.shape or (
                a.__array_interface__["data"][0] != b.__array_interface__["data"][0]
            ):
                raise RuntimeError("internal error: multiple-shooting workspace layout mismatch")

    def _ensure_krylov(self, kmax: int) -> None:
        """Enlarge the Krylov arrays once if kmax exceeds their size."""
        if kmax > self._kdim:
            self._krylov_arena(kmax)

    def _kmax_for(self, kmax: int | None) -> int:
        """GMRES iterations for one call: the settings' kmax, or ``kmax`` clipped to
        N * NUC (the Krylov arrays enlarged once if needed)."""
        if kmax is None:
            return self.kmax
        k = min(positive_int("kmax", kmax), self.dim)
        self._ensure_krylov(k)
        return k

    # ------------------------------------------------------------- helpers
    def _vector(self, name: str, value: object, size: int) -> np.ndarray:
        arr = kernel_array(value).reshape(-1)
        if arr.shape[0] != size:
            raise InvalidArgumentError(f"{name} has {arr.shape[0]} entries, expected {size}")
        return arr

    def _array(self, name: str, value: object, shape: tuple[int, int]) -> np.ndarray:
        arr = np.asarray(value, dtype=np.float64)
        if arr.size != shape[0] * shape[1]:
            raise InvalidArgumentError(f"{name} has {arr.size} entries, expected shape {shape}")
        arr = arr.reshape(shape)
        if not np.all(np.isfinite(arr)):
            raise InvalidArgumentError(f"{name} contains NaN or infinite entries")
        return arr

    # --------------------------------------------------------------- the API
    def zero_horizon(
        self, t0: float, x0: object, p: object, zs: object, tol: float, max_iter: int
    ) -> tuple[float, int, np.ndarray]:
        """Newton-GMRES on the zero-horizon problem H_z(x0, z, phi_x(x0)) = 0 from zs
        (one stage, NZ); returns (residual, iterations, z). Does not touch the solution.

        The zero-horizon problem does not depend on the discretisation: it is
        solved by the single-shooting module's Newton-GMRES (one GMRES driver,
        the same bound safeguards), on a one-stage workspace."""
        if self._zero is None:
            self._zero = self._one_stage_core()
        x0 = self._vector("x0", x0, self.n_x)
        p = self._vector("p", p, self.n_p)
        zs = self._vector("zs", zs, self.n_stage)
        return self._zero.zero_horizon(t0, x0, p, zs, tol, max_iter)

    def reset(self, t0: float, x0: object, p: object, zs: object) -> None:
        """Tile one stage's solution zs (NZ,) over the horizon and initialise the
        states by forward simulation and the costates by the backward sweep from
        the terminal gradient (AutoGenU's ``init_x_lmd``), at elapsed = 0.
        The warm start dU/dt is cleared."""
        zs = self._vector("zs", zs, self.n_stage)
        self._state.z[:] = zs
        self.rollout(t0, 0.0, x0, p)

    def rollout(self, t: float, elapsed: float, x: object, p: object) -> None:
        """Replace states and costates by the ones consistent with the current
        solution at (t, x) (forward simulation, backward sweep); clears dU/dt."""
        x = self._vector("x", x, self.n_x)
        p = self._vector("p", p, self.n_p)
        self.module.run_rollout(float(t), float(elapsed), x, p, *self._args)
        self._state.du[:] = 0.0

    def step(
        self,
        t: float,
        elapsed: float,
        x: object,
        p: object,
        sampling_time: float,
        zeta: float,
        newton: bool = False,
        kmax: int | None = None,
    ) -> np.ndarray:
        """One continuation step (or, with ``newton``, one Newton-GMRES step on
        F = 0 at fixed (t, x)); returns a copy of the statistics array (layout:
        the ``STAT_*`` indices of :mod:`ccmpc.ocp.status`). On a refused step
        (status >= FIRST_FAILURE) solution, states, costates and warm start are
        left unchanged. ``kmax`` overrides the GMRES iteration count for this
        step only (clipped to N * NUC)."""
        x = self._vector("x", x, self.n_x)
        p = self._vector("p", p, self.n_p)
        k = self._kmax_for(kmax)
        self.module.run_step(
            float(t), float(elapsed), x, p, float(sampling_time), float(zeta), bool(newton),
            k, False, *self._args,
        )  # fmt: skip
        return self._stats.copy()

    def advance(
        self,
        t: float,
        elapsed: float,
        x: np.ndarray,
        p: np.ndarray,
        sampling_time: float,
        zeta: float,
        newton: bool,
        kmax: int,
    ) -> int:
        """:meth:`step` without argument checks: x and p must be 1-D C-contiguous
        float64 arrays of sizes NX and n_p, t, elapsed, sampling_time and zeta
        floats, kmax an int from :meth:`_kmax_for`.

        Returns:
            The status code (statistics in :attr:`stats`), or the module's
            INVALID_STATE / INVALID_PARAMS (nothing done) if x or p is not finite.
        """
        return self.module.run_step(
            t, elapsed, x, p, sampling_time, zeta, newton, kmax, True, *self._args
        )

    @property
    def stats(self) -> np.ndarray:
        """The statistics array of the last step (the kernels' buffer, not a copy)."""
        return self._stats

    def residual_vector(self, t: float, elapsed: float, x: object, p: object) -> np.ndarray:
        """F at (t, x) for the current unknowns: [H_z rows (N*NZ), state rows
        (N*NX), costate rows (N*NX)] (a new array)."""
        x = self._vector("x", x, self.n_x)
        p = self._vector("p", p, self.n_p)
        out = self._residual_out
        self.module.run_residual(float(t), float(elapsed), x, p, out, *self._args)
        return out.copy()

    def set_solution(
        self, z: object, states: object | None = None, costates: object | None = None
    ) -> None:
        """Replace the solution (N, NZ) and optionally the states (N+1, NX; row 0
        is overwritten by the measured state at the next call) and costates
        (N, NX); clears the warm start dU/dt."""
        n = self.steps
        z = self._array("z", z, (n, self.n_stage))
        x = None if states is None else self._array("states", states, (n + 1, self.n_x))
        lam = None if costates is None else self._array("costates", costates, (n, self.n_x))
        self._state.z[:] = z
        if x is not None:
            self._state.x[:] = x
        if lam is not None:
            self._state.lam[:] = lam
        self._state.du[:] = 0.0

    def shift(self, stages: int = 1) -> None:
        """Shift solution, states and costates forward by ``stages`` stages (the last
        stage repeated) and clear dU/dt: the warm start of a plan that has been
        followed for that many stage lengths. States row 0 is left to the next call."""
        st = self._state
        k = max(0, min(int(stages), self.steps - 1))
        if k == 0:
            return
        st.z[:-k] = st.z[k:].copy()
        st.z[-k:] = st.z[-k - 1]
        st.x[1:-k] = st.x[1 + k :].copy()
        st.x[-k:] = st.x[-k - 1]
        st.lam[:-k] = st.lam[k:].copy()
        st.lam[-k:] = st.lam[-k - 1]
        st.du[:] = 0.0

    def forget_rate(self) -> None:
        """dU/dt = 0: the next step starts GMRES from zero instead of the last dU/dt."""
        self._state.du[:] = 0.0

    def predicted_states(self, t: float, elapsed: float, x: object, p: object) -> np.ndarray:
        """States (N+1, NX) simulated from x along the current inputs (as single
        shooting predicts them; :attr:`states` holds the shooting unknowns)."""
        x = self._vector("x", x, self.n_x)
        p = self._vector("p", p, self.n_p)
        out = np.zeros((self.steps + 1, self.n_x))
        self.module.run_predict(float(t), float(elapsed), x, p, out, *self._args)
        return out

    def solution_view(self) -> np.ndarray:
        """z = [u, mu_c, v, mu_b] per stage, (N, NZ) (the kernels' memory, not a copy)."""
        return self._state.z

    @property
    def solution(self) -> np.ndarray:
        """z = [u, mu_c, v, mu_b] per stage, (N, NZ) (a copy)."""
        return self._state.z.copy()

    @property
    def inputs(self) -> np.ndarray:
        """The input sequence, (N, NU) (a copy)."""
        return self._state.z[:, : self.n_u].copy()

    @property
    def states(self) -> np.ndarray:
        """(N+1, NX): row 0 the measured state of the last call, rows 1..N x_1..x_N (a copy)."""
        return self._state.x.copy()

    @property
    def costates(self) -> np.ndarray:
        """(N, NX): row i is lam_{i+1}, the costate used by stage i (a copy)."""
        return self._state.lam.copy()

    @property
    def rate(self) -> np.ndarray:
        """The last dU/dt of the [u, mu_c] blocks, (N, NUC) (the GMRES warm start; a copy)."""
        return self._state.du.reshape(self.steps, self.n_uc).copy()

    def __repr__(self) -> str:
        return (
            f"MultipleShootingCore({self.compiled.ocp.name!r}, steps={self.steps}, "
            f"kmax={self.kmax}, dim={self.dim})"
        )
