"""The slotted controller's packing routes, interleaved in one process.

Usage::

    python benchmarks/packing_routes.py [--rounds 15] [--out benchmarks/results/packing_routes.json]

What a slotted :class:`~ccmpc.avoidance.FormationMPC` does before its solver step
(choose the slots' bodies and write the parameter vector), on the inputs UAV 0 of
``swarm-20`` received at t = 0.5 s (seed 1; 5 obstacles and 19 other UAVs for 2 + 5
slots), by three routes that give the same vector bit for bit (checked):

* ``select + pack_slots``: a list of BodyPredictions, ``Neighbourhood.select``
  and ``FormationParameters.pack_slots`` (Slot objects, stacked into arrays for
  the packing kernel);
* ``list + assign + SlotPacker``: the list stacked once (``stacked_bodies``),
  then ``Neighbourhood.assign`` and ``SlotPacker.pack`` (the controller's route
  when the Python loop hands it a list);
* ``StackedPredictions + assign + SlotPacker``: the bodies as the compiled
  simulation step holds them, taken as they are (the controller's route in the
  compiled step).

All three end in the one packing kernel
(:func:`ccmpc.avoidance.parameter_packing.write_parameters`); their equality is
tested in ``tests/unit/test_packing_routes.py`` and checked here again.

Each round times 500 calls of each route in turn, so that the machine's drift
reaches all three alike; the table gives the medians over the rounds (us per
UAV-step). Run with a filled code cache (one ``swarm-20`` run first). The report
records the commit, the CPU model, the cores and the command line
(:mod:`provenance`). Not part of the test suite.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import ccmpc.avoidance.mpc_controller as mpc_controller
from ccmpc.avoidance.parameter_packing import stacked_bodies
from ccmpc.estimation.predictor import StackedPredictions
from ccmpc.files import atomic_write_json
from ccmpc.scenarios import resolve_scenario
from ccmpc.sim.simulate import simulate
from provenance import default_out, describe, provenance, shown


def _recorded_inputs():
    """(controller, t, estimate, reference, predictions) of UAV 0's first command
    after 0.5 s of ``swarm-20``."""
    captured = {}
    command = mpc_controller.FormationMPC.command

    def spy(self, t, estimate, reference, predictions):
        if t > 0.5 and not captured:
            captured["args"] = (self, t, estimate, reference, predictions)
        return command(self, t, estimate, reference, predictions)

    mpc_controller.FormationMPC.command = spy
    try:
        simulate(resolve_scenario("swarm-20"), method="ccmpc", seed=1, duration=0.6)
    finally:
        mpc_controller.FormationMPC.command = command
    return captured["args"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=15)
    parser.add_argument("--calls", type=int, default=500, help="calls per route and round")
    parser.add_argument("--out", type=Path, default=default_out("packing_routes"))
    args = parser.parse_args()
    origin = provenance()
    print(describe(origin), flush=True)
    ctl, t, est, ref, stack = _recorded_inputs()
    if type(stack) is not StackedPredictions:
        raise SystemExit("packing_routes.py: the run did not use the compiled step")
    listed = list(stack)
    own, nb, layout, packer = (
        est.position_covariance_poly,
        ctl.neighbourhood,
        ctl.layout,
        ctl._packer,
    )
    pos, vel = ctl.vehicle.position(est.x), ctl.vehicle.velocity(est.x)

    def select_pack_slots():
        slots = nb.select(pos, vel, listed)
        return layout.pack_slots(t, ref.position, ref.velocity, own, slots, ctl.kappa)

    def packer_route(bodies):
        def route():
            stacked = stacked_bodies(bodies)
            assignment = nb.assign(pos, vel, stacked.positions, stacked.velocities)
            return packer.pack(t, ref.position, ref.velocity, own, stacked, assignment,
                               ctl.kappa)  # fmt: skip

        return route

    routes = {
        "select + pack_slots": select_pack_slots,
        "list + assign + SlotPacker": packer_route(listed),
        "StackedPredictions + assign + SlotPacker": packer_route(stack),
    }
    vectors = [f().tobytes() for f in routes.values()]
    if len(set(vectors)) != 1:
        raise SystemExit("packing_routes.py: the routes wrote different vectors")
    times: dict[str, list[float]] = {k: [] for k in routes}
    for _ in range(args.rounds):
        for name, route in routes.items():
            start = time.perf_counter()
            for _ in range(args.calls):
                route()
            times[name].append((time.perf_counter() - start) / args.calls * 1e6)
    medians = {k: statistics.median(v) for k, v in times.items()}
    first = medians["select + pack_slots"]
    print(f"{'route':<44}{'us per UAV-step':>16}{'ratio':>8}")
    for name, value in medians.items():
        print(f"{name:<44}{value:>16.1f}{value / first:>8.2f}")
    atomic_write_json(
        args.out,
        {
            "benchmark": "packing_routes",
            "provenance": origin,
            "bodies": len(stack),
            "slots": list(nb.slot_counts),
            "rounds": args.rounds,
            "calls": args.calls,
            "median_us": medians,
            "rounds_us": times,
        },
    )
    print(f"\nwrote {shown(args.out)}")


if __name__ == "__main__":
    main()
