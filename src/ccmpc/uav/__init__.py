"""The UAV: the paper's attitude-command model (eq. 1) and its parameters."""

from ccmpc.uav.model import UAVParameters, uav_dynamics

__all__ = ["UAVParameters", "uav_dynamics"]
