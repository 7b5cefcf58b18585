"""Deterministic MPC: a fixed safety distance d_safe (eq. 17, distance form)."""

from ccmpc.avoidance.registry import AvoidanceMethod

ORDER = 10
METHOD = AvoidanceMethod(
    name="deterministic",
    summary="deterministic MPC: a fixed safety distance d_safe (eq. 17, distance form)",
)
