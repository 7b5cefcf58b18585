"""Compact encounter records: in a slotted OCP only the slots' bodies are recorded,
with the values of a recording of every pair; the metrics, the calibration and
``ccmpc view`` read the compact layout and the earlier dense one alike."""

from __future__ import annotations

import numpy as np
import pytest

from ccmpc.analysis.encounters import (
    calibration_counts,
    encounters,
    pair_clearance,
    record_clearance,
    run_encounters,
)
from ccmpc.analysis.pair_records import COMPACT_NAMES, dense_arrays, pair_records
from ccmpc.files import load_trajectory, write_trajectory
from ccmpc.scenarios import builtin_scenario
from ccmpc.sim.assembly import assemble
from ccmpc.sim.log import RunLog
from ccmpc.sim.loop import run_loop
from ccmpc.sim.records import EncounterRecorder, slot_assignments
from ccmpc.sim.simulate import _prepared, simulate

pytestmark = pytest.mark.integration


def _recorded_run(name: str, duration: float, slotted: bool, compiled: bool = True):
    """A short run of ``name`` whose records keep the slots' bodies (``slotted``) or
    every pair; returns (the recorder, the true positions, the loop's controllers)."""
    scenario, cfg, seed, t = _prepared(builtin_scenario(name), None, 1, duration, None)
    loop = assemble(scenario, cfg, seed, t)
    controllers = [v.controller for v in loop.vehicles]
    kept = slot_assignments(controllers) if slotted else None
    records = EncounterRecorder(
        t.size,
        len(loop.vehicles),
        [o.ellipsoid().transform for o in scenario.obstacles],
        [u.radius for u in scenario.uavs],
        cfg.erfinv_term,
        cfg.horizon,
        kept=kept,
    )
    log = RunLog(t, len(loop.vehicles), scenario.vehicle.n_u, len(loop.obstacles), False, records)
    run_loop(loop, log, None, compiled=compiled)
    return records, log.p, controllers


@pytest.mark.parametrize("compiled", [True, False])
def test_slotted_records_are_the_every_pair_records_on_the_slots(compiled):
    slotted, p, controllers = _recorded_run("swarm-20", 0.2, True, compiled)
    every, p_every, _ = _recorded_run("swarm-20", 0.2, False, compiled)
    assert np.array_equal(p, p_every)  # the records do not touch the flight
    K, n, B = every.shape
    assert every.count == K * n * B
    slots = sum(c.neighbourhood.assignment.size for c in controllers)
    assert 0 < slotted.count <= K * slots < K * n * B
    compact, dense = slotted.records(), every.dense()
    at = (compact.step, compact.uav, compact.body)
    assert np.array_equal(compact.chance_g, dense["chance_g"][at], equal_nan=True)
    assert np.array_equal(
        compact.violation_probability, dense["violation_probability"][at], equal_nan=True
    )
    assert np.array_equal(compact.in_violating_halfspace, dense["in_violating_halfspace"][at])
    # records in (step, UAV, body) order, at most once per pair and step
    key = (compact.step.astype(np.int64) * n + compact.uav) * B + compact.body
    assert np.all(np.diff(key) > 0)


def test_unslotted_records_hold_every_pair_and_read_as_the_dense_layout(tmp_path):
    result = simulate(builtin_scenario("paper-dynamic-obstacles"), seed=1, duration=0.3)
    arrays = result.arrays()
    records = pair_records(arrays)
    K, n, B = records.shape
    assert records.step.size == K * n * B
    clearance = record_clearance(arrays)
    assert np.array_equal(clearance, pair_clearance(arrays).reshape(-1))
    # the same run in the dense layout of earlier versions, through a file
    old = {k: v for k, v in arrays.items() if k not in COMPACT_NAMES.values()}
    old.update(dense_arrays(records))
    old["clearance"] = pair_clearance(arrays)
    write_trajectory(tmp_path / "old.npz", old)
    read = load_trajectory(tmp_path / "old.npz")
    assert "record_step" not in read
    assert calibration_counts(read) == calibration_counts(arrays)
    assert run_encounters(read) == run_encounters(arrays) == encounters(read["clearance"])
    again = pair_records(read)
    for field in ("step", "uav", "body", "chance_g", "violation_probability"):
        assert np.array_equal(getattr(again, field), getattr(records, field), equal_nan=True)


def test_view_reads_compact_and_dense_runs(tmp_path):
    pytest.importorskip("rerun")
    from ccmpc.analysis import rerun_view

    result = simulate(builtin_scenario("paper-dynamic-obstacles"), seed=1, duration=0.2)
    arrays = result.arrays()
    arrays[COMPACT_NAMES["clearance"]] = record_clearance(arrays)
    old = {k: v for k, v in arrays.items() if k not in COMPACT_NAMES.values()}
    old.update(dense_arrays(pair_records(arrays)))
    logged = {}
    for name, a in (("compact", arrays), ("dense", old)):
        path = rerun_view.write_recording(a, tmp_path / f"{name}.rrd")
        logged[name] = rerun_view.read_recording(path)
    for entity in ("/margins/g_uav/uav2", "/margins/g_obstacle/uav2", "/margins/clearance_m/uav2"):
        compact = np.array(logged["compact"][entity].components["Scalars:scalars"])
        dense = np.array(logged["dense"][entity].components["Scalars:scalars"])
        assert compact.size > 0 and np.array_equal(compact, dense, equal_nan=True)
