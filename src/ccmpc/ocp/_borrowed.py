"""Borrowed views of the work arrays for the generated kernels' entry points.

The ``run_*`` entry points receive the solver's work arrays from Python and
hand row and slice views of them to the kernels: ``xs[i]``, ``z[i, 0:NU]``,
``basis[j]``, a handful per stage and sweep. numba reference-counts every view
it makes of an array that carries a memory-info pointer (an atomic increment
and decrement per view), which was 8 % of the hexacopter's multiple-shooting
update in a profile. The arrays are owned by the Python solver object and
outlive the call, so inside one call nothing needs counting:
:func:`borrowed` returns the same arrays with the memory-info and parent
pointers cleared, and the views made of them are not counted.

Only for arrays that live in the caller for the whole call: a borrowed array
must never be returned to Python or kept after the entry point returns.
Arithmetic is untouched (the kernels' results are the same bit for bit).
"""

from __future__ import annotations

from numba.core import cgutils, types
from numba.extending import intrinsic

__all__ = ["borrowed"]


@intrinsic
def borrowed(typingctx, arrays):  # pragma: no cover - numba
    """The tuple ``arrays`` (arrays only, flat) with each array's reference counting
    switched off.

    Any other item is refused at typing time: the result counts as a new
    reference, so numba releases each of its items when it goes out of scope.
    For a borrowed array that release does nothing (its memory-info pointer
    is NULL); a nested tuple or any other counted item would be released once
    more than it was acquired.
    """
    if not isinstance(arrays, types.BaseTuple) or not all(
        isinstance(ty, types.Array) for ty in arrays
    ):
        return None

    def codegen(context, builder, sig, args):
        tup = args[0]
        for i, ty in enumerate(sig.args[0]):
            ary = context.make_array(ty)(context, builder, value=builder.extract_value(tup, i))
            ary.meminfo = cgutils.get_null_value(ary.meminfo.type)
            ary.parent = cgutils.get_null_value(ary.parent.type)
            tup = builder.insert_value(tup, ary._getvalue(), i)
        # a new reference whose items count nothing: no increment to balance
        return tup

    return arrays(arrays), codegen
