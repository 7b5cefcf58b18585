"""Sensors: noisy measurements of the true state (one file per sensor)."""

from ccmpc.sensors.degraded import DropoutSensor, LatentSensor, SkipMissing
from ccmpc.sensors.state_sensor import PositionSensor, StateSensor

__all__ = ["DropoutSensor", "LatentSensor", "PositionSensor", "SkipMissing", "StateSensor"]
