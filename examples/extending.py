"""Extending ccmpc: a vehicle model, an avoidance method and an obstacle motion of
your own, registered through public functions and flown in one scenario.

The tutorial ``docs/tutorials/extending-ccmpc.md`` walks through this file.

* Vehicle ``damped-point-mass``: a point mass commanded by its acceleration with
  linear drag, dv/dt = u - drag v, dp/dt = v (:func:`ccmpc.vehicles.register_vehicle`).
* Avoidance method ``closest-approach``: a reactive rule that looks ahead along each
  body's predicted straight-line motion, finds the closest approach within a few
  seconds and pushes the velocity sideways if that approach is too close
  (:func:`ccmpc.avoidance.registry.register_method`).
* Obstacle motion ``circling``: the obstacle flies a horizontal circle about its
  start at the speed of its initial velocity
  (:func:`ccmpc.world.motion_registry.register_motion`).

The scenario: two such vehicles swap places head-on while a sphere circles between
them. It runs with the new method and, for reference, with the built-in
``potential-field`` method (both reactive: nothing to compile but the vehicle's
dynamics). ``--mpc`` also flies it with CCMPC, which generates and compiles the
formation OCP of the new vehicle (a minute or two the first time).

Usage::

    python examples/extending.py                 # 20 s
    python examples/extending.py --quick         # 8 s
    python examples/extending.py --mpc           # + CCMPC on the new vehicle

Writes one run folder per method into ``--out`` (default ``runs/extending``).
"""

from __future__ import annotations

import argparse
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import sympy as sp

import ccmpc
from ccmpc.avoidance.registry import AvoidanceMethod, register_method
from ccmpc.vehicles import Block, NamedLayout, VehicleModel, register_vehicle
from ccmpc.world.motion_registry import register_motion


# ---------------------------------------------------------------- 1. the vehicle
@register_vehicle
@dataclass(frozen=True)
class DampedPointMass(VehicleModel):
    """dv/dt = u - drag v, dp/dt = v, |u_i| <= max_acceleration.

    Attributes:
        max_acceleration: per-axis bound on the command (m/s^2).
        drag: linear drag coefficient (1/s).
        radius: collision radius (m).
    """

    max_acceleration: float = 2.5  # m/s^2
    drag: float = 0.4  # 1/s
    radius: float = 0.15  # m

    name = "damped-point-mass"
    state = NamedLayout.of(
        Block("velocity", ("vx", "vy", "vz"), "m/s", "world-frame velocity"),
        Block("position", ("px", "py", "pz"), "m", "world-frame position"),
    )
    input = NamedLayout.of(
        Block("acceleration_command", ("a_x", "a_y", "a_z"), "m/s^2", "commanded acceleration"),
    )
    # the sensor reads position and velocity; each tuple: (block, component, noise kind)
    measured = tuple(("position", i, "position") for i in range(3)) + tuple(
        ("velocity", i, "velocity") for i in range(3)
    )
    input_weights = {"acceleration_command": "r_acceleration"}  # noqa: RUF012 (a cost weight)
    process_noise_block = "velocity"

    def dynamics(self, x, u) -> sp.Matrix:
        vx, vy, vz = x[0], x[1], x[2]
        k = self.drag
        return sp.Matrix([u[0] - k * vx, u[1] - k * vy, u[2] - k * vz, vx, vy, vz])

    def input_bounds(self) -> list[tuple[float, float]]:
        return [(-self.max_acceleration, self.max_acceleration)] * 3

    def safe_command(self, velocity, push=None) -> np.ndarray:
        """Brake: a = -v (1/s) + push, within the bounds."""
        a = -np.asarray(velocity, dtype=float) + (0.0 if push is None else push)
        return np.clip(a, -self.max_acceleration, self.max_acceleration)

    def track_velocity(self, velocity, velocity_command, gain) -> np.ndarray:
        """Fly a velocity: the drag is cancelled, the error closed at ``gain`` (1/s)."""
        v = np.asarray(velocity, dtype=float)
        a = gain * (np.asarray(velocity_command, dtype=float) - v) + self.drag * v
        return np.clip(a, -self.max_acceleration, self.max_acceleration)


# ---------------------------------------------------------------- 2. the method
LOOK_AHEAD = 3.0  # s: how far ahead the rule looks along each body's motion
PUSH_GAIN = 3.0  # 1/s: sideways speed per metre of missing clearance


