"""Shared fixtures: the example problems are compiled once per test session."""

from __future__ import annotations

import pytest

from ccmpc.examples import cartpole, hexacopter, uav_tracking
from ccmpc.ocp import compile_ocp


@pytest.fixture(scope="session")
def cartpole_compiled():
    return compile_ocp(cartpole.problem())


@pytest.fixture(scope="session")
def hexacopter_compiled():
    return compile_ocp(hexacopter.problem())


@pytest.fixture(scope="session")
def uav_compiled():
    return compile_ocp(uav_tracking.problem())
