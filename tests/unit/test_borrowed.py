"""Borrowed views: the same memory, no reference counting, writes reach the caller."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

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
    # the caller's arrays keep their own reference counts (still usable, freed normally)
    del grid
    assert index[0] == 7
