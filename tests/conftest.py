"""Shared fixtures: the example problems are compiled once per test session.

The suite has its own code cache: a fresh temporary folder per session, set as
``CCMPC_CACHE_DIR`` before ccmpc (or numba) is imported, so what is generated
and how long the suite takes never depend on the user's ``~/.cache/ccmpc``,
and a session never writes there. ``NUMBA_CACHE_DIR`` is dropped so that
numba keeps its cache beside the generated files, in the same folder.
Subprocesses (the CLI tests, Dask workers) inherit both through the
environment, and so do pytest-xdist's workers (``-n 2``), which share the
folder. The folder is removed when the session ends.
"""

from __future__ import annotations

import os
import shutil
import tempfile

#: pytest-xdist workers share the controller process's folder (they inherit its
#: environment), so a problem compiled by one worker is loaded by the others
_WORKER = "PYTEST_XDIST_WORKER" in os.environ
SESSION_CACHE = os.environ.get("CCMPC_TEST_SESSION_CACHE") if _WORKER else None
if SESSION_CACHE is None:
    SESSION_CACHE = tempfile.mkdtemp(prefix="ccmpc-test-cache-")
    os.environ["CCMPC_TEST_SESSION_CACHE"] = SESSION_CACHE
os.environ["CCMPC_CACHE_DIR"] = SESSION_CACHE
os.environ.pop("NUMBA_CACHE_DIR", None)

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from ccmpc.examples import cartpole, hexacopter, uav_tracking  # noqa: E402
from ccmpc.ocp import compile_ocp  # noqa: E402


def pytest_report_header(config):
    return f"ccmpc code cache (fresh for this session): {SESSION_CACHE}"


def pytest_unconfigure(config):
    if not _WORKER:  # the controller process removes the folder, after every worker
        shutil.rmtree(SESSION_CACHE, ignore_errors=True)


@pytest.fixture(scope="session")
def cartpole_compiled():
    return compile_ocp(cartpole.problem())


@pytest.fixture(scope="session")
def hexacopter_compiled():
    return compile_ocp(hexacopter.problem())


@pytest.fixture(scope="session")
def uav_compiled():
    return compile_ocp(uav_tracking.problem())


def _central_difference(fun, x, eps=1e-6):
    """Central finite differences of a scalar function at x (the tests' reference)."""
    grad = np.zeros_like(x)
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = eps
        grad[i] = (fun(x + e) - fun(x - e)) / (2 * eps)
    return grad


@pytest.fixture(scope="session")
def central_difference():
    return _central_difference
