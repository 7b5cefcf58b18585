"""Running a sweep on Dask distributed, resumable, with every run recorded exactly once.

* Default: an embedded ``LocalCluster`` of W single-threaded worker processes
  listening on loopback only (127.0.0.1, no dashboard). ``scheduler=ADDRESS``
  runs the same sweep on an existing cluster (``dask scheduler`` and ``dask
  worker ADDRESS`` started by hand or by a job system).
* The client appends each result to ``runs.jsonl`` as it arrives (one whole
  line, flushed and fsynced, see :mod:`ccmpc.sweep.store`); finished keys are
  skipped when the same command runs again. Tasks carry ``retries`` so that a
  run whose worker died is run again elsewhere; the store refuses a second
  record of a key, so every run is there exactly once.
* Generated code: the client loads (or compiles) the controller's kernels once
  before submitting, so every worker that shares its on-disk cache (all of
  them in the embedded case) loads them instead of compiling them again.
* ``keep_trajectories``: each worker writes ``trajectories/<id>.npz`` beside
  runs.jsonl (atomic rename; the folder must be shared with remote workers),
  for every run or for the runs whose keys are given (``ccmpc compare`` keeps
  its first seed's). A finished run whose kept trajectory is missing (it was
  recorded without) runs again to write it; its record is not duplicated.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import time
from collections.abc import Callable, Collection, Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from ccmpc.errors import ScenarioError
from ccmpc.sweep.grid import RunSpec, apply_params, scenario_hash
from ccmpc.sweep.store import open_store

__all__ = ["SweepReport", "execute_run", "run_sweep", "trajectory_name"]


def trajectory_name(spec: RunSpec) -> str:
    """File name (no folder) of a kept trajectory: a short hash of the run key."""
    return hashlib.sha256(spec.key.encode()).hexdigest()[:16] + ".npz"


def execute_run(
    spec: dict[str, Any],
    keep_dir: str | None = None,
    compiled_step: bool = True,
    threads: int = 1,
) -> dict[str, Any]:
    """Worker task: simulate one run and return its runs.jsonl record (``compiled_step``,
    ``threads``: see :func:`~ccmpc.sim.simulate.simulate`; the record is the same
    either way)."""
    from ccmpc.files import write_trajectory
    from ccmpc.scenarios import resolve_scenario
    from ccmpc.sim.run import run_metrics
    from ccmpc.sim.simulate import simulate

    run = RunSpec(
        spec["scenario"],
        spec["method"],
        spec["seed"],
        tuple((k, v) for k, v in spec["params"]),
        spec["duration"],
        spec.get("scenario_hash"),
        spec.get("duration_s"),
    )
    base = resolve_scenario(run.scenario)
    digest = scenario_hash(base)
    if run.scenario_hash is not None and digest != run.scenario_hash:
        raise ScenarioError(
            f"{run.scenario}: not the scenario the sweep started with (hash {digest[:12]}, "
            f"expected {run.scenario_hash[:12]}): was the file edited, or does this worker "
            "see another copy?"
        )
    scenario = apply_params(base, run.params_dict)
    result = simulate(
        scenario,
        method=run.method,
        seed=run.seed,
        duration=run.duration,
        compiled_step=compiled_step,
        threads=threads,
    )
    record = {
        "scenario": run.scenario,
        "scenario_hash": run.scenario_hash,
        "method": run.method,
        "seed": run.seed,
        "params": run.params_dict,
        "duration_s": run.duration_s,
        "metrics": run_metrics(result),
    }
    if keep_dir is not None:
        name = trajectory_name(run)
        write_trajectory(Path(keep_dir) / name, result.arrays())
        record["trajectory"] = f"trajectories/{name}"
    return record


@dataclass
class SweepReport:
    """What a sweep call did."""

    total: int
    already_done: int
    ran: int
    repaired_bytes: int
    seconds: float
    first_result_s: float | None


def _warm_up(specs: list[RunSpec]) -> None:
    """Load or compile, in this process, the controller code of every distinct
    (scenario, method, params) of the sweep, so that the workers find it cached.

    Settings that only enter as run-time parameters (delta, noise, formation)
    share one compiled problem; the rest (weights, ...) compile once each.
    """
    from ccmpc.scenarios import resolve_scenario
    from ccmpc.sim.simulate import simulate

    seen = set()
    for spec in specs:
        token = (spec.scenario, spec.method, spec.params)
        if token in seen:
            continue
        seen.add(token)
        sc = apply_params(resolve_scenario(spec.scenario), spec.params_dict)
        simulate(sc, method=spec.method, duration=sc.controller.sampling_time, record_timing=False)


@contextlib.contextmanager
def _client(workers: int | None, scheduler: str | None) -> Iterator[Any]:
    """A dask Client of an embedded LocalCluster (``workers`` single-threaded processes on
    loopback, no dashboard) or of the scheduler at ``scheduler``; closed on exit."""
    from dask.distributed import Client, LocalCluster

    if scheduler is not None:
        with Client(scheduler, timeout="20s") as client:
            yield client
        return
    with (
        LocalCluster(
            n_workers=workers or os.cpu_count() or 1,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            silence_logs=logging.ERROR,
        ) as cluster,
        Client(cluster) as client,
    ):
        yield client


def run_sweep(
    specs: list[RunSpec],
    out_dir: str | os.PathLike[str],
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    keep_trajectories: bool | Collection[str] = False,
    retries: int = 3,
    progress: Callable[[int, int], None] | None = None,
    compiled_step: bool = True,
    threads: int = 1,
) -> SweepReport:
    """Run every spec not yet in ``out_dir/runs.jsonl``; append results as they arrive.

    The specs must be of one sweep (one scenario hash and duration, as
    :func:`~ccmpc.sweep.grid.build_grid` makes them); a folder holding runs of
    another sweep is refused with :class:`~ccmpc.errors.UsageError`, a corrupt
    runs.jsonl with :class:`~ccmpc.errors.DataError`. ``keep_trajectories``:
    True (every run), False (none) or the keys of the runs whose trajectories
    are kept in ``out_dir/trajectories/`` (:func:`trajectory_name`). ``compiled_step``
    False runs the Python loop (:func:`~ccmpc.sim.simulate.simulate`; same records);
    ``threads``: each run's threads for its UAVs' commands (same records).
    """
    start = time.monotonic()
    out = Path(out_dir)
    sweeps = {(s.scenario_hash, s.duration_s) for s in specs}
    if len(sweeps) > 1:
        raise ValueError("run_sweep: specs of more than one scenario hash or duration")
    sweep = next(iter(sweeps), (None, None))
    store = open_store(out / "runs.jsonl", sweep=None if sweep[0] is None else sweep)
    keep_dir = out / "trajectories"
    kept = _kept_keys(specs, keep_trajectories)
    if kept:
        keep_dir.mkdir(parents=True, exist_ok=True)
    pending = [
        s
        for s in specs
        if s.key not in store.keys
        or (s.key in kept and not (keep_dir / trajectory_name(s)).is_file())
    ]
    done_before = sum(s.key in store.keys for s in specs)
    if progress is not None:
        progress(done_before, len(specs))
    if not pending:
        return SweepReport(
            len(specs), done_before, 0, store.repaired_bytes, time.monotonic() - start, None
        )
    _warm_up(pending)  # workers on this machine (or sharing its cache) then load, not compile
    first_result = None
    ran = 0
    with _client(workers, scheduler) as client:
        futures = _submit(client, pending, str(keep_dir.resolve()), kept,
                          (compiled_step, threads), retries)  # fmt: skip
        for record in _results(futures):
            if first_result is None:
                first_result = time.monotonic() - start
            if store.append(record):  # a record is written exactly once, as it arrives
                ran += 1
            if progress is not None:
                progress(done_before + ran, len(specs))
    return SweepReport(
        len(specs), done_before, ran, store.repaired_bytes, time.monotonic() - start, first_result
    )


def _kept_keys(specs: list[RunSpec], keep_trajectories: bool | Collection[str]) -> set[str]:
    """The keys of the runs whose trajectories are kept."""
    if isinstance(keep_trajectories, bool):
        return {s.key for s in specs} if keep_trajectories else set()
    return set(keep_trajectories)


def _submit(client, pending: list[RunSpec], keep_dir: str, kept: set[str],
            loop: tuple[bool, int], retries: int) -> list:  # fmt: skip
    """One task per pending run on the cluster, named by the run's key (``loop``:
    the runs' compiled_step and threads)."""
    payloads = [{**asdict(s), "params": [list(p) for p in s.params]} for s in pending]
    keys = ["ccmpc-run-" + hashlib.sha256(s.key.encode()).hexdigest()[:20] for s in pending]
    keep_dirs = [keep_dir if s.key in kept else None for s in pending]
    return client.map(
        execute_run,
        payloads,
        keep_dirs,
        [loop[0]] * len(payloads),
        [loop[1]] * len(payloads),
        key=keys,
        retries=retries,
        pure=False,
    )


def _results(futures: list) -> Iterator[dict[str, Any]]:
    """The runs' records in the order they finish (each future released once read)."""
    from dask.distributed import as_completed

    for future in as_completed(futures):
        record = future.result()
        yield record
        future.release()
