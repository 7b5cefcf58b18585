"""The ``ccmpc`` command line: one handler per command.

Commands: ``run``, ``compare``, ``sweep``, ``summarize``, ``scenarios``, ``check``,
``animate``, ``view`` and the solver ``demo`` (their arguments are declared in
:mod:`ccmpc.cli_parser`; the work itself lives in :mod:`ccmpc.sim`,
:mod:`ccmpc.sweep` and :mod:`ccmpc.analysis`). Exit status 0 on success; 2 for
bad input (a scenario, flag or output folder: ScenarioError, UsageError, ConfigError; or a corrupt
file read back: DataError) with one line on stderr naming the file, key or
flag and no traceback; 3 for a numerical failure (SolverError); 1 for an
internal error (a bug: Python's traceback).
Results are written to temporary names and renamed at the end, so a failed run
never overwrites what an output folder already holds.

On a terminal, stderr shows a progress bar while a command runs and a spinner
while ccmpc compiles its kernels (:mod:`ccmpc.cli_progress`); redirected, it
shows neither.
"""

from __future__ import annotations

import argparse
import os
import select
import shutil
import sys
from pathlib import Path

from ccmpc.cli_parser import build_parser
from ccmpc.cli_progress import ProgressBar, StatusLine, compile_spinner
from ccmpc.errors import CcmpcError, DataError, SolverError, UsageError

__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_INTERNAL_ERROR",
    "EXIT_NUMERICAL_FAILURE",
    "build_parser",
    "main",
]

#: exit statuses: 0 success; 1 internal error (a bug: Python's own traceback);
#: 2 bad input (one line naming the file, key or flag); 3 a run failed numerically
#: (a solver error that the controller's recovery and brake did not absorb)
EXIT_INTERNAL_ERROR = 1
EXIT_BAD_INPUT = 2
EXIT_NUMERICAL_FAILURE = 3
#: stdout was closed by its reader (a pipe into `head`): the shell's status for SIGPIPE
EXIT_BROKEN_PIPE = 141


def _progress_bar(ns: argparse.Namespace, label: str) -> ProgressBar:
    """A progress bar on the command's status line (which :func:`main` sets up)."""
    return ProgressBar(label, getattr(ns, "status_line", None))


def _with_settings(scenario, settings: list[str]):
    """The scenario with ``ccmpc run --set KEY=VALUE`` applied (one value per key)."""
    from ccmpc.sweep.grid import apply_params, parse_set

    params: dict = {}
    for text in settings:
        key, values = parse_set(text)
        if len(values) != 1:
            raise UsageError(f"--set {key}: `ccmpc run` takes one value (a sweep takes several)")
        for k in key.split("+"):
            if k in params:
                raise UsageError(f"--set {k}: given twice")
            params[k] = values[0]
    return apply_params(scenario, params) if params else scenario


def cmd_run(ns: argparse.Namespace) -> int:
    from ccmpc.scenarios import resolve_scenario
    from ccmpc.sim.run import write_run
    from ccmpc.sim.simulate import simulate

    scenario = _with_settings(resolve_scenario(ns.scenario), ns.set)
    method = ns.method or scenario.controller.method
    seed = scenario.seed if ns.seed is None else ns.seed
    name = f"{scenario.name}-{method}-seed{seed}" + "".join(
        "-" + text.replace("/", "_").replace(" ", "") for text in ns.set
    )  # a run with --set does not land in the folder of the run without
    out = _out_folder(ns.out, Path("runs") / name)
    bar = _progress_bar(ns, f"{scenario.name} {method} seed {seed}")
    try:
        result = simulate(
            scenario,
            method=method,
            seed=seed,
            duration=ns.duration,
            progress=bar,
            record_timing=not ns.no_timing,
            plant=ns.plant,
            compiled_step=not ns.python_loop,
            threads=ns.threads,
        )
    finally:
        bar.close()
    metrics = write_run(result, out)
    print(f"{scenario.name}, {method}, seed {seed}, {metrics['duration_s']:.1f} s -> {out}")
    _print_run_metrics(metrics)
    if metrics["status"] == "numerical_failure":
        print(
            f"ccmpc: numerical failure: the run stopped at t = {metrics['duration_s']:.2f} s "
            "(a state or command became non-finite); its files are written",
            file=sys.stderr,
        )
        return EXIT_NUMERICAL_FAILURE
    return 0


