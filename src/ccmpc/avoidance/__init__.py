"""Collision-avoidance terms of the cost: chance constraints (eqs. 9-11)."""

from ccmpc.avoidance.chance import chance_constraint_obstacle, chance_constraint_uav, chance_margin

__all__ = ["chance_constraint_obstacle", "chance_constraint_uav", "chance_margin"]
