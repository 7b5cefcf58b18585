"""Per-UAV-step cost of the formation MPC against its body slots.

One UAV hovers among obstacles and other UAVs placed 1-3 m around it; for each
OCP (the full one of the paper scenario: 2 obstacles + 2 UAVs, and slotted ones
of K obstacle + K' UAV slots) the controller's ``command`` (slot selection,
packing and one C/GMRES step) is timed over 300 steps, in rounds so that a
loaded machine affects every variant alike; the median per round, then the
smallest over the rounds, is reported with the cold build + compile time.

    CCMPC_CACHE_DIR=$(mktemp -d) python benchmarks/neighbourhood_cost.py 2x2 3x4

Arguments: slot counts ``KxK'`` (default 2x2 2x4 3x4); ``full`` is the
paper-size full OCP; ``KxK'-empty`` is the OCP of ``KxK'`` in the same scene but
with every other UAV 100 m away, beyond the sensing radius, so that all its UAV
slots are empty (what an empty slot costs against a filled one, same generated
code). Writes ``benchmarks/results/neighbourhood_cost.json`` (``--out FILE`` as
the first two arguments to write elsewhere) with the commit, the CPU model, the
cores and the command line (:mod:`provenance`). Not part of the test suite.
"""

from __future__ import annotations

import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

from ccmpc.avoidance.config import ControllerConfig
from ccmpc.avoidance.factory import make_controller
from ccmpc.components import Reference
from ccmpc.estimation.predictor import BodyPrediction, Estimate
from ccmpc.vehicles import AttitudeMultirotor
from ccmpc.world.obstacles import Ellipsoid
from provenance import default_out, describe, provenance, shown

STEPS, ROUNDS = 300, 3


def _scene(n_obstacles: int, n_uavs: int, rng: np.random.Generator, uav_offset: float = 0.0):
    obstacles = [Ellipsoid([0, 0, 0], [0, 0, 0], [0.4, 0.3, 0.3], [0.0, 0.0, 0.5 * k])
                 for k in range(n_obstacles)]  # fmt: skip
    cov = np.zeros((4, 6))
    cov[0, :3] = 4e-3
    cov[1, :3] = 2e-3

    def around(n, r0, r1):
        d = rng.normal(size=(n, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        return d * rng.uniform(r0, r1, size=(n, 1))

    bodies = [
        BodyPrediction(p, 0.2 * rng.normal(size=3), cov, 0.4) for p in around(n_obstacles, 1.5, 3.0)
    ]
    bodies += [
        BodyPrediction(p + uav_offset, 0.1 * rng.normal(size=3), cov, 0.1)
        for p in around(n_uavs, 1.0, 3.0)
    ]
    return obstacles, bodies, cov


def main(variants: list[str], out: Path) -> None:
    origin = provenance()
    print(describe(origin), flush=True)
    vehicle = AttitudeMultirotor()
    rng = np.random.default_rng(0)
    controllers = {}
    for name in variants:
        if name == "full":
            cfg, n_obstacles, n_uavs = ControllerConfig(), 2, 2
        else:
            k, kp = (int(v) for v in name.removesuffix("-empty").split("x"))
            cfg, n_obstacles, n_uavs = ControllerConfig(obstacle_slots=k, neighbour_slots=kp), 5, 19
        offset = 100.0 if name.endswith("-empty") else 0.0
        obstacles, bodies, cov = _scene(n_obstacles, n_uavs, rng, offset)
        start = time.perf_counter()
        ctl = make_controller(cfg, vehicle, 0.1, [0.1] * n_uavs, obstacles)
        controllers[name] = (ctl, bodies, cov, time.perf_counter() - start)
    best = {name: np.inf for name in variants}
    for _ in range(ROUNDS):
        for name, (ctl, bodies, cov, _) in controllers.items():
            times = []
            for k in range(STEPS):
                x = np.zeros(vehicle.n_x)
                start = time.perf_counter()
                ctl.command(
                    0.01 * k, Estimate(x, cov), Reference(np.full(3, 0.3), np.zeros(3)), bodies
                )
                times.append(time.perf_counter() - start)
            best[name] = min(best[name], float(np.median(times)))
    rows = []
    for name, (ctl, *_, build) in controllers.items():
        slots = ctl.neighbourhood.slot_counts if ctl.neighbourhood else "full"
        filled = None
        if ctl.neighbourhood is not None:
            filled = int(np.count_nonzero(ctl.neighbourhood.assignment >= 0))
        print(f"{name:>9}: slots {slots}, filled {filled}, build+compile {build:6.1f} s, "
              f"median command {1e3 * best[name]:.3f} ms, brakes {ctl.fallbacks}")  # fmt: skip
        rows.append({"variant": name, "slots": slots, "filled_slots_at_end": filled,
                     "build_s": build, "median_command_ms": 1e3 * best[name],
                     "brakes": ctl.fallbacks})  # fmt: skip
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    record = {"benchmark": "neighbourhood_cost", "provenance": origin,
              "steps": STEPS, "rounds": ROUNDS,
              "cpus": os.cpu_count(), "platform": platform.platform(), "rows": rows}  # fmt: skip
    tmp.write_text(json.dumps(record, indent=1))
    tmp.replace(out)
    print(f"wrote {shown(out)}")


if __name__ == "__main__":
    args = sys.argv[1:]
    target = default_out("neighbourhood_cost")
    if args[:1] == ["--out"]:
        target, args = Path(args[1]), args[2:]
    main(args or ["full", "2x2", "2x4", "3x4"], target)
