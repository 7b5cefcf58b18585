"""How the loop calls a controller (timed) and how a run ends.

The components' protocols and the records they pass are in
:mod:`ccmpc.components`, below both the controllers and this loop.
"""

from __future__ import annotations

import enum
import math
import time
from collections.abc import Sequence

import numpy as np

from ccmpc.components import BodyPrediction, ControlInfo, Controller, Estimate, Reference

__all__ = ["RunStatus", "timed_command"]


def timed_command(
    controller: Controller,
    t: float,
    estimate: Estimate,
    reference: Reference,
    predictions: Sequence[BodyPrediction],
) -> tuple[np.ndarray, ControlInfo, float, float]:
    """``controller.command`` timed: (u, info, decision time, whole call) in s.

    The decision time is the controller's own :attr:`ControlInfo.decision_seconds`
    where it reports one, else the whole call.
    """
    start = time.perf_counter()
    u, info = controller.command(t, estimate, reference, predictions)
    whole = time.perf_counter() - start
    decision = info.decision_seconds
    return u, info, (decision if math.isfinite(decision) else whole), whole


class RunStatus(enum.Enum):
    """How a run ended.

    Examples:
        >>> import ccmpc
        >>> ccmpc.RunStatus("collision") is ccmpc.RunStatus.COLLISION
        True
    """

    COMPLETED = "completed"  # ran to the end, no contact
    COLLISION = "collision"  # ran to the end; at least one contact (see metrics)
    NUMERICAL_FAILURE = "numerical_failure"  # a state or command became non-finite: stopped

    @property
    def message(self) -> str:
        return {
            RunStatus.COMPLETED: "completed",
            RunStatus.COLLISION: "completed with at least one collision",
            RunStatus.NUMERICAL_FAILURE: "stopped: a state or command became non-finite",
        }[self]
