"""Python side of the single-shooting C/GMRES core: its workspace and kernel calls.

The numerical work happens in the generated module (``_shooting_template.py``
with the problem's kernels); this class owns the arrays the kernels work in.
The kernels see them as two namedtuples (``ws``: work arrays, ``st``:
settings); Python keeps the arrays in two flat buffers (:mod:`ccmpc.ocp._arena`)
and passes them one by one to the generated ``run_*`` entry points, which turn
them back into those namedtuples: plain array arguments are typed by numba's
dispatcher in C, a namedtuple argument costs microseconds of Python per call.
"""

from __future__ import annotations

import math

import numpy as np

from ccmpc.ocp._arena import Arena
from ccmpc.ocp._layouts import (
    SS_FLOAT_FIELDS,
    SS_N_CFG,
    Krylov,
    ShootingSettings,
    SSWorkspace,
    shooting_cfg,
)
from ccmpc.ocp.codegen import CompiledOCP
from ccmpc.ocp.eager import kernel_array
from ccmpc.ocp.status import N_STATS

__all__ = ["Krylov", "ShootingSettings", "SingleShootingCore"]


def _input_step_limits(compiled: CompiledOCP, fraction: float) -> np.ndarray:
    """Per input, the largest change in one step: ``fraction`` of its bound range for
    inputs bounded by dummy inputs, inf for the others (and for fraction = 0)."""
    limits = np.full(compiled.n_u, math.inf)
    if fraction > 0.0:
        limits[compiled.bounded] = fraction * (compiled.upper - compiled.lower)
    return limits


