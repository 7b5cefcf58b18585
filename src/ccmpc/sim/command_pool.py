"""The UAVs' commands of one control step on several threads, results in the UAVs' order.

The controllers of one step are independent: each reads its own estimate, its
reference and copies of the other bodies' predictions, and changes only its own
state. :class:`CommandPool` splits the UAVs into ``threads`` contiguous chunks
and runs one chunk per thread (the calling thread takes the first), each chunk
in the UAVs' order, so that every controller does the same arithmetic as in
one thread and the results are the same bit for bit. The compiled kernels that
release the GIL (numba ``nogil``) run in parallel; the Python parts of the
commands take turns on the GIL, and bound the speed-up.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

from ccmpc.errors import InvalidArgumentError

__all__ = ["CommandPool", "available_cores", "checked_threads"]

T = TypeVar("T")


def available_cores() -> int:
    """The cores this process may run on (``os.sched_getaffinity``, where the
    platform has it, else ``os.cpu_count()``)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def checked_threads(threads: int | None) -> int:
    """``threads`` (None: :func:`available_cores`); InvalidArgumentError below 1."""
    if threads is None:
        return available_cores()
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise InvalidArgumentError(f"threads must be an integer >= 1, got {threads!r}")
    return threads


class CommandPool:
    """Runs ``command(i)`` for the ``n`` UAVs i of a step on up to ``threads`` threads.

    Use it as a context manager (the threads end on exit). With one thread or
    one UAV, :meth:`map` calls the commands in order in the calling thread.
    """

    def __init__(self, threads: int, n: int) -> None:
        threads = max(1, min(int(threads), n))
        self.threads = threads
        size, extra = divmod(n, threads)
        bounds = [i * size + min(i, extra) for i in range(threads + 1)]
        self._chunks = [range(bounds[i], bounds[i + 1]) for i in range(threads)]
        self._pool = ThreadPoolExecutor(threads - 1) if threads > 1 else None

    def map(self, command: Callable[[int], T]) -> list[T]:
        """[command(0), ..., command(n - 1)], the chunks on the threads."""
        if self._pool is None:
            return [command(i) for i in self._chunks[0]]
        futures = [self._pool.submit(_run_chunk, command, c) for c in self._chunks[1:]]
        results = _run_chunk(command, self._chunks[0])
        for future in futures:  # (on an error, the pool's exit waits for the others)
            results += future.result()
        return results

    def __enter__(self) -> CommandPool:
        return self

    def __exit__(self, *exc: object) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)


def _run_chunk(command: Callable[[int], T], chunk: range) -> list[T]:
    return [command(i) for i in chunk]