def _print_run_metrics(metrics: dict) -> None:
    """The per-UAV and whole-run lines `ccmpc run` prints after its first line."""
    from ccmpc.ocp.status import SolverStatus

    for u in metrics["uavs"]:
        conv = u["convergence_time_s"]
        clearance = u["min_clearance_m"]  # None: no obstacle and no other UAV
        print(
            f"  UAV {u['id']}: convergence {'-' if conv is None else f'{conv:.1f} s'}, "
            f"orbital length {u['orbital_length_m']:.2f} m, RMS {u['rms_m']:.2f} m, "
            "min clearance "
            + ("- (no other bodies)" if clearance is None else f"{clearance:.3f} m")
        )
    margin = metrics["chance_margin_m"]
    print(
        f"  chance margin (mean tightening): first stage {margin['first_stage']:.3f} m, "
        f"last stage {margin['last_stage']:.3f} m"
    )
    separation = metrics["min_separation_m"]  # None: a single UAV
    print(
        f"  collisions {metrics['collisions']}, min separation "
        f"{'- (no other UAV)' if separation is None else f'{separation:.3f} m'}, "
        f"solve time mean {metrics['solve_time_ms']['mean']:.2f} ms "
        f"(p99 {metrics['solve_time_ms']['p99']:.2f} ms)"
    )
    refused = {
        k: v for k, v in metrics["solver_status"].items() if SolverStatus[k].failed
    }  # steps the solver refused, by status
    lost = metrics["solver_status"].get("UNCONVERGED", 0)
    print(
        f"  solver: {metrics['recoveries']} recoveries, {metrics['fallbacks']} brakes "
        f"(fallbacks), refused steps {refused or 'none'}, unconverged stretches {lost}"
    )


def _report_repair(report, out: Path) -> None:
    """Say so when resuming cut a torn last line off runs.jsonl."""
    if report.repaired_bytes:
        print(
            f"repaired a torn last line of {out / 'runs.jsonl'} "
            f"({report.repaired_bytes} bytes kept in runs.jsonl.torn)"
        )


def _out_folder(text: str | None, default: Path) -> Path:
    out = Path(text) if text else default
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: exists and is not a folder")
    return out


def _methods(text: str | None) -> list[str]:
    """``--methods a,b`` (default: the paper's Table 1 pair), checked by build_grid."""
    if text is None:
        from ccmpc.analysis.compare import PAPER_METHODS

        return list(PAPER_METHODS)
    return [m.strip() for m in text.split(",") if m.strip()]


def _sweep_progress(bar: ProgressBar):
    def progress(done: int, total: int) -> None:
        bar(done / total if total else 1.0)

    return progress


def _report_line(report) -> str:
    rate = report.ran / (report.seconds / 60) if report.ran else 0.0
    return (
        f"{report.total} runs in the grid: {report.already_done} already done, "
        f"{report.ran} run now in {report.seconds:.1f} s ({rate:.1f} runs/min)"
    )


def cmd_compare(ns: argparse.Namespace) -> int:
    """Table 1: a sweep over the methods on the same seeds (runs.jsonl, resumable); the
    first seed of each method is also written in full as ``<method>-seed<S>/``."""
    from ccmpc.analysis.compare import table_from_records
    from ccmpc.analysis.run_records import record_key
    from ccmpc.scenarios import resolve_scenario
    from ccmpc.sweep.grid import build_grid
    from ccmpc.sweep.runner import run_sweep
    from ccmpc.sweep.store import open_store

    scenario = resolve_scenario(ns.scenario)
    methods = _methods(ns.methods)
    plant = [("plant", [ns.plant])] if ns.plant else []
    specs = build_grid(
        ns.scenario, methods, plant, ns.runs, ns.seed, ns.duration, resolved=scenario
    )
    reference = _compare_reference(ns.reference, methods)  # checked before any run
    out = _out_folder(ns.out, Path("runs") / f"{scenario.name}-compare-{ns.runs}")
    first = [s for s in specs if s.seed == ns.seed]  # kept in full (trajectory, figure)
    bar = _progress_bar(ns, f"{scenario.name} compare")
    try:
        report = run_sweep(
            specs,
            out,
            workers=ns.jobs,
            keep_trajectories={s.key for s in first},
            threads=ns.threads,
            progress=_sweep_progress(bar),
        )
    finally:
        bar.close()
    _report_repair(report, out)
    by_key = {record_key(r): r for r in open_store(out / "runs.jsonl").records}
    records = [by_key[s.key] for s in specs]  # run_sweep recorded every one of them
    _write_first_seeds(out, first, by_key)
    seeds = list(range(ns.seed, ns.seed + ns.runs))
    table = table_from_records(scenario.name, seeds, methods, records)
    stats = _compare_statistics(records, reference, scenario.controller.delta)
    text, written = _write_compare_outputs(out, records, table, stats)
    print(text, end="")
    print(_report_line(report))
    print(
        f"wrote {out / 'table.md'}, {out / 'table.json'}, "
        + ", ".join(str(p) for p in written)
        + f", {out / 'runs.jsonl'}"
    )
    return 0


