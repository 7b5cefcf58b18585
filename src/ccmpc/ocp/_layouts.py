"""The namedtuples the generated kernels work on, and their arena layouts.

Both solver cores keep their arrays in :class:`~ccmpc.ocp._arena.Arena` buffers
and pass them one by one; the generated entry points rebuild these namedtuples
inside compiled code (see :mod:`ccmpc.ocp._arena`). This module is imported by the
generated modules and hashed into their cache key (``codegen._GENERATOR_FILES``),
so a change of a field list regenerates the code.

Field order matters: the entry points receive the arrays in the order of the
fields below and the templates' ``_workspace`` / ``_views`` builders read them
by position (the test suite checks the positions: ``check_layout``).
"""

from __future__ import annotations

from collections import namedtuple
from typing import NamedTuple

import numpy as np

__all__ = [
    "MS_FLOAT_FIELDS",
    "MS_KRYLOV_FIELDS",
    "SS_FLOAT_FIELDS",
    "SS_N_CFG",
    "Krylov",
    "MSSettings",
    "MSState",
    "MSWorkspace",
    "SSWorkspace",
    "ShootingSettings",
    "shooting_cfg",
]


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
    regularization: float = 0.0  # Levenberg-Marquardt shift lambda on the input rows; 0 = off
    project_inputs: bool = False  # project bounded inputs outside their bounds back onto them


#: size of the float64 array that carries a ShootingSettings into the kernels
SS_N_CFG = 16


def shooting_cfg(settings: ShootingSettings, out: np.ndarray) -> None:
    """Write ``settings`` into the (SS_N_CFG,) float array ``out`` (the kernels
    rebuild the namedtuple from it; ``kmax`` travels as its own argument)."""
    out[:] = [
        float(settings.n_steps),
        float(settings.horizon),
        float(settings.alpha),
        float(settings.h),
        float(settings.kmax),
        float(settings.max_residual),
        float(settings.max_abs),
        float(settings.min_dummy),
        float(settings.tau),
        float(settings.dummy_weight),
        1.0 if settings.project else 0.0,
        1.0 if settings.condensed else 0.0,
        1.0 if settings.check_after else 0.0,
        float(getattr(settings, "input_step_limit", 0.0)),
        float(getattr(settings, "regularization", 0.0)),
        1.0 if getattr(settings, "project_inputs", False) else 0.0,
    ]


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

    @staticmethod
    def shapes(prefix: str, n: int, kmax: int) -> list[tuple[str, tuple[int, ...]]]:
        """Arena entries of one Krylov set, in field order (kmax clipped to [1, n])."""
        k = max(1, min(kmax, n))
        sizes = ((k + 1, n), (k + 1, k), (k,), (k,), (k + 1,), (k,), (n,), (n,))
        return [(prefix + name, s) for name, s in zip(Krylov._fields, sizes, strict=True)]


class SSWorkspace(NamedTuple):
    """Work arrays of the single-shooting kernels (``ws`` in the template)."""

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
    sq: np.ndarray  # (N, max(NQ, 1)) stage_parameters of each stage
    sq_at: np.ndarray  # (3,) the (t, T) sq was computed for, and 1 if it is current


#: the float arrays of SSWorkspace held in the main arena (field order; kr, kr0 and
#: the int64 bidx live elsewhere), followed by the settings array ``cfg``
SS_FLOAT_FIELDS = (*(f for f in SSWorkspace._fields if f not in ("kr", "kr0", "bidx")), "cfg")
#: Solution arrays of the multiple-shooting kernels.
MSState = namedtuple("MSState", ["z", "du", "x", "lam"])

#: Work arrays of the multiple-shooting kernels (same-shaped buffers stacked; index
#: names ZB_*, XB_*, ... in the template).
MSWorkspace = namedtuple(
    "MSWorkspace",
    "bidx zb xb lb vb bb bbuf nb sb basis hess rot",
)

#: Settings of the multiple-shooting core; the same fields as ``ShootingSettings``
#: (without ``input_step_limit`` and ``regularization``), so either namedtuple can
#: configure it.
MSSettings = namedtuple(
    "MSSettings",
    "n_steps horizon alpha h kmax max_residual max_abs min_dummy tau dummy_weight project "
    "condensed check_after project_inputs",
    defaults=(False,),
)

#: the Krylov arrays of MSWorkspace, in their own arena (enlarged when kmax grows)
MS_KRYLOV_FIELDS = ("basis", "hess", "rot")
#: the float arrays of the multiple-shooting main arena (field order): MSState's,
#: then MSWorkspace's (without the int64 bidx and the Krylov arrays), then the
#: settings ``cfg`` and the statistics ``stats``
MS_FLOAT_FIELDS = (
    tuple(MSState._fields)
    + tuple(f for f in MSWorkspace._fields if f != "bidx" and f not in MS_KRYLOV_FIELDS)
    + ("cfg", "stats")
)
