"""The formation controller in a loop of your own, shaped like a ROS 2 node.

The tutorial ``docs/tutorials/controller-in-your-loop.md`` walks through this file.

:class:`FormationNode` is one UAV's on-board controller as a node would hold it:
callbacks take in its own measurement, the obstacle tracks and the neighbours'
broadcast predictions; a timer callback, once per sampling period, runs the
Kalman filters and the controller and returns the command, and the node's own
prediction to broadcast. It uses only the public API: ``ccmpc.controller_for``,
``ccmpc.filter_for`` (the 11-entry state estimate and the covariance cubic the
chance constraints need), ``ccmpc.tracker_for`` and ``ccmpc.reference_for``.
Nothing in it knows about ROS; in a ROS 2 node the callbacks would be
subscriptions and the timer a ``create_timer``.

The script flies the paper's dynamic-obstacle scenario with three such nodes in
a small simulator of its own (the vehicle model's equations integrated by RK4,
noisy readings), then runs the library's own simulation of the same scenario
(``ccmpc.simulate``) for comparison.

Usage::

    python examples/controller_node.py                 # 30 s, three nodes
    python examples/controller_node.py --quick         # 4 s

Prints per UAV the RMS distance to the target and the smallest obstacle
clearance, the controller's time per command, and the same figures from
``ccmpc.simulate``; writes ``--out``/node_run.json (default ``runs/controller-node``).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import sympy as sp

import ccmpc
from ccmpc.world.obstacles import Ellipsoid
from ccmpc.world.shapes import distances_to_ellipsoid


class FormationNode:
    """One UAV's controller with its filters (see the module docs).

    Args:
        scenario: the scenario the UAV flies (controller settings, vehicle model,
            noise levels, obstacles, formation).
        uav: the UAV's index in the scenario's ``[[uav]]`` list.
    """

    def __init__(self, scenario: ccmpc.Scenario, uav: int) -> None:
        self.scenario = scenario
        self.uav = uav
        self.model = scenario.vehicle
        self.sampling_time = scenario.controller.sampling_time
        self.controller = ccmpc.controller_for(scenario, uav)  # compiles or loads, once
        self.filter = ccmpc.filter_for(scenario, uav)
        self.reference = ccmpc.reference_for(scenario, uav)
        self.radius = scenario.uavs[uav].radius
        # obstacle tracks: one constant-velocity Kalman filter per obstacle, started
        # at its first reading; the sizes are the obstacles' largest semi-axes
        self.trackers: dict[int, ccmpc.ObstacleFilter] = {}
        self.obstacle_sizes = [max(o.axes) for o in scenario.obstacles]
        # the neighbours' predictions, replaced by each broadcast; until the first,
        # each neighbour is taken to be at rest at its start
        self.neighbours: dict[int, ccmpc.BodyPrediction] = {
            j: ccmpc.filter_for(scenario, j).prediction(spec.radius)
            for j, spec in enumerate(scenario.uavs)
            if j != uav
        }
        self._measurement: np.ndarray | None = None
        self._obstacle_readings: dict[int, np.ndarray] = {}

    # ------------------------------------------------------------ subscriptions
    def on_measurement(self, y: np.ndarray) -> None:
        """The vehicle's own sensor reading: the model's measured entries (for the
        paper's multirotor: position x, y, z; lagged horizontal velocity; vertical
        velocity)."""
        self._measurement = np.asarray(y, dtype=float)

    def on_obstacle(self, obstacle: int, position: np.ndarray) -> None:
        """A position reading (m) of obstacle ``obstacle`` (its index in the scenario)."""
        self._obstacle_readings[obstacle] = np.asarray(position, dtype=float)

    def on_neighbour(self, uav: int, prediction: ccmpc.BodyPrediction) -> None:
        """Another UAV's broadcast prediction (what its :meth:`on_timer` returned)."""
        self.neighbours[uav] = prediction

    # ------------------------------------------------------------ timer
    def on_timer(self, t: float) -> tuple[np.ndarray, ccmpc.ControlInfo, ccmpc.BodyPrediction]:
        """One control period at time t (s): the command to send, what the controller
        reports, and this UAV's prediction to broadcast to the others."""
        if self._measurement is not None:
            self.filter.correct(self._measurement)
            self._measurement = None
        for k, z in self._obstacle_readings.items():
            if k not in self.trackers:
                self.trackers[k] = ccmpc.tracker_for(self.scenario, k, z)
            else:
                self.trackers[k].predict(self.sampling_time)
                self.trackers[k].correct(z)
        self._obstacle_readings = {}
        # the bodies in the scenario's order: obstacles, then the other UAVs by index
        bodies = [self.trackers[k].prediction(s) for k, s in enumerate(self.obstacle_sizes)]
        bodies += [self.neighbours[j] for j in sorted(self.neighbours)]
        estimate = self.filter.estimate()  # mean (11,) and position covariance cubic (4, 6)
        u, info = self.controller.command(t, estimate, self.reference(t), bodies)
        self.filter.predict(u)  # the command is held for one period
        return u, info, self.filter.prediction(self.radius)