def _write_first_seeds(out: Path, first, by_key: dict) -> None:
    """Each method's first seed in full (``<method>-seed<S>/``) from its kept trajectory."""
    from ccmpc.analysis.run_records import record_metrics
    from ccmpc.files import load_trajectory
    from ccmpc.sim.run import write_run_files
    from ccmpc.sweep.runner import trajectory_name

    for spec in first:
        kept = out / "trajectories" / trajectory_name(spec)
        try:
            arrays = load_trajectory(kept)
        except DataError as exc:
            raise DataError(f"{exc}; delete it and rerun to run that seed again") from None
        metrics = record_metrics(by_key[spec.key])
        write_run_files(arrays, metrics, out / f"{spec.method}-seed{spec.seed}")


def _write_compare_outputs(out: Path, records, table, stats) -> tuple[str, list[Path]]:
    """runs.json, table.json, table.md and the statistics' files of a compare; the
    tables' text and the statistics' paths."""
    from ccmpc.analysis.compare import table_markdown
    from ccmpc.analysis.report import encounters_markdown, paired_markdown, write_statistics
    from ccmpc.analysis.run_records import record_metrics
    from ccmpc.files import atomic_write_bytes, atomic_write_json

    # runs.json: every run's metrics.json object, by method then seed (from runs.jsonl)
    atomic_write_json(out / "runs.json", [record_metrics(r).to_dict() for r in records])
    atomic_write_json(out / "table.json", table)
    written = write_statistics(stats, out)
    text = "\n".join(
        [
            table_markdown(table),
            paired_markdown(stats.paired),
            encounters_markdown(stats.encounters),
        ]
    )
    atomic_write_bytes(out / "table.md", text.encode())
    return text, written


def _compare_reference(reference: str | None, methods: list[str]) -> str:
    """compare's reference method: --reference (one of --methods), else ccmpc if
    compared, else the first of --methods."""
    if reference is None:
        return "ccmpc" if "ccmpc" in methods else methods[0]
    if reference not in methods:
        raise UsageError(f"--reference {reference}: not among --methods ({','.join(methods)})")
    return reference


def _compare_statistics(records, reference: str, delta: float):
    """compare's paired differences against ``reference``, per-encounter rates and
    calibration of these records (one group: compare sweeps no setting)."""
    from ccmpc.analysis.groups import runs_from_records
    from ccmpc.analysis.report import statistics

    return statistics(runs_from_records(records), reference, (), default_delta=delta)


