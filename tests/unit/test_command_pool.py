"""CommandPool (sim/command_pool.py): every UAV's command once, results in the UAVs'
order, contiguous chunks per thread; the thread count's checks."""

from __future__ import annotations

import threading

import pytest

from ccmpc.errors import InvalidArgumentError
from ccmpc.sim.command_pool import CommandPool, available_cores, checked_threads

pytestmark = pytest.mark.unit


@pytest.mark.parametrize(("threads", "n"), [(1, 5), (2, 5), (3, 7), (4, 2), (2, 1)])
def test_results_come_in_order_from_contiguous_chunks(threads, n):
    where: dict[int, int] = {}

    def command(i: int) -> int:
        where[i] = threading.get_ident()
        return i * i

    with CommandPool(threads, n) as pool:
        assert pool.map(command) == [i * i for i in range(n)]
        assert pool.map(command) == [i * i for i in range(n)]  # reusable step after step
        chunks = pool._chunks
    used = min(threads, n)
    # min(threads, n) contiguous chunks of sizes within one, covering every UAV once
    assert len(chunks) == used and [i for c in chunks for i in c] == list(range(n))
    assert max(map(len, chunks)) - min(map(len, chunks)) <= 1
    for chunk in chunks:  # each chunk on one thread, the first on the caller's
        assert len({where[i] for i in chunk}) == 1
    assert where[0] == threading.get_ident()
    assert (len(set(where.values())) > 1) == (used > 1)


def test_an_error_in_a_command_reaches_the_caller():
    def command(i: int) -> int:
        if i == 3:
            raise ValueError("boom")
        return i

    with CommandPool(2, 4) as pool, pytest.raises(ValueError, match="boom"):
        pool.map(command)


def test_thread_counts_are_checked():
    assert checked_threads(None) == available_cores() >= 1
    assert checked_threads(3) == 3
    for bad in (0, -1, 1.5, True):
        with pytest.raises(InvalidArgumentError):
            checked_threads(bad)
