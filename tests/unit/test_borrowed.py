"""Borrowed views: the same memory, no reference counting, writes reach the caller,
and only flat tuples of arrays are accepted."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit
from numba.core.errors import TypingError
from numba.core.unsafe.refcount import get_refcount

from ccmpc.ocp._borrowed import borrowed

pytestmark = pytest.mark.unit


@njit
def _fill_rows(*a):
    b = borrowed(a)
    grid, index = b[0], b[1]
    for i in range(grid.shape[0]):
        row = grid[i]  # a view of a borrowed array
        for j in range(row.shape[0]):
            row[j] = i * 10 + j + index[0]
    return grid.ctypes.data, index.ctypes.data, grid.shape[0], grid.shape[1], grid.strides[0]


def test_borrowed_arrays_are_the_callers_memory():
    grid = np.zeros((3, 4))
    index = np.array([7], dtype=np.int64)
    g_ptr, i_ptr, n0, n1, stride = _fill_rows(grid, index)
    assert (g_ptr, i_ptr) == (grid.ctypes.data, index.ctypes.data)
    assert (n0, n1, stride) == (3, 4, grid.strides[0])
    np.testing.assert_array_equal(grid, 7 + np.arange(3)[:, None] * 10 + np.arange(4)[None, :])


@njit
def _first_borrowed(a):
    return borrowed((a,))[0]


def test_borrowed_array_carries_no_owner():
    """Returned to Python (only in this test, while ``a`` is alive) a borrowed array
    has no base object and owns nothing: its memory-info pointer was cleared."""
    a = np.arange(5.0)
    b = _first_borrowed(a)
    assert b.base is None and not b.flags.owndata
    assert b.ctypes.data == a.ctypes.data


@njit
def _counts_after_borrowing(times):
    own = np.zeros(8)  # allocated here: numba counts its references
    before = get_refcount(own)
    total = 0.0
    for _ in range(times):
        row = borrowed((own, own))[1]
        row[0] += 1.0
        total += row[0]
    return before, get_refcount(own), total


def test_borrowing_leaves_reference_counts_balanced():
    before, after, total = _counts_after_borrowing(50)
    assert after == before
    assert total == sum(range(1, 51))


@njit
def _nested(a):
    return borrowed((a, (a,)))[0]


def test_nested_tuples_are_refused():
    with pytest.raises(TypingError):
        _nested(np.zeros(3))
