"""Progress records of kernel generation and compilation (logger ``ccmpc.compile``).

Building a solver for a new problem takes from seconds (a small OCP) to minutes
(a formation OCP): SymPy derives and writes the kernels, numba compiles them.
With a warm code cache it loads them instead, in a fraction of that. ccmpc
reports each build through the standard :mod:`logging` module, logger
``"ccmpc.compile"``, level INFO, and installs no handler: nothing is printed
unless the application configures logging (the CLI shows a progress line).

One build (of one OCP's kernels for one solver or controller) logs two records:

* at its start, ``extra={"ccmpc_phase": "start", "ccmpc_estimate_s": s}`` with
  ``s`` a rough duration (float seconds, or None) and a message such as
  ``generating and compiling the kernels of OCP 'lq' (cold cache, about 30 s)`` or
  ``loading the compiled kernels of OCP 'lq' from the cache``;
* at its end (also when it fails), ``extra={"ccmpc_phase": "end",
  "ccmpc_elapsed_s": s}`` and a message such as ``built in 28.2 s`` or
  ``loaded in 0.9 s``.

Nothing is logged when the kernels are already compiled in the process. Builds
nest (a controller builds a solver, which generates its OCP's kernels): only the
outermost one logs.

The estimate is :func:`estimate_seconds`: a model linear in the size of the
problem statement, fitted to ``benchmarks/construction_time.py`` (commit
2c02650, AMD EPYC, 2 cores shared with other jobs, ``python
benchmarks/construction_time.py --rounds 3``): cold, 36 s for the LQ problem
(662 characters), 38 s for the cart-pole (1725) and 55 s for the paper's
formation controller (180 000); warm, 0.75, 0.77 and 1.6 s. The
multiple-shooting rates are the single-shooting ones scaled by the ratio of
the two in ``benchmarks/compile_time.py``. Expect the estimate within a factor
of about two of the real time: a busy machine is slower, an idle one faster.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

__all__ = ["LOGGER_NAME", "KernelBuild", "current_build", "estimate_seconds", "kernel_build"]

#: the logger of the progress records
LOGGER_NAME = "ccmpc.compile"
_LOG = logging.getLogger(LOGGER_NAME)
_ACTIVE = threading.local()


@dataclass(frozen=True)
class _Rate:
    """Seconds = ``fixed`` + ``per_kchar`` * (problem statement size / 1000 characters)."""

    fixed: float
    per_kchar: float

    def seconds(self, size: int) -> float:
        return self.fixed + self.per_kchar * size / 1000.0


#: cold-cache rates per part of a build (calibrated, see the module docs):
#: SymPy writing the kernels, numba compiling a single- or a multiple-shooting
#: solver (the latter includes writing its template's extra kernels), and the
#: formation controller's own kernels
_COLD = {
    "generate": _Rate(0.5, 0.03),
    "single": _Rate(35.0, 0.07),
    "multiple": _Rate(41.0, 0.09),
    "controller": _Rate(1.0, 0.0),
}
#: warm-cache rates (loading numba's machine code)
_WARM = {
    "generate": _Rate(0.0, 0.0),
    "single": _Rate(0.7, 0.003),
    "multiple": _Rate(0.8, 0.004),
    "controller": _Rate(0.3, 0.0),
}


def estimate_seconds(statement_size: int, parts: tuple[str, ...], *, cold: bool) -> float:
    """Rough duration (s) of building ``parts`` (``"generate"``, ``"single"``,
    ``"multiple"``, ``"controller"``) for a problem whose statement has
    ``statement_size`` characters (:attr:`ccmpc.ocp.OCP.statement_size`), with a
    cold or a warm code cache."""
    rates = _COLD if cold else _WARM
    return sum(rates[part].seconds(statement_size) for part in parts)


class KernelBuild:
    """One build's progress: logs its start once work begins, its end when it closes.

    Args:
        name: the OCP's name (for the messages).
        statement_size: the size of its problem statement (for the estimate).
        parts: what the build covers (see :func:`estimate_seconds`).
    """

    def __init__(self, name: str, statement_size: int, parts: tuple[str, ...]) -> None:
        self.name = name
        self.statement_size = statement_size
        self.parts = parts
        self._started: float | None = None
        self._cold = False

    @property
    def started(self) -> bool:
        """True once the start record was logged."""
        return self._started is not None

    def generating(self) -> None:
        """Report that SymPy starts writing kernels (a cold build of every part)."""
        self._begin(cold=True, parts=self.parts, generate=True)

    def compiling(self, *, cold: bool) -> None:
        """Report that numba starts compiling (``cold``) or loading kernels."""
        parts = tuple(p for p in self.parts if p != "generate")
        self._begin(cold=cold, parts=parts, generate=False)

    def _begin(self, *, cold: bool, parts: tuple[str, ...], generate: bool) -> None:
        """Log the start record, unless it was logged already."""
        if self._started is not None:
            return
        self._cold = cold
        estimate = estimate_seconds(self.statement_size, parts, cold=cold)
        if cold:
            if not generate:
                verb = "compiling"
            elif parts == ("generate",):
                verb = "generating"
            else:
                verb = "generating and compiling"
            message = (
                f"{verb} the kernels of OCP {self.name!r} (cold cache, about "
                f"{_rounded(estimate)} s)"
            )
        else:
            message = f"loading the compiled kernels of OCP {self.name!r} from the cache"
        _LOG.info(message, extra={"ccmpc_phase": "start", "ccmpc_estimate_s": float(estimate)})
        self._started = time.perf_counter()

    def close(self, failed: bool = False) -> None:
        """Log the end record if the start was logged."""
        if self._started is None:
            return
        elapsed = time.perf_counter() - self._started
        self._started = None
        verb = "built" if self._cold else "loaded"
        message = f"stopped after {elapsed:.1f} s" if failed else f"{verb} in {elapsed:.1f} s"
        _LOG.info(message, extra={"ccmpc_phase": "end", "ccmpc_elapsed_s": elapsed})


def _rounded(seconds: float) -> str:
    """A duration for a message: to 5 s above 20 s, else to 1 s."""
    if seconds >= 20.0:
        return str(int(5 * round(seconds / 5)))
    return str(max(1, round(seconds)))


def current_build() -> KernelBuild | None:
    """The build under way in this thread, if any."""
    return getattr(_ACTIVE, "build", None)


@contextmanager
def kernel_build(name: str, statement_size: int, parts: tuple[str, ...]) -> Iterator[KernelBuild]:
    """A new :class:`KernelBuild` that logs its end on exit, or inside another build
    that outer build (which alone logs).

    Args:
        name: the OCP's name.
        statement_size: :attr:`ccmpc.ocp.OCP.statement_size`.
        parts: what the build covers (see :func:`estimate_seconds`).
    """
    outer = current_build()
    if outer is not None:
        yield outer
        return
    build = KernelBuild(name, statement_size, parts)
    _ACTIVE.build = build
    failed = True
    try:
        yield build
        failed = False
    finally:
        _ACTIVE.build = None
        build.close(failed)
