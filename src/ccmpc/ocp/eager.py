"""Compiling numba kernels before their first call.

A numba dispatcher compiles a kernel for the argument types of its first call
(or loads it from numba's on-disk cache): seconds to minutes for a generated
C/GMRES module. The solver and the formation controller must not pay that in
their first control step, so they compile every kernel they call at
construction, with :func:`compile_for_call`: it compiles (or loads) the
specialisation that a call with the given arguments would use, without running
the kernel, so nothing the kernel would write is touched.

A call compiles again whenever an argument's numba type differs from the one
compiled: another dtype, a non-contiguous or a read-only array, an int where a
float was compiled. The callers therefore hand the kernels arrays made by
:func:`kernel_array` and scalars converted by ``float``, ``int`` or ``bool``,
both when they compile and when they call.
"""

from __future__ import annotations

import inspect
from collections.abc import Iterable
from typing import Any

import numpy as np
from numba.core.dispatcher import Dispatcher
from numba.core.typing.typeof import Purpose, typeof

__all__ = [
    "argument_types",
    "compile_calls",
    "compile_for_call",
    "is_cached_on_disk",
    "is_compiled_for",
    "kernel_array",
]

_FLOAT64 = np.dtype(np.float64)


def kernel_array(value: object, dtype: np.dtype | type = _FLOAT64) -> np.ndarray:
    """``value`` as a C-contiguous, writeable array of ``dtype``: the array itself
    when it already is one, else a copy (a read-only or strided array would make
    numba compile the kernel again for its type)."""
    if (
        type(value) is np.ndarray
        and value.dtype == dtype
        and value.flags.c_contiguous
        and value.flags.writeable
    ):
        return value
    return np.array(value, dtype=dtype, order="C")


def _fixed_parameters(dispatcher: Dispatcher) -> int | None:
    """Number of positional parameters before ``*args``, None without ``*args``."""
    params = list(inspect.signature(dispatcher.py_func).parameters.values())
    for k, param in enumerate(params):
        if param.kind is inspect.Parameter.VAR_POSITIONAL:
            return k
    return None


def argument_types(dispatcher: Dispatcher, args: Iterable[object]) -> tuple:
    """The numba types a call of ``dispatcher`` with ``args`` is compiled for (the
    arguments caught by ``*args`` as one tuple, as numba's dispatcher folds them)."""
    args = tuple(args)
    fixed = _fixed_parameters(dispatcher)
    if fixed is not None:
        args = (*args[:fixed], args[fixed:])
    return tuple(typeof(a, Purpose.argument) for a in args)


def is_compiled_for(dispatcher: Dispatcher, args: Iterable[object]) -> bool:
    """True if a call of ``dispatcher`` with ``args`` would not compile (in this process)."""
    return argument_types(dispatcher, args) in dispatcher.overloads


def is_cached_on_disk(dispatcher: Dispatcher, args: Iterable[object]) -> bool:
    """True if numba's on-disk cache holds the machine code a call of ``dispatcher``
    with ``args`` needs (False also when that cannot be told: then it is compiled)."""
    try:  # numba's cache index (no public API): the key load_overload looks up
        cache = dispatcher._cache
        key = cache._index_key(argument_types(dispatcher, args), dispatcher.targetctx.codegen())
        return key in cache._cache_file._load_index()
    except Exception:  # another numba version: assume a compile
        return False


def compile_calls(calls: Iterable[tuple[Any, tuple]], build=None) -> int:
    """:func:`compile_for_call` for each (dispatcher, arguments) pair of ``calls``.

    Args:
        calls: the pairs.
        build: the :class:`~ccmpc.ocp.progress.KernelBuild` to report the work to
            (its start record says whether numba compiles or loads), or None.

    Returns:
        How many were not compiled in this process yet.
    """
    missing = [(d, a) for d, a in calls if not is_compiled_for(d, a)]
    if missing and build is not None:
        build.compiling(cold=not all(is_cached_on_disk(d, a) for d, a in missing))
    for dispatcher, args in missing:
        compile_for_call(dispatcher, args)
    return len(missing)


def compile_for_call(dispatcher: Dispatcher, args: Iterable[object]) -> bool:
    """Compile (or load from numba's cache) what a call ``dispatcher(*args)`` would
    run, without calling it.

    Args:
        dispatcher: an ``@njit`` function.
        args: arguments of the types the real calls pass (their values are not read).

    Returns:
        True if it was not compiled in this process yet.
    """
    types = argument_types(dispatcher, args)
    if types in dispatcher.overloads:
        return False
    dispatcher.compile(types)
    return True
