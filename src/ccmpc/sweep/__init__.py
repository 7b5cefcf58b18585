"""The experiment engine: Monte Carlo sweeps on Dask distributed, resumable, one
runs.jsonl line per run (``ccmpc sweep``; ``ccmpc compare`` is a sweep over the
methods on the same seeds, and Table 1 a summary of it)."""

from ccmpc.sweep.grid import RunSpec, build_grid, parse_set, scenario_hash, valid_keys
from ccmpc.sweep.runner import run_sweep
from ccmpc.sweep.store import open_store
from ccmpc.sweep.summary import summarise_records, wilson_interval

__all__ = [
    "RunSpec",
    "build_grid",
    "open_store",
    "parse_set",
    "run_sweep",
    "scenario_hash",
    "summarise_records",
    "valid_keys",
    "wilson_interval",
]