def vehicle_rhs(model):
    """dx/dt = f(x, u) of the vehicle model as a NumPy function (your simulator's
    plant; a real vehicle replaces it)."""
    x, u = sp.Matrix(model.state_symbols()), sp.Matrix(model.input_symbols())
    f = sp.lambdify((x, u), model.dynamics(x, u), "numpy")
    return lambda xv, uv: np.asarray(f(xv, uv), dtype=float).reshape(-1)


def clearances(scenario: ccmpc.Scenario, p: np.ndarray, t: np.ndarray) -> list[float]:
    """Each UAV's smallest gap (m) to the obstacles' true ellipsoids and to the other
    UAVs over the flight (p: (K, n_uav, 3) true positions at the times t (K,) s)."""
    radii = np.array([u.radius for u in scenario.uavs])
    gaps = np.full(p.shape[1], np.inf)
    for o in scenario.obstacles:  # the geometry helpers of ccmpc's own simulation
        shape = Ellipsoid(o.center, o.velocity, o.axes, o.euler).shape
        offset = p - (np.asarray(o.center) + np.outer(t, o.velocity))[:, None, :]
        body = offset @ shape.rotation.T  # world -> the ellipsoid's axes
        d = distances_to_ellipsoid(body.reshape(-1, 3), shape.axes).reshape(p.shape[:2])
        gaps = np.minimum(gaps, d.min(axis=0) - radii)
    for i in range(p.shape[1]):
        for j in range(p.shape[1]):
            if i != j:
                d = np.linalg.norm(p[:, i] - p[:, j], axis=1).min() - radii[i] - radii[j]
                gaps[i] = min(gaps[i], d)
    return [float(g) for g in gaps]