def cmd_sweep(ns: argparse.Namespace) -> int:
    from ccmpc.analysis.run_records import record_key
    from ccmpc.files import atomic_write_bytes, atomic_write_json
    from ccmpc.scenarios import resolve_scenario
    from ccmpc.sweep.grid import apply_params, build_grid, parse_set
    from ccmpc.sweep.runner import run_sweep
    from ccmpc.sweep.store import open_store
    from ccmpc.sweep.summary import plot_summary, summarise_records, summary_markdown

    scenario = resolve_scenario(ns.scenario)
    sets = [parse_set(text) for text in ns.set]
    if ns.plant:
        sets.append(("plant", [ns.plant]))
    methods = _methods(ns.methods)
    specs = build_grid(ns.scenario, methods, sets, ns.runs, ns.seed, ns.duration, resolved=scenario)
    for spec in {s.params: s for s in specs}.values():
        apply_params(scenario, spec.params_dict)  # bad values fail before any run
    out = _out_folder(ns.out, Path(ns.out))
    bar = _progress_bar(ns, f"sweep {scenario.name}")
    try:
        report = run_sweep(
            specs,
            out,
            workers=ns.workers,
            scheduler=ns.scheduler,
            keep_trajectories=ns.keep_trajectories,
            threads=ns.threads,
            progress=_sweep_progress(bar),
        )
    finally:
        bar.close()
    _report_repair(report, out)
    keys = {s.key for s in specs}
    store = open_store(out / "runs.jsonl")
    records = [r for r in store.records if record_key(r) in keys]
    summary = summarise_records(records)
    summary["scenario"] = scenario.name
    summary["scenario_hash"] = specs[0].scenario_hash
    summary["duration_s"] = specs[0].duration_s
    atomic_write_json(out / "summary.json", summary)
    atomic_write_bytes(
        out / "summary.md", summary_markdown(summary, f"Sweep of {scenario.name}").encode()
    )
    plot_summary(records, summary, out)
    print(_report_line(report))
    print(f"wrote {out / 'runs.jsonl'}, {out / 'summary.md'}, {out / 'summary.json'}")
    return 0


def _by_keys(text: str | None) -> list[str] | None:
    """``--by a,b`` (None: every swept setting; ``none``: no grouping)."""
    if text is None:
        return None
    keys = [k.strip() for k in text.split(",") if k.strip()]
    if not keys:
        raise UsageError("--by: no key given")
    return [] if keys == ["none"] else keys


def _scenario_delta(records) -> float | None:
    """The delta of the records' scenario where it is a built-in one (for the
    calibration plot's delta line when delta was not swept); None otherwise."""
    from ccmpc.scenarios import resolve_scenario

    names = {r.get("scenario") for r in records}
    if len(names) != 1:
        return None
    try:
        return resolve_scenario(names.pop()).controller.delta
    except (CcmpcError, OSError, TypeError):
        return None  # a TOML file that moved, or not a scenario name at all


def cmd_summarize(ns: argparse.Namespace) -> int:
    """Paired differences, collisions per encounter and the calibration curve of the
    runs in SWEEP_DIR/runs.jsonl (read only): paired.json, encounters.json,
    calibration.json, calibration.png and statistics.md in --out (default SWEEP_DIR)."""
    from ccmpc.analysis.groups import read_runs, resolve_by, runs_from_records
    from ccmpc.analysis.report import (
        choose_reference,
        statistics,
        statistics_markdown,
        write_statistics,
    )
    from ccmpc.files import atomic_write_bytes

    folder = Path(ns.sweep_dir)
    records, torn = read_runs(folder)
    try:
        runs = runs_from_records(records)
    except DataError as exc:
        raise DataError(f"{folder / 'runs.jsonl'}: {exc}") from None
    reference = choose_reference(runs, ns.reference)
    by = resolve_by(runs, _by_keys(ns.by))
    out = _out_folder(ns.out, folder)
    stats = statistics(
        runs,
        reference,
        by,
        interval=ns.interval,
        include_braked=ns.include_braked,
        default_delta=_scenario_delta(records),
    )
    written = write_statistics(stats, out)
    scenarios = ", ".join(sorted({str(r.get("scenario")) for r in records}))
    text = statistics_markdown(stats, f"Statistics of {folder} ({scenarios}, {len(runs)} runs)")
    atomic_write_bytes(out / "statistics.md", text.encode())
    written.append(out / "statistics.md")
    print(text, end="")
    if torn:
        print(f"left out a torn last line of {folder / 'runs.jsonl'} ({torn} bytes)")
    print("wrote " + ", ".join(str(p) for p in written))
    return 0


def cmd_scenarios(ns: argparse.Namespace) -> int:
    """``ccmpc scenarios [list]``: the built-ins, one line each; ``show NAME``: one's TOML."""
    from ccmpc.scenarios import builtin_toml, describe_builtins

    if getattr(ns, "scenarios_command", None) == "show":
        text = builtin_toml(ns.name)  # ScenarioError naming the built-ins for another name
        sys.stdout.write(text if text.endswith("\n") else text + "\n")
        return 0
    rows = describe_builtins()
    width = max(len(name) for name, _ in rows)
    for name, text in rows:
        print(f"{name:<{width}}  {text}")
    return 0