def closest_approach(position, velocity, v_pref, bodies, radius, settings) -> np.ndarray:
    """The velocity command: v_pref, plus for every body whose straight-line closest
    approach within LOOK_AHEAD comes nearer than its size + radius + margin, a push
    away from it at that approach; capped at the maximum speed."""
    v = np.array(v_pref, dtype=float)
    for body in bodies:
        r = position - body.position  # from the body to us (m)
        w = v_pref - body.velocity  # our velocity relative to it (m/s)
        ww = float(w @ w)
        tc = 0.0 if ww == 0.0 else float(np.clip(-(r @ w) / ww, 0.0, LOOK_AHEAD))
        d = r + w * tc  # where we would pass it, relative to its centre
        need = body.size + radius + settings.reactive_margin
        gap = float(np.linalg.norm(d))
        if gap < need:
            away = d / gap if gap > 1e-9 else np.array([-w[1], w[0], 0.0]) / np.sqrt(ww)
            v += PUSH_GAIN * (need - gap) / (1.0 + tc) * away
    speed = float(np.linalg.norm(v))
    if speed > settings.reactive_max_speed:
        v *= settings.reactive_max_speed / speed
    return v


def _controller(config, vehicle, radius, neighbour_radii, obstacles):
    from ccmpc.avoidance.reactive import ReactiveController

    return ReactiveController(closest_approach, config, vehicle, radius)


register_method(
    AvoidanceMethod(
        name="closest-approach",
        summary="reactive: push sideways from each body's predicted closest approach",
        controller=_controller,
    )
)


# ---------------------------------------------------------------- 3. the motion
CIRCLE_RADIUS = 0.8  # m


@dataclass(frozen=True)
class Circling:
    """A horizontal circle of CIRCLE_RADIUS about the start, at the initial speed;
    the initial velocity gives the speed and the direction of travel at t = 0."""

    center: np.ndarray
    velocity: np.ndarray

    def positions(self, times: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        speed = float(np.linalg.norm(self.velocity[:2]))
        heading = np.arctan2(self.velocity[1], self.velocity[0])
        # the circle's centre is to the left of the initial heading
        pivot = self.center + CIRCLE_RADIUS * np.array([-np.sin(heading), np.cos(heading), 0.0])
        angle = heading - np.pi / 2 + speed / CIRCLE_RADIUS * np.asarray(times)
        ring = np.stack([np.cos(angle), np.sin(angle), np.zeros_like(angle)], axis=-1)
        return pivot + CIRCLE_RADIUS * ring


register_motion("circling", lambda center, velocity: Circling(center, velocity))


# ---------------------------------------------------------------- 4. a scenario
SCENARIO = """
name = "extending-swap"
duration = 20.0

[formation]
start = [0.0, 0.0, 1.0]
goal = [0.0, 0.0, 1.0]
speed = 0.0
change_start = 1.0
change_duration = 8.0      # s: the two swap their offsets

[vehicle]
model = "damped-point-mass"
drag = 0.4

[[uav]]
offset = [2.0, 0.0, 0.0]
target_offset = [-2.0, 0.0, 0.0]
radius = 0.15
[[uav]]
offset = [-2.0, 0.0, 0.0]
target_offset = [2.0, 0.0, 0.0]
radius = 0.15

[[obstacle]]
center = [0.0, -0.8, 1.0]
velocity = [0.4, 0.0, 0.0]
axes = [0.3, 0.3, 0.3]
motion = "circling"

[controller]
method = "closest-approach"
"""


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description="A vehicle, a method and a motion of your own.")
    p.add_argument("--quick", action="store_true", help="8 s instead of 20")
    p.add_argument("--mpc", action="store_true", help="also CCMPC (compiles the new OCP)")
    p.add_argument("--out", default="runs/extending", help="output folder")
    args = p.parse_args(argv)
    scenario = ccmpc.parse_scenario(tomllib.loads(SCENARIO), "extending.py")
    print(
        f"scenario {scenario.name}: vehicle {scenario.vehicle.name} "
        f"(drag {scenario.vehicle.drag} 1/s), obstacle motion {scenario.obstacles[0].motion}, "
        f"method {scenario.controller.method}"
    )
    duration = 8.0 if args.quick else scenario.duration
    methods = ["closest-approach", "potential-field"] + (["ccmpc"] if args.mpc else [])
    for method in methods:
        t0 = time.perf_counter()
        result = ccmpc.simulate(scenario, method=method, duration=duration, seed=1)
        folder = Path(args.out) / method
        m = ccmpc.write_run(result, folder)
        final = ", ".join(f"{u['rms_m']:.2f}" for u in m["uavs"])
        clearance = min(u["min_clearance_m"] for u in m["uavs"])
        print(
            f"{method}: RMS per UAV {final} m, min clearance {clearance:.3f} m, "
            f"collisions {m['collisions']} ({time.perf_counter() - t0:.1f} s) -> {folder}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
