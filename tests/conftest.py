"""Shared fixtures: the example problems are compiled once per test session.

The suite has its own code cache: a fresh temporary folder per session, set as
``CCMPC_CACHE_DIR`` before ccmpc (or numba) is imported, so what is generated
and how long the suite takes never depend on the user's ``~/.cache/ccmpc``,
and a session never writes there. ``NUMBA_CACHE_DIR`` is dropped so that
numba keeps its cache beside the generated files, in the same folder.
Subprocesses (the CLI tests, Dask workers) inherit both through the
environment, and so do pytest-xdist's workers (``-n 2``), which share the
folder. The folder is removed when the session ends.

For development, ``CCMPC_TEST_CACHE_DIR=DIR`` makes the suite use (and keep) the
folder DIR instead, so that repeated runs of a few tests load what an earlier run
compiled; CI never sets it.
"""

from __future__ import annotations

import os
import shutil
import tempfile

#: pytest-xdist workers share the controller process's folder (they inherit its
#: environment), so a problem compiled by one worker is loaded by the others
_WORKER = "PYTEST_XDIST_WORKER" in os.environ
SESSION_CACHE = os.environ.get("CCMPC_TEST_SESSION_CACHE") if _WORKER else None
_KEPT = os.environ.get("CCMPC_TEST_CACHE_DIR")
if SESSION_CACHE is None and _KEPT:
    os.makedirs(_KEPT, exist_ok=True)
    SESSION_CACHE = _KEPT
    os.environ["CCMPC_TEST_SESSION_CACHE"] = SESSION_CACHE
elif SESSION_CACHE is None:
    SESSION_CACHE = tempfile.mkdtemp(prefix="ccmpc-test-cache-")
    os.environ["CCMPC_TEST_SESSION_CACHE"] = SESSION_CACHE
os.environ["CCMPC_CACHE_DIR"] = SESSION_CACHE
os.environ.pop("NUMBA_CACHE_DIR", None)

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import sympy as sp  # noqa: E402

from ccmpc.examples import cartpole, hexacopter, uav_tracking  # noqa: E402
from ccmpc.ocp import OCP, compile_ocp  # noqa: E402


def pytest_report_header(config):
    kind = "kept (CCMPC_TEST_CACHE_DIR)" if _KEPT else "fresh for this session"
    return f"ccmpc code cache ({kind}): {SESSION_CACHE}"


def pytest_unconfigure(config):
    if not _WORKER and not _KEPT:  # the controller removes the folder, after every worker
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


@pytest.fixture(scope="session")
def integrator_ocp():
    """The scalar integrator of the docstring examples (same statement, same name): the
    tests that only need some small problem share its compiled kernels with them."""
    x, u = sp.symbols("x u")
    return OCP([x], [u], [], [u], (x**2 + u**2) / 2, x**2 / 2, name="integrator")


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


# --- synthetic runs.jsonl records (the statistics tests) ---------------------------------


def _synthetic_metrics(method="ccmpc", seed=1, rms=1.0, **kw):
    """A metrics.json object of a 2-UAV run; keyword arguments override fields."""
    uav = {
        "convergence_time_s": kw.pop("conv", 20.0),
        "orbital_length_m": kw.pop("length", 9.0),
        "rms_m": rms,
        "min_clearance_m": kw.pop("clearance", 0.3),
        "tracking_power_above_0p5hz_m2": 1e-4,
        "input_total_variation_per_s": 0.5,
    }
    data = {
        "scenario": "swap-2",
        "method": method,
        "seed": seed,
        "duration_s": 10.0,
        "uavs": [{"id": 1, **uav}, {"id": 2, **uav, "rms_m": rms + 0.5}],
        "collisions": 0,
        "collision_steps": 0,
        "collision_steps_during": {"nominal": 0, "recovery": 0, "brake": 0},
        "uav_steps": 2002,
        "min_separation_m": 0.5,
        "fallbacks": 0,
        "recoveries": 0,
        "solver_status": {"CONVERGED": 2002},
        "chance_margin_m": {"first_stage": 0.04, "last_stage": 0.3},
        "solve_time_ms": {"mean": 0.4, "p99": 0.9, "max": 1.3},
        "status": "completed",
        "encounters": 2,
        "encounters_with_collision": 0,
        "calibration": [[100, 0, 1e-8]] + [[0, 0, 0.0]] * 8,
    }
    data.update(kw)
    return data


def _synthetic_record(method="ccmpc", seed=1, params=None, **kw):
    return {
        "scenario": "swap-2",
        "method": method,
        "seed": seed,
        "params": params or {},
        "metrics": _synthetic_metrics(method, seed, **kw),
    }


@pytest.fixture(scope="session")
def metrics():
    """Builds a metrics.json object of a 2-UAV run: ``metrics(method, seed, rms, **overrides)``."""
    return _synthetic_metrics


@pytest.fixture(scope="session")
def record():
    """Builds a runs.jsonl record: ``record(method, seed, params, rms=..., **overrides)``."""
    return _synthetic_record
