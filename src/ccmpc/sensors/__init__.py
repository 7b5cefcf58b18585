"""Sensors: noisy measurements of the true state (one file per sensor)."""

from ccmpc.sensors.state_sensor import PositionSensor, StateSensor

__all__ = ["PositionSensor", "StateSensor"]
