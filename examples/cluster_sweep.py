"""Sweeps on a cluster: ``ccmpc sweep`` on an embedded LocalCluster, resumed, and
on a Dask scheduler with workers started by hand (as on several machines).

The tutorial ``docs/tutorials/sweeps-on-a-cluster.md`` walks through this file.

The sweep: the paper's dynamic-obstacle scenario with CCMPC at two values of the
chance-constraint risk ``delta``, a few seeds each. The script

1. runs it with ``--workers 2``: an embedded LocalCluster of two worker processes
   on this machine (loopback only);
2. runs the same command again: every run is in ``runs.jsonl`` already, so
   nothing runs (this is how an interrupted sweep resumes);
3. starts ``dask scheduler`` and ``dask worker`` as separate processes, as one
   would on a head node and on each compute node, and grows the same sweep by one
   seed per grid point through them with ``--scheduler ADDRESS`` (here all on
   this machine, on loopback): only the new runs run; then stops the processes
   it started;
4. runs ``ccmpc summarize`` on the folder.

Usage::

    python examples/cluster_sweep.py               # 4 seeds, 10 s runs
    python examples/cluster_sweep.py --quick       # 1 seed (then 2), 1 s runs, 1 worker

Writes into ``--out`` (default ``runs/cluster-sweep``): ``sweep/`` (``runs.jsonl``,
``summary.md``, ``summary.json``, ``statistics.md``, ...) and ``dask/`` (the
scheduler's address file and the log of the Dask processes).
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

BIN = Path(sys.executable).parent


def tool(name: str) -> str:
    """A console script of this Python's environment (ccmpc, dask)."""
    beside = BIN / name
    found = str(beside) if beside.is_file() else shutil.which(name)
    if found is None:
        raise SystemExit(f"error: {name} is not installed")
    return found


def ccmpc(args: list[str]) -> str:
    """Run ``ccmpc ARGS``; print the command line, its output and its time."""
    print(f"$ ccmpc {' '.join(args)}", flush=True)
    t0 = time.perf_counter()
    done = subprocess.run([tool("ccmpc"), *args], capture_output=True, text=True, check=False)
    text = (done.stdout + done.stderr).rstrip()
    if text:
        print(text)
    print(f"[exit status {done.returncode}, {time.perf_counter() - t0:.1f} s]\n", flush=True)
    if done.returncode != 0:
        raise SystemExit(f"error: ccmpc {args[0]} exited with {done.returncode}")
    return text


def start_cluster(folder: Path, workers: int) -> tuple[str, list[subprocess.Popen]]:
    """``dask scheduler`` and ``dask worker`` processes on loopback; returns the
    scheduler's address and the processes (to stop them)."""
    folder.mkdir(parents=True, exist_ok=True)
    scheduler_file = folder / "scheduler.json"
    scheduler_file.unlink(missing_ok=True)
    log = (folder / "dask.log").open("w")
    common = {"stdout": log, "stderr": subprocess.STDOUT}
    dask = tool("dask")
    procs = [
        subprocess.Popen(
            [
                dask,
                "scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--no-dashboard",
                "--scheduler-file",
                str(scheduler_file),
            ],
            **common,
        )
    ]
    for _ in range(60):  # the scheduler writes its address when it listens
        if scheduler_file.is_file() and scheduler_file.stat().st_size > 0:
            break
        time.sleep(0.5)
    address = json.loads(scheduler_file.read_text())["address"]
    print(f"$ dask scheduler --host 127.0.0.1 --port 0   # listening at {address}")
    procs.append(
        subprocess.Popen(
            [
                dask,
                "worker",
                address,
                "--nworkers",
                str(workers),
                "--nthreads",
                "1",
                "--host",
                "127.0.0.1",
                "--no-dashboard",
            ],
            **common,
        )
    )
    print(f"$ dask worker {address} --nworkers {workers} --nthreads 1\n", flush=True)
    return address, procs


def stop(procs: list[subprocess.Popen]) -> None:
    """Stop the processes this script started, workers first."""
    for proc in reversed(procs):
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description="ccmpc sweep on a LocalCluster and on a scheduler.")
    p.add_argument("--runs", type=int, default=4, help="seeds per grid point")
    p.add_argument("--duration", type=float, default=10.0, help="s per run")
    p.add_argument("--workers", type=int, default=2, help="worker processes")
    p.add_argument("--quick", action="store_true", help="1 seed (then 2), 1 s runs, 1 worker")
    p.add_argument("--out", default="runs/cluster-sweep", help="output folder")
    args = p.parse_args(argv)
    if args.quick:
        args.runs, args.duration, args.workers = 1, 1.0, 1
    out = Path(args.out)
    grid = ["paper-dynamic-obstacles", "--methods", "ccmpc", "--set", "delta=0.003,0.05",
            "--duration", f"{args.duration:g}"]  # fmt: skip

    # 1-2. the embedded LocalCluster, then the same command again (resume)
    local = [*grid, "--runs", str(args.runs), "--workers", str(args.workers)]
    sweep = out / "sweep"
    ccmpc(["sweep", *local, "--out", str(sweep)])
    ccmpc(["sweep", *local, "--out", str(sweep)])

    # 3. a scheduler and workers of their own (one per machine on a real cluster);
    #    the same sweep with one more seed per point: only the new runs run
    address, procs = start_cluster(out / "dask", args.workers)
    try:
        more = [*grid, "--runs", str(args.runs + 1), "--scheduler", address]
        ccmpc(["sweep", *more, "--out", str(sweep)])
    finally:
        stop(procs)

    # 4. the statistics of the sweep
    ccmpc(["summarize", str(sweep), "--by", "delta"])
    lines = (sweep / "runs.jsonl").read_text().splitlines()
    print(f"{len(lines)} runs in {sweep / 'runs.jsonl'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