def cmd_check(ns: argparse.Namespace) -> int:
    from ccmpc.scenarios import load_scenario

    scenario = load_scenario(ns.file)
    print(
        f"{ns.file}: ok ({scenario.name}: {len(scenario.uavs)} UAVs, "
        f"{len(scenario.obstacles)} obstacles, {scenario.duration:g} s)"
    )
    return 0


def cmd_animate(ns: argparse.Namespace) -> int:
    from ccmpc.analysis.plots import animate
    from ccmpc.files import load_trajectory

    run_dir = Path(ns.run_dir)
    path = run_dir / "trajectory.npz"
    if not path.is_file():
        raise UsageError(f"{run_dir}: no trajectory.npz (is it a `ccmpc run` folder?)")
    arrays = load_trajectory(path)  # DataError naming the file if it is corrupt
    written = [animate(arrays, run_dir / "animation.gif")]
    if not ns.no_mp4 and shutil.which("ffmpeg"):
        written.append(animate(arrays, run_dir / "animation.mp4"))
    print("wrote " + ", ".join(str(w) for w in written))
    return 0


def cmd_view(ns: argparse.Namespace) -> int:
    from ccmpc.analysis import rerun_view

    rerun_view.require_rerun()  # UsageError naming the extra, before reading anything
    arrays, texts = rerun_view.load_run(ns.run_dir)  # UsageError / DataError naming the file
    run_dir = Path(ns.run_dir)
    out = Path(ns.out) if ns.out else run_dir / rerun_view.RECORDING_NAME
    rerun_view.write_recording(arrays, out, name=run_dir.resolve().name, texts=texts)
    print(f"wrote {out}")
    if not ns.no_open and rerun_view.display_available():
        rerun_view.open_viewer(out)
        print("opened the rerun viewer")
    return 0


def _one_line(exc: BaseException) -> str:
    """The error's message on one line (a message never spans lines on stderr)."""
    return "; ".join(line.strip() for line in str(exc).splitlines() if line.strip())


def cmd_demo(ns: argparse.Namespace) -> int:
    """``ccmpc demo cartpole``: the cart-pole swing-up with C/GMRES."""
    from ccmpc.examples import cartpole_demo

    args = [] if ns.out is None else ["--out", ns.out]
    if ns.duration is not None:
        args += ["--duration", repr(ns.duration)]
    return cartpole_demo.main(args, prog="ccmpc demo cartpole")


def _reader_left(stream) -> bool:
    """Whether ``stream`` is a pipe whose reading end is closed."""
    if not hasattr(select, "poll"):
        return True  # no poll (Windows): a broken pipe is stdout's
    try:
        poller = select.poll()
        poller.register(stream.fileno(), select.POLLOUT)
        return any(events & select.POLLERR for _, events in poller.poll(0))
    except (OSError, ValueError):  # no file descriptor (captured output)
        return False


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``ccmpc`` console script."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    ns = parser.parse_args(argv)
    if ns.command is None:
        parser.print_help(sys.stderr)
        return 2
    handler = {
        "run": cmd_run,
        "compare": cmd_compare,
        "sweep": cmd_sweep,
        "summarize": cmd_summarize,
        "scenarios": cmd_scenarios,
        "check": cmd_check,
        "animate": cmd_animate,
        "view": cmd_view,
        "demo": cmd_demo,
    }[ns.command]
    try:
        ns.status_line = StatusLine(sys.stderr)
        with compile_spinner(ns.status_line):  # cleared before any message below
            status = handler(ns)
        sys.stdout.flush()  # a reader that closed the pipe is met here, not at exit
        return status
    except SolverError as exc:
        print(f"ccmpc: numerical failure: {_one_line(exc)}", file=sys.stderr)
        return EXIT_NUMERICAL_FAILURE
    except CcmpcError as exc:  # ScenarioError, UsageError, DataError, ConfigError, ...
        print(f"ccmpc: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("ccmpc: interrupted; nothing was overwritten", file=sys.stderr)
        return 130
    except BrokenPipeError:
        if not _reader_left(sys.stdout):
            raise  # another pipe or socket: an internal error
        # stdout's reader left early (`ccmpc scenarios show X | head`): no error at exit
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_BROKEN_PIPE


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
