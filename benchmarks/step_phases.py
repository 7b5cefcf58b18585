"""Wall time per phase of a simulation step, measured by wrapping the phases' functions.

:func:`timed_phases` replaces, for the duration of a ``with`` block, the functions
that do each phase of the compiled simulation step by timed wrappers
(``time.perf_counter`` around each call) and sums their seconds per phase. A
wrapper costs about a microsecond per call, small beside the phases it times.

Phases (seconds summed over the run; the controllers' parts summed over the UAVs):

* ``solver``: the C/GMRES steps (:meth:`SolverSession.step`, the generated kernels
  and their Python driver);
* ``neighbourhood``: the slot assignment (:meth:`Neighbourhood.assign`);
* ``packing``: the parameter vector of the slots (:meth:`SlotPacker.pack`);
* ``margins``, ``plan``: the controller's diagnostics for the logs (the chance
  margins of every body; the plan's predicted states);
* ``filters``: readings, filter corrections and the bodies' predictions
  (``fast_loop._observe_all``), plus the plants' and filters' time updates
  (``fast_loop._advance``);
* ``records``: the encounter records and the state log (``RunLog.team_encounters``,
  ``RunLog.state``);
* ``log``: the per-UAV command log (``RunLog.command``);
* ``loop``: the whole :func:`ccmpc.sim.loop.run_loop`.

Not part of the package: a sibling module of the benchmark scripts.
"""

from __future__ import annotations

import contextlib
import time
from collections import defaultdict
from collections.abc import Iterator

#: phase -> (module, object name, attribute) of the functions it wraps
PHASES = {
    "solver": [("ccmpc.avoidance.solver_session", "SolverSession", "step")],
    "neighbourhood": [("ccmpc.avoidance.neighbourhood", "Neighbourhood", "assign")],
    "packing": [("ccmpc.avoidance.slot_packing", "SlotPacker", "pack")],
    "margins": [("ccmpc.avoidance.mpc_controller", None, "logged_margins")],
    "plan": [("ccmpc.avoidance.solver_session", "SolverSession", "predicted_states")],
    "filters": [
        ("ccmpc.sim.fast_loop", None, "_observe_all"),
        ("ccmpc.sim.fast_loop", None, "_advance"),
    ],
    "records": [
        ("ccmpc.sim.log", "RunLog", "team_encounters"),
        ("ccmpc.sim.log", "RunLog", "state"),
    ],
    "log": [("ccmpc.sim.log", "RunLog", "command")],
    "loop": [("ccmpc.sim.simulate", None, "run_loop")],
}


def _timed(function, seconds: defaultdict, phase: str):
    def wrapper(*args, **kwargs):
        start = time.perf_counter()
        try:
            return function(*args, **kwargs)
        finally:
            seconds[phase] += time.perf_counter() - start

    return wrapper


@contextlib.contextmanager
def timed_phases() -> Iterator[defaultdict]:
    """Within the block, the phases' functions are timed; yields phase -> seconds
    (a phase whose functions this tree has not is left out)."""
    import importlib

    seconds: defaultdict = defaultdict(float)
    undo = []
    for phase, targets in PHASES.items():
        for module_name, owner_name, attribute in targets:
            try:  # a tree without this function (an older commit): the phase is not timed
                module = importlib.import_module(module_name)
                owner = module if owner_name is None else getattr(module, owner_name)
                original = getattr(owner, attribute)
            except (ImportError, AttributeError):
                continue
            setattr(owner, attribute, _timed(original, seconds, phase))
            undo.append((owner, attribute, original))
    try:
        yield seconds
    finally:
        for owner, attribute, original in reversed(undo):
            setattr(owner, attribute, original)
