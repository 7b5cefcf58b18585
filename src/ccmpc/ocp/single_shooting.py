"""Python side of the single-shooting C/GMRES core: its workspace and kernel calls.

The numerical work happens in the generated module (``_shooting_template.py``
with the problem's kernels); this class owns the arrays the kernels work in,
packed into two namedtuples (``ws``: work arrays, ``st``: settings), so that no
kernel takes more than a handful of arguments.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ccmpc.ocp.codegen import CompiledOCP
from ccmpc.ocp.status import N_STATS

__all__ = ["Krylov", "ShootingSettings", "SingleShootingCore"]


class ShootingSettings(NamedTuple):
    """Settings the generated kernels read (numba sees a tuple of scalars)."""

    n_steps: int
    horizon: float
    alpha: float
    h: float
    kmax: int
    max_residual: float
    max_abs: float
    min_dummy: float
    tau: float
    dummy_weight: float
    project: bool
    condensed: bool
    check_after: bool
    input_step_limit: float = 0.0  # fraction of a bounded input's range per step; 0 = off


class Krylov(NamedTuple):
    """GMRES arrays for one linear system of dimension n and at most kmax iterations."""

    basis: np.ndarray  # (kmax + 1, n)
    hess: np.ndarray  # (kmax + 1, kmax)
    cos: np.ndarray  # (kmax,)
    sin: np.ndarray  # (kmax,)
    g: np.ndarray  # (kmax + 1,)
    y: np.ndarray  # (kmax,)
    r: np.ndarray  # (n,)
    w: np.ndarray  # (n,)

    @classmethod
    def sized(cls, n: int, kmax: int) -> Krylov:
        kmax = max(1, min(kmax, n))
        z = np.zeros
        return cls(z((kmax + 1, n)), z((kmax + 1, kmax)), z(kmax), z(kmax), z(kmax + 1),
                   z(kmax), z(n), z(n))  # fmt: skip


class _Workspace(NamedTuple):
    p: np.ndarray
    z: np.ndarray
    dz: np.ndarray
    F0: np.ndarray
    Fxt: np.ndarray
    Fw: np.ndarray
    ztmp: np.ndarray
    rhs: np.ndarray
    dz_new: np.ndarray
    states: np.ndarray
    lam: np.ndarray
    fbuf: np.ndarray
    hxbuf: np.ndarray
    xdot: np.ndarray
    xh: np.ndarray
    kr: Krylov  # the continuation's system (N NZ, or N NUC condensed)
    kr0: Krylov  # the zero-horizon system (NZ)
    rrhs: np.ndarray
    du: np.ndarray
    diag: np.ndarray
    bder: np.ndarray
    bbuf: np.ndarray
    bidx: np.ndarray
    zs: np.ndarray
    zh_f0: np.ndarray
    zh_f1: np.ndarray
    zh_trial: np.ndarray
    zh_rhs: np.ndarray
    zh_step: np.ndarray
    du_max: np.ndarray  # (NU,) largest change of each input in one step (inf: none)
    stats: np.ndarray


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
    """

    def __init__(self, compiled: CompiledOCP, settings: ShootingSettings) -> None:
        self.compiled = compiled
        self.settings = settings
        self.module = compiled.module
        n = settings.n_steps
        nx, nz, nb = compiled.n_x, compiled.n_stage, compiled.n_bounds
        nuc = compiled.n_uc
        dim = n * nz
        gdim = n * nuc if settings.condensed else dim
        zeros = np.zeros
        self.ws = _Workspace(
            p=zeros(compiled.n_p),
            z=zeros(dim),
            dz=zeros(dim),
            F0=zeros(dim),
            Fxt=zeros(dim),
            Fw=zeros(dim),
            ztmp=zeros(dim),
            rhs=zeros(dim),
            dz_new=zeros(dim),
            states=zeros((n + 1, nx)),
            lam=zeros(nx),
            fbuf=zeros(nx),
            hxbuf=zeros(nx),
            xdot=zeros(nx),
            xh=zeros(nx),
            kr=Krylov.sized(gdim, settings.kmax),
            kr0=Krylov.sized(nz, nz),
            rrhs=zeros(n * nuc),
            du=zeros(n * nuc),
            diag=zeros(n * nuc),
            bder=zeros((4, max(n * nb, 1))),
            bbuf=zeros((4, max(nb, 1))),
            bidx=compiled.bounded.copy(),
            zs=zeros(nz),
            zh_f0=zeros(nz),
            zh_f1=zeros(nz),
            zh_trial=zeros(nz),
            zh_rhs=zeros(nz),
            zh_step=zeros(nz),
            du_max=_input_step_limits(compiled, settings.input_step_limit),
            stats=np.full(N_STATS, math.nan),
        )

    def with_kmax(self, kmax: int) -> ShootingSettings:
        """Settings with another GMRES iteration count (clipped to the GMRES size),
        enlarging the Krylov arrays once if needed."""
        kmax = max(1, min(int(kmax), self.dimension))
        if kmax > self.ws.kr.hess.shape[1]:
            self.ws = self.ws._replace(kr=Krylov.sized(self.dimension, kmax))
        return self.settings._replace(kmax=kmax)

    @property
    def dimension(self) -> int:
        """Number of unknowns GMRES works on."""
        c, s = self.compiled, self.settings
        return s.n_steps * (c.n_uc if s.condensed else c.n_stage)

    def zero_horizon(
        self, t0: float, x0: np.ndarray, p: np.ndarray, zs: np.ndarray, tol: float, max_iter: int
    ) -> tuple[float, int, np.ndarray]:
        """Newton on the zero-horizon problem from zs; returns (residual, iterations, z)."""
        ws = self.ws
        ws.p[:] = p
        ws.zs[:] = zs
        residual, iterations = self.module.zero_horizon_newton(
            ws, self.settings, float(t0), x0, float(tol), int(max_iter)
        )
        return float(residual), int(iterations), ws.zs.copy()

    def reset(self, t0: float, x0: np.ndarray, p: np.ndarray, zs: np.ndarray) -> None:
        """Tile one stage's solution zs over the horizon; dU/dt = 0."""
        self.ws.z[:] = np.tile(zs, self.settings.n_steps)
        self.ws.dz[:] = 0.0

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
        settings = self.settings if kmax is None else self.with_kmax(kmax)
        ws = self.ws
        ws.p[:] = p
        self.module.continuation_step(
            ws, settings, float(t), float(elapsed), x, float(sampling_time), float(zeta),
            bool(newton),
        )  # fmt: skip
        return ws.stats.copy()

    def forget_rate(self) -> None:
        """dU/dt = 0: the next step starts GMRES from zero."""
        self.ws.dz[:] = 0.0

    @property
    def solution(self) -> np.ndarray:
        """(N, n_stage) view of the decision sequence."""
        return self.ws.z.reshape(self.settings.n_steps, self.compiled.n_stage)

    def set_solution(self, z: np.ndarray) -> None:
        self.ws.z[:] = z
        self.ws.dz[:] = 0.0

    def residual_vector(self, t: float, elapsed: float, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        """F(U, x, t), (N * n_stage,)."""
        self.ws.p[:] = p
        F = np.zeros(self.ws.z.shape[0])
        self.module.evaluate_residual(self.ws, self.settings, float(t), float(elapsed), x, F)
        return F

    def predicted_states(
        self, t: float, elapsed: float, x: np.ndarray, p: np.ndarray
    ) -> np.ndarray:
        """States (N+1, n_x) predicted along the current inputs."""
        self.ws.p[:] = p
        states = np.zeros((self.settings.n_steps + 1, self.compiled.n_x))
        self.module.predict(self.ws, self.settings, float(t), float(elapsed), x, states)
        return states