class SingleShootingCore:
    """Workspace and kernel calls of single-shooting C/GMRES for one problem.

    Args:
        compiled: the compiled problem.
        settings: kernel settings (``kmax`` already clipped to the GMRES size).

    Attributes:
        ws: the work arrays (an :class:`~ccmpc.ocp._layouts.SSWorkspace` of views
            into the arenas; replaced when a larger kmax enlarges the Krylov arrays).
        settings: the kernel settings; assigning new ones takes effect at the next
            call (``n_steps``, ``condensed`` and ``input_step_limit`` are fixed at
            construction).
        refuse_wrong_branch: refuse a step that leaves a dummy input or bound
            multiplier non-positive (True, the default); False takes it, as AutoGenU
            does.
    """

    def __init__(self, compiled: CompiledOCP, settings: ShootingSettings) -> None:
        self.compiled = compiled
        self.module = compiled.module
        n = settings.n_steps
        nx, nz, nb = compiled.n_x, compiled.n_stage, compiled.n_bounds
        nuc = compiled.n_uc
        dim = n * nz
        shapes = {
            "p": (compiled.n_p,),
            "states": (n + 1, nx),
            "lam": (nx,),
            "fbuf": (nx,),
            "hxbuf": (nx,),
            "xdot": (nx,),
            "xh": (nx,),
            "rrhs": (n * nuc,),
            "du": (n * nuc,),
            "diag": (n * nuc,),
            "bder": (4, max(n * nb, 1)),
            "bbuf": (4, max(nb, 1)),
            "zs": (nz,),
            "zh_f0": (nz,),
            "zh_f1": (nz,),
            "zh_trial": (nz,),
            "zh_rhs": (nz,),
            "zh_step": (nz,),
            "du_max": (compiled.n_u,),
            "sq": (n, max(int(self.module.NQ), 1)),
            "sq_at": (3,),
            "stats": (N_STATS,),
            "cfg": (SS_N_CFG,),
        }
        self._arena = Arena([(name, shapes.get(name, (dim,))) for name in SS_FLOAT_FIELDS])
        views = self._arena.views
        views["du_max"][:] = _input_step_limits(compiled, settings.input_step_limit)
        views["stats"][:] = math.nan
        self._bidx = np.ascontiguousarray(compiled.bounded, dtype=np.int64)
        self._cfg = views["cfg"]
        self._settings = settings
        shooting_cfg(settings, self._cfg)
        self.kmax = settings.kmax
        self._kdim = 0
        self._build_krylov(settings.kmax)
        self.stats = views["stats"]
        self.refuse_wrong_branch = True

    def _build_krylov(self, kmax: int) -> None:
        """(Re)allocate the Krylov arena for kmax iterations and rebuild ``ws``."""
        c = self.compiled
        gdim = self.dimension
        self._kdim = max(1, min(kmax, gdim))
        self._krylov = Arena(
            Krylov.shapes("kr_", gdim, kmax) + Krylov.shapes("kr0_", c.n_stage, c.n_stage)
        )
        kv = self._krylov.views
        krylov = {
            prefix: Krylov(*(kv[prefix + "_" + f] for f in Krylov._fields))
            for prefix in ("kr", "kr0")
        }
        views = self._arena.views
        self.ws = SSWorkspace(
            *(
                krylov[f] if f in krylov else self._bidx if f == "bidx" else views[f]
                for f in SSWorkspace._fields
            )
        )
        # the kernels' arguments: ws's arrays in field order (kr, kr0 flattened), cfg
        self._args = (*_flat(self.ws), self._cfg)

    def entry_point_calls(self) -> list[tuple[object, tuple]]:
        """Every generated entry point the methods below call, each with arguments of
        the types those calls pass (placeholder values: only their numba types are
        read, by :func:`~ccmpc.ocp.eager.compile_for_call`). ``workspace_views``
        (:meth:`check_layout`, for the tests) is left out."""
        m, k, a = self.module, self.kmax, self._args
        x = np.zeros(self.compiled.n_x)
        p = np.zeros(self.compiled.n_p)
        residual = np.zeros(self.ws.z.shape[0])
        states = np.zeros((self._settings.n_steps + 1, self.compiled.n_x))
        return [
            (m.run_zero_horizon, (k, 0.0, x, p, 0.0, 0, *a)),
            (m.run_step, (k, 0.0, 0.0, x, p, 0.0, 0.0, False, False, True, *a)),
            (m.run_residual, (k, 0.0, 0.0, x, p, residual, *a)),
            (m.run_predict, (k, 0.0, 0.0, x, p, states, *a)),
        ]

    def check_layout(self) -> None:
        """Raise RuntimeError unless the kernels' view of the arenas is this object's
        (same memory, same shapes).

        The position of each array in the entry points' argument list is fixed by
        the template, not by the problem, so the test suite checks it (for both
        templates) instead of every construction: compiling ``workspace_views``
        costs a few seconds per generated module."""
        seen = self.module.workspace_views(*self._args)
        for name, mine, theirs in zip(_field_names(), _flat(self.ws), _flat(seen), strict=True):
            same = mine.shape == theirs.shape and (
                mine.__array_interface__["data"][0] == theirs.__array_interface__["data"][0]
            )
            if not same:
                raise RuntimeError(f"internal error: workspace layout mismatch at {name}")

    @property
    def settings(self) -> ShootingSettings:
        """The kernel settings (see the class docs)."""
        return self._settings

    @settings.setter
    def settings(self, settings: ShootingSettings) -> None:
        shooting_cfg(settings, self._cfg)
        self._settings = settings
        self.kmax = settings.kmax

    def _kmax_for(self, kmax: int | None) -> int:
        """GMRES iterations for one call (clipped to the GMRES size), enlarging the
        Krylov arrays once if needed."""
        if kmax is None:
            return self.kmax
        kmax = max(1, min(int(kmax), self.dimension))
        if kmax > self._kdim:
            self._build_krylov(kmax)
        return kmax

    def with_kmax(self, kmax: int) -> ShootingSettings:
        """Settings with another GMRES iteration count (clipped to the GMRES size),
        enlarging the Krylov arrays once if needed."""
        return self._settings._replace(kmax=self._kmax_for(kmax))

    @property
    def dimension(self) -> int:
        """Number of unknowns GMRES works on."""
        c, s = self.compiled, self._settings
        return s.n_steps * (c.n_uc if s.condensed else c.n_stage)

    def zero_horizon(
        self, t0: float, x0: np.ndarray, p: np.ndarray, zs: np.ndarray, tol: float, max_iter: int
    ) -> tuple[float, int, np.ndarray]:
        """Newton on the zero-horizon problem from zs; returns (residual, iterations, z)."""
        ws = self.ws
        ws.zs[:] = zs
        residual, iterations = self.module.run_zero_horizon(
            self.kmax, float(t0), x0, p, float(tol), int(max_iter), *self._args
        )
        return float(residual), int(iterations), ws.zs.copy()

    def reset(self, t0: float, x0: np.ndarray, p: np.ndarray, zs: np.ndarray) -> None:
        """Tile one stage's solution zs over the horizon; dU/dt = 0."""
        self.ws.z[:] = np.tile(zs, self._settings.n_steps)
        self.ws.dz[:] = 0.0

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
        """One continuation (or Newton) step without argument checks: x and p must be
        1-D C-contiguous float64 arrays of the right sizes, t, elapsed, sampling_time
        and zeta floats, kmax an int already clipped (see :meth:`_kmax_for`).

        Returns:
            The status code (statistics in :attr:`stats`), or the module's
            INVALID_STATE / INVALID_PARAMS (nothing done) if x or p is not finite.
        """
        return self.module.run_step(
            kmax, t, elapsed, x, p, sampling_time, zeta, newton, True,
            self.refuse_wrong_branch, *self._args,
        )  # fmt: skip

    def step(
        self,
        t: float,
        elapsed: float,
        x: np.ndarray,
        p: np.ndarray,
        sampling_time: float,
        zeta: float,
        newton: bool,
        kmax: int | None = None,
    ) -> np.ndarray:
        """One continuation (or Newton) step; returns the statistics array (a copy).

        ``kmax`` overrides the GMRES iteration count for this step only."""
        x = kernel_array(x).reshape(-1)
        p = kernel_array(p).reshape(-1)
        self.module.run_step(
            self._kmax_for(kmax), float(t), float(elapsed), x, p, float(sampling_time),
            float(zeta), bool(newton), False, self.refuse_wrong_branch, *self._args,
        )  # fmt: skip
        return self.stats.copy()

    def forget_rate(self) -> None:
        """dU/dt = 0: the next step starts GMRES from zero."""
        self.ws.dz[:] = 0.0

    def solution_view(self) -> np.ndarray:
        """(N, n_stage) view of the decision sequence (the kernels' memory)."""
        return self.ws.z.reshape(self._settings.n_steps, self.compiled.n_stage)

    @property
    def solution(self) -> np.ndarray:
        """(N, n_stage) view of the decision sequence."""
        return self.ws.z.reshape(self._settings.n_steps, self.compiled.n_stage)

    def set_solution(self, z: np.ndarray) -> None:
        self.ws.z[:] = z
        self.ws.dz[:] = 0.0

    def residual_vector(self, t: float, elapsed: float, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        """F(U, x, t), (N * n_stage,)."""
        F = np.zeros(self.ws.z.shape[0])
        self.module.run_residual(self.kmax, float(t), float(elapsed), x, p, F, *self._args)
        return F

    def predicted_states(
        self, t: float, elapsed: float, x: np.ndarray, p: np.ndarray
    ) -> np.ndarray:
        """States (N+1, n_x) predicted along the current inputs."""
        states = np.zeros((self._settings.n_steps + 1, self.compiled.n_x))
        self.module.run_predict(self.kmax, float(t), float(elapsed), x, p, states, *self._args)
        return states


def _flat(ws):
    """The arrays of a workspace namedtuple, nested Krylov sets flattened."""
    for item in ws:
        yield from (_flat(item) if isinstance(item, tuple) else (item,))


def _field_names():
    """SSWorkspace's arrays in the order of :meth:`SingleShootingCore.check_layout`."""
    for f in SSWorkspace._fields:
        if f in ("kr", "kr0"):
            yield from (f"{f}.{k}" for k in Krylov._fields)
        else:
            yield f
