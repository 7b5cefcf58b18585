"""Work arrays carved out of one flat, cache-line aligned buffer.

The solver cores keep their many small work arrays as views into one buffer
(one allocation, every array on a 64-byte boundary) and pass them one by one
to the generated ``run_*`` entry points, which rebuild the kernels'
namedtuples inside compiled code. A namedtuple *argument* would cost
microseconds per call: numba's dispatcher types plain arrays and scalars in C
but a namedtuple field by field in Python (measured: about 3 us per call for
the multiple-shooting workspace, about 8 us for the single-shooting one).
Rebuilding the arrays themselves inside compiled code (views of the buffer
from an offset table) was measured too and made the hexacopter's
multiple-shooting kernel 6-8 us slower; arrays made in Python cost nothing
there.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["Arena"]

#: byte alignment of every array in an arena (a cache line)
_ALIGN = 64


class Arena:
    """Arrays of the given shapes, contiguous views into one buffer.

    Args:
        shapes: the arrays in order, as (name, shape) pairs (1 to 3 dims).
        dtype: np.float64 or np.int64.
        fill: initial value of every entry.

    Attributes:
        buffer: the flat buffer (1-D, C-contiguous).
        views: name -> the numpy view of that array.
    """

    def __init__(self, shapes: list[tuple[str, tuple[int, ...]]], dtype=np.float64, fill=0):
        itemsize = np.dtype(dtype).itemsize
        step = _ALIGN // itemsize
        offset = 0
        spans = []
        for _, shape in shapes:
            if not 1 <= len(shape) <= 3:
                raise ValueError(f"arena arrays have 1 to 3 dimensions, got {shape}")
            size = math.prod(shape)
            spans.append((offset, size))
            offset += -(-size // step) * step  # every array starts on an _ALIGN boundary
        raw = np.full(max(offset, 1) + step, fill, dtype=dtype)
        start = (-raw.ctypes.data % _ALIGN) // itemsize
        self.buffer = raw[start : start + max(offset, 1)]
        self.views = {
            name: self.buffer[o : o + size].reshape(shape)
            for (name, shape), (o, size) in zip(shapes, spans, strict=True)
        }
