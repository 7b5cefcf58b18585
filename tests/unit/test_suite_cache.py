"""The test suite's own code cache (tests/conftest.py): never the user's ~/.cache/ccmpc,
shared with subprocesses, numba's cache beside the generated modules."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ccmpc.ocp import default_cache_dir

pytestmark = pytest.mark.unit


def user_cache() -> Path:
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg).expanduser() if xdg else Path.home() / ".cache") / "ccmpc"


def test_the_suite_uses_its_own_cache_folder(uav_compiled):
    cache = default_cache_dir()
    assert os.environ.get("CCMPC_CACHE_DIR") == str(cache)
    assert cache.resolve() != user_cache().resolve()
    assert user_cache().resolve() not in cache.resolve().parents
    assert "NUMBA_CACHE_DIR" not in os.environ
    assert uav_compiled.path.parent == cache  # generated here ...
    x = np.zeros(uav_compiled.n_x)
    uav_compiled.dynamics(0.0, x, np.zeros(uav_compiled.n_u), np.zeros(uav_compiled.n_p))
    assert list(cache.glob("__pycache__/*.nbi")), "numba's cache is not beside the module"


def test_subprocesses_inherit_the_suite_cache():
    code = "from ccmpc.ocp import default_cache_dir; print(default_cache_dir())"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == str(default_cache_dir())
