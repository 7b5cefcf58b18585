"""Checks of the solver's settings shared by the driver and the shooting cores."""

from __future__ import annotations

import numpy as np

from ccmpc.errors import ProblemDefinitionError

__all__ = ["positive_int"]


def positive_int(name: str, value: object) -> int:
    """``value`` as an int >= 1; ProblemDefinitionError naming ``name`` otherwise."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ProblemDefinitionError(f"{name} must be a positive integer, got {value!r}")
    if value < 1:
        raise ProblemDefinitionError(f"{name} must be a positive integer, got {value}")
    return int(value)
