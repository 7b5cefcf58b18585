"""Steady-state covariances of the filters, and their isotropic form.

A linear Kalman filter's covariance does not depend on the measurements, so its
steady state follows from the filter alone: :func:`steady_state` runs a copy's
predict/correct recursion with zero innovations until the covariance settles.
The ``deterministic-matched`` method uses these (made isotropic by
:func:`isotropic`) in place of the live covariances.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["isotropic", "steady_state"]


def steady_state(
    filter_: Any,
    step: Callable[[Any], None],
    max_steps: int = 20000,
    tol: float = 1e-13,
) -> Any:
    """A copy of ``filter_`` after ``step(copy)`` (one predict and correct with zero
    innovation) has been applied until its covariance P changes by less than
    ``tol`` (max abs entry) in one step; the original is untouched."""
    twin = copy.deepcopy(filter_)
    for _ in range(max_steps):
        before = twin.P.copy()
        step(twin)
        if np.max(np.abs(twin.P - before)) < tol:
            break
    return twin


def isotropic(cubic: np.ndarray) -> np.ndarray:
    """The (4, 6) covariance cubic with each coefficient's 3x3 matrix replaced by its
    mean eigenvalue times the identity (trace / 3; off-diagonal entries 0)."""
    out = np.zeros_like(cubic)
    out[:, :3] = np.mean(cubic[:, :3], axis=1, keepdims=True)
    return out
