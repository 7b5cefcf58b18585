"""NumPy's own LAPACK ``dgesv`` callable from numba code.

``numpy.linalg.solve`` calls ``dgesv`` of the OpenBLAS that NumPy bundles;
numba's ``np.linalg.solve`` calls SciPy's copy of OpenBLAS, which is another
build and does not always round the same way. The compiled filters
(:mod:`ccmpc.estimation.kalman`) must reproduce NumPy's results bit for bit,
so they call NumPy's library itself: it is loaded into LLVM's symbol table
here and its ``dgesv`` declared as an external function (resolved by name, so
that numba's on-disk cache stays valid across processes).

:data:`AVAILABLE` is False when NumPy is not linked against its bundled
``scipy_openblas64_`` (another BLAS, a source build): :func:`solve` is then
numba's ``np.linalg.solve``, the same to rounding, and the filters keep working
(the same kernels in both simulation loops, but not NumPy's bits).
"""

from __future__ import annotations

import glob
import os

import numpy as np
from numba import njit, types

__all__ = ["AVAILABLE", "solve"]

_SYMBOL = "scipy_dgesv_64_"


def _load() -> bool:
    from llvmlite import binding

    here = os.path.join(os.path.dirname(np.__file__), os.pardir, "numpy.libs")
    for path in sorted(glob.glob(os.path.join(here, "libscipy_openblas64_*.so"))):
        try:
            binding.load_library_permanently(path)
        except RuntimeError:  # pragma: no cover - unreadable library
            continue
        return binding.address_of_symbol(_SYMBOL) is not None
    return False


AVAILABLE = _load()

_ptr = types.uintp  # addresses: n, nrhs, a, lda, ipiv, b, ldb, info (Fortran, 64-bit ints)
_dgesv = types.ExternalFunction(_SYMBOL, types.void(*([_ptr] * 8)))


@njit(cache=True, error_model="numpy")
def _numpys_solve(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """X with A X = B, as ``numpy.linalg.solve(A, B)`` computes it (C order, (n, m)).

    A singular A gives what LAPACK leaves (no exception: the caller checks finiteness).
    """
    n, m = A.shape[0], B.shape[1]
    a = np.asfortranarray(A)
    b = np.asfortranarray(B)
    ipiv = np.empty(n, np.int64)
    dims = np.array([n, m, 0], np.int64)  # n (= lda = ldb), nrhs, info
    d = dims.ctypes.data
    _dgesv(d, d + 8, a.ctypes.data, d, ipiv.ctypes.data, b.ctypes.data, d, d + 16)
    return np.ascontiguousarray(b)


@njit(cache=True, error_model="numpy")
def _numbas_solve(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """X with A X = B through numba's LAPACK (without NumPy's bundled OpenBLAS)."""
    return np.linalg.solve(A, B)


solve = _numpys_solve if AVAILABLE else _numbas_solve