def fly(scenario: ccmpc.Scenario, duration: float, seed: int) -> dict:
    """Three nodes in a small simulator; returns the per-UAV figures."""
    rng = np.random.default_rng(seed)
    model, noise = scenario.vehicle, scenario.noise
    ts = scenario.controller.sampling_time
    n_steps = round(duration / ts)
    nodes = [FormationNode(scenario, i) for i in range(len(scenario.uavs))]
    f = vehicle_rhs(model)
    measured = model.measurement_indices()
    sensor_std = model.measurement_std(noise.position_std, noise.velocity_std)
    x = [node.filter.estimate().x.copy() for node in nodes]  # true states start at rest
    errors = [[] for _ in nodes]
    flown = []  # true positions (m) at each control instant
    command_ms = []
    pos = model.state.slice("position")
    lo, hi = np.array(model.input_bounds()).T
    worst_bound = 0.0
    for k in range(n_steps):
        t = k * ts
        centres = [np.asarray(o.center) + np.asarray(o.velocity) * t for o in scenario.obstacles]
        predictions = []
        flown.append([xi[pos].copy() for xi in x])
        for i, node in enumerate(nodes):
            node.on_measurement(x[i][measured] + rng.normal(size=len(measured)) * sensor_std)
            for j, c in enumerate(centres):
                node.on_obstacle(j, c + rng.normal(size=3) * noise.obstacle_position_std)
        for i, node in enumerate(nodes):
            start = time.perf_counter()
            u, _info, prediction = node.on_timer(t)
            command_ms.append((time.perf_counter() - start) * 1e3)
            worst_bound = max(worst_bound, float(np.max(np.maximum(u - hi, lo - u))))
            predictions.append(prediction)
            ref = node.reference(t)
            errors[i].append(float(np.linalg.norm(x[i][pos] - ref.position)))
            # the plant: RK4 over one period with the command held
            k1 = f(x[i], u)
            k2 = f(x[i] + ts / 2 * k1, u)
            k3 = f(x[i] + ts / 2 * k2, u)
            k4 = f(x[i] + ts * k3, u)
            x[i] = x[i] + ts / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        for i, node in enumerate(nodes):  # the broadcast: every node hears the others
            for j, p in enumerate(predictions):
                if j != i:
                    node.on_neighbour(j, p)
    return {
        "rms_m": [float(np.sqrt(np.mean(np.square(e)))) for e in errors],
        "min_clearance_m": clearances(scenario, np.array(flown), ts * np.arange(n_steps)),
        "command_median_ms": float(np.median(command_ms)),
        "command_p99_ms": float(np.percentile(command_ms, 99)),
        "worst_bound_excess": worst_bound,
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description="Three FormationNode objects in a loop of your own.")
    p.add_argument("--scenario", default="paper-dynamic-obstacles", help="built-in name or TOML")
    p.add_argument("--duration", type=float, default=None, help="s (default: the scenario's)")
    p.add_argument("--seed", type=int, default=1, help="noise seed of this script's simulator")
    p.add_argument("--quick", action="store_true", help="4 s")
    p.add_argument("--out", default="runs/controller-node", help="output folder")
    args = p.parse_args(argv)
    scenario = ccmpc.resolve_scenario(args.scenario)
    duration = args.duration or (4.0 if args.quick else scenario.duration)

    estimate = ccmpc.filter_for(scenario, 0).estimate()
    blocks = ", ".join(b.name for b in scenario.vehicle.state.blocks)
    print(
        f"estimate: x {estimate.x.shape} ({blocks}), "
        f"position covariance cubic {estimate.position_covariance_poly.shape}"
    )
    t0 = time.perf_counter()
    node = fly(scenario, duration, args.seed)
    node_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    library = ccmpc.measure(ccmpc.simulate(scenario, seed=args.seed, duration=duration))
    library_s = time.perf_counter() - t0
    for i, (rms, gap) in enumerate(zip(node["rms_m"], node["min_clearance_m"], strict=True)):
        ref = library.uavs[i]
        print(
            f"UAV {i + 1}: nodes RMS {rms:.2f} m, min clearance {gap:.3f} m | "
            f"ccmpc.simulate RMS {ref.rms_m:.2f} m, min clearance {ref.min_clearance_m:.3f} m"
        )
    print(
        f"command: median {node['command_median_ms']:.2f} ms, p99 {node['command_p99_ms']:.2f} ms; "
        f"largest bound excess {node['worst_bound_excess']:.1e}; "
        f"{duration:g} s flown in {node_s:.1f} s (ccmpc.simulate: {library_s:.1f} s)"
    )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    record = {"scenario": scenario.name, "duration_s": duration, "nodes": node,
              "simulate_rms_m": [u.rms_m for u in library.uavs]}  # fmt: skip
    (out / "node_run.json").write_text(json.dumps(record, indent=2) + "\n")
    print(f"wrote {out / 'node_run.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
