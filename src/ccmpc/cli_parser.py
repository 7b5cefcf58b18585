"""The ``ccmpc`` command line's arguments: one declaration per flag, with its help
and, for each command, example command lines in the epilog.

:func:`build_parser` only declares (no file, cache or import of the solver is
touched), so the documentation can generate the CLI reference from it.
"""

from __future__ import annotations

import argparse
import sys
import textwrap

from ccmpc import __version__
from ccmpc.avoidance.registry import method_names
from ccmpc.scenarios.sections import PLANT_MODELS as PLANT_CHOICES

__all__ = ["build_parser"]

#: what a SCENARIO argument accepts, in every command's help
SCENARIO_HELP = "built-in name (see `ccmpc scenarios`) or a scenario TOML file"


class _Parser(argparse.ArgumentParser):
    """argparse with exit status 2 and a one-line message (its default is also 2)."""

    def error(self, message: str):
        self.print_usage(sys.stderr)
        self.exit(2, f"{self.prog}: error: {message}\n")


class _HelpFormatter(argparse.HelpFormatter):
    """Wraps a one-line paragraph (a description) to the terminal; keeps a paragraph of
    several lines (the examples of an epilog) line by line as written."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        paragraphs = []
        for paragraph in text.split("\n\n"):
            if "\n" in paragraph.strip("\n"):
                paragraphs.append(textwrap.indent(paragraph, indent))
            else:
                paragraphs.append(super()._fill_text(paragraph, width, indent))
        return "\n\n".join(paragraphs)


def _examples(*lines: str) -> str:
    """An epilog listing example command lines (``#`` lines are comments)."""
    text = "\n".join(f"  {line}" for line in lines)
    return "examples:\n" + text.replace("\n    ", "\n      ")  # continuation lines


def _checked(flag: str, convert, noun: str, valid, requirement: str, show_text: bool):
    """An argparse type: ``convert(text)``, refused with a message naming ``flag`` when it
    is not ``noun`` or not ``valid`` (shown as ``requirement``, with the text or value)."""

    def parse(text: str):
        try:
            value = convert(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{flag} must be {noun}, got {text!r}") from None
        if not valid(value):
            shown = text if show_text else value
            raise argparse.ArgumentTypeError(f"{flag} must be {requirement}, got {shown}")
        return value

    return parse


def _positive_float(flag: str):
    """A finite number > 0."""
    return _checked(flag, float, "a number", lambda v: 0 < v < float("inf"), "positive", True)


def _positive_int(flag: str):
    """An integer >= 1."""
    return _checked(flag, int, "an integer", lambda v: v >= 1, ">= 1", False)


#: a noise seed: an integer >= 0
_seed = _checked("--seed", int, "an integer", lambda v: v >= 0, ">= 0", False)


#: --duration of compare and sweep
EACH_RUN_DURATION = "simulated time of each run, s (default: the scenario's duration)"


def _add_run_settings(parser, duration_help: str, seed_help: str, seed_default) -> None:
    """--plant, --seed, --duration and --threads, as run, compare and sweep take them."""
    parser.add_argument(
        "--plant",
        choices=PLANT_CHOICES,
        default=None,
        help="the true vehicle (default: the scenario's plant.model)",
    )
    parser.add_argument("--seed", type=_seed, default=seed_default, help=seed_help)
    parser.add_argument(
        "--duration", type=_positive_float("--duration"), default=None, help=duration_help
    )
    parser.add_argument(
        "--threads",
        type=_positive_int("--threads"),
        default=1,
        help="threads for the UAVs' commands within a control step, same results; "
        "only the compiled kernels run in parallel, the Python parts of the commands "
        "take turns",
    )


def build_parser() -> argparse.ArgumentParser:
    """The ``ccmpc`` argument parser (declarations only, no side effects)."""
    parser = _Parser(
        prog="ccmpc",
        description="Chance-constrained MPC for multi-UAV formations, solved by C/GMRES.",
        formatter_class=_HelpFormatter,
        epilog=_examples(
            "ccmpc scenarios",
            "ccmpc run paper-dynamic-obstacles",
            "ccmpc compare paper-dynamic-obstacles --runs 5",
            "ccmpc COMMAND --help",
        )
        + "\n\nexit status: 0 ok, 1 internal error, 2 bad input, 3 numerical failure",
    )
    parser.add_argument("--version", action="version", version=f"ccmpc {__version__}")
    sub = parser.add_subparsers(
        dest="command", metavar="COMMAND", parser_class=_Parser, help="one of:"
    )
    _add_run(sub)
    _add_compare(sub)
    _add_sweep(sub)
    _add_summarize(sub)
    _add_scenarios(sub)
    _add_check(sub)
    _add_animate(sub)
    _add_view(sub)
    _add_demo(sub)
    return parser


def _command(sub, name: str, help: str, description: str, examples: list[str]):
    return sub.add_parser(
        name,
        help=help,
        description=description,
        epilog=_examples(*examples),
        formatter_class=_HelpFormatter,
    )


def _add_run(sub) -> None:
    run = _command(
        sub,
        "run",
        help="simulate one scenario with one method",
        description="Simulate one scenario with one method and write trajectory.npz, "
        "metrics.json and trajectory.png to the output folder; prints a summary.",
        examples=[
            "ccmpc run paper-dynamic-obstacles",
            "ccmpc run paper-dynamic-obstacles --method deterministic --seed 2 --duration 10",
            "ccmpc run mine.toml --set delta=0.01 --out runs/mine-delta",
            "ccmpc run paper-dynamic-obstacles --no-timing --out runs/ref",
        ],
    )
    run.add_argument("scenario", help=SCENARIO_HELP)
    run.add_argument(
        "--method",
        choices=method_names(),
        default=None,
        help="the avoidance method (default: the scenario's, controller.method)",
    )
    _add_run_settings(
        run,
        "simulated time, s (default: the scenario's duration)",
        "noise seed, >= 0 (default: the scenario's seed)",
        None,
    )
    run.add_argument(
        "--out", default=None, help="output folder (default runs/<name>-<method>-seed<S>)"
    )
    run.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help=(
            "change one setting (repeatable), any key `ccmpc sweep --set` accepts, one "
            "value each: e.g. --set communication.neighbours=plan --set delta=0.01"
        ),
    )
    run.add_argument(
        "--no-timing",
        action="store_true",
        help="write solve times as zeros: two runs with one seed give identical bytes",
    )
    run.add_argument(
        "--python-loop",
        action="store_true",
        help="call the plants, sensors and filters one by one in Python instead of the "
        "compiled step (same results bit for bit, slower; for checking)",
    )


def _add_compare(sub) -> None:
    cmp_ = _command(
        sub,
        "compare",
        help="the methods on the same noise seeds (a resumable sweep): Table 1",
        description="Run the methods on the same K noise seeds and write the paper's "
        "Table 1 (table.md, table.json), the paired differences and the runs (runs.jsonl); "
        "the first seed of each method is kept in full as <method>-seed<S>/. Rerun with "
        "the same --out to resume.",
        examples=[
            "ccmpc compare paper-dynamic-obstacles --runs 5 --out runs/table1",
            "ccmpc compare swap-2 --runs 20 --jobs 2 --methods ccmpc,potential-field",
        ],
    )
    cmp_.add_argument("scenario", help=SCENARIO_HELP)
    cmp_.add_argument(
        "--runs",
        type=_positive_int("--runs"),
        default=5,
        help="seeds per method, K (default 5)",
    )
    _add_run_settings(cmp_, EACH_RUN_DURATION, "first seed (seeds S..S+K-1)", 1)
    cmp_.add_argument(
        "--methods",
        default=None,
        metavar="M1,M2,...",
        help=f"methods to compare, of {','.join(method_names())} "
        "(default: ccmpc,deterministic as in the paper's Table 1)",
    )
    cmp_.add_argument(
        "--jobs", type=_positive_int("--jobs"), default=1, help="worker processes (Dask)"
    )
    cmp_.add_argument(
        "--reference",
        default=None,
        metavar="M",
        help="method the others are paired against (default: ccmpc if compared, else the "
        "first of --methods)",
    )
    cmp_.add_argument(
        "--out",
        default=None,
        help="output folder; rerun to resume (default runs/<name>-compare-<K>)",
    )


def _add_sweep(sub) -> None:
    sweep = _command(
        sub,
        "sweep",
        help="Monte Carlo sweep on Dask, resumable (runs.jsonl)",
        description="Run every seed at every point of a grid of settings on Dask (an "
        "embedded LocalCluster, or a running scheduler) and append one JSON line per "
        "finished run to OUT/runs.jsonl; writes summary.md and summary.json. Rerunning "
        "with the same --out runs only what is missing.",
        examples=[
            "ccmpc sweep paper-dynamic-obstacles --runs 10 \\\n"
            "    --set delta=0.01,0.05,0.1 --out runs/delta",
            "ccmpc sweep swap-2 --runs 4 --set communication.loss=0,0.3 --workers 2 \\\n"
            "    --out runs/loss",
            "ccmpc sweep swarm-20 --runs 8 --scheduler tcp://10.0.0.5:8786 --out runs/swarm",
        ],
    )
    sweep.add_argument("scenario", help=SCENARIO_HELP)
    sweep.add_argument(
        "--runs", type=_positive_int("--runs"), required=True, help="seeds per grid point"
    )
    sweep.add_argument(
        "--methods",
        default=None,
        metavar="M1,M2,...",
        help=f"methods, of {','.join(method_names())} (default: ccmpc,deterministic)",
    )
    sweep.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=V1,V2,...",
        help=(
            "a swept setting (repeatable); the grid is their product; "
            "KEY1+KEY2=V1,... sets several keys to each value (one axis)"
        ),
    )
    _add_run_settings(sweep, EACH_RUN_DURATION, "first seed", 1)
    where = sweep.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        type=_positive_int("--workers"),
        default=None,
        help="worker processes of the embedded LocalCluster (default: cores)",
    )
    where.add_argument("--scheduler", default=None, help="address of a running dask scheduler")
    sweep.add_argument(
        "--keep-trajectories",
        action="store_true",
        help="also keep every run's trajectory.npz in OUT/trajectories/",
    )
    sweep.add_argument("--out", required=True, help="output folder; rerun to resume")


def _add_summarize(sub) -> None:
    summ = _command(
        sub,
        "summarize",
        help="paired differences, collisions per encounter and the calibration curve "
        "of a finished sweep or compare folder",
        description="Read SWEEP_DIR/runs.jsonl (it is not changed) and write paired.json, "
        "encounters.json, calibration.json, calibration.png and statistics.md.",
        examples=[
            "ccmpc summarize runs/delta",
            "ccmpc summarize runs/delta --by delta --interval bootstrap",
        ],
    )
    summ.add_argument("sweep_dir", help="a folder holding runs.jsonl")
    summ.add_argument(
        "--reference", default=None, metavar="M", help="method paired against (default: ccmpc)"
    )
    summ.add_argument(
        "--by",
        default=None,
        metavar="KEY1,KEY2,...",
        help="group by these swept settings only, pooling the others (default: every "
        "swept setting; `delta` = controller.delta; `none`: pool everything)",
    )
    summ.add_argument(
        "--interval",
        choices=["t", "bootstrap"],
        default="t",
        help="interval of the mean paired difference (default t; bootstrap: seeded "
        "percentile, 10 000 resamples)",
    )
    summ.add_argument(
        "--include-braked",
        action="store_true",
        help="keep runs that braked in the paired metrics and the method's encounter rate",
    )
    summ.add_argument("--out", default=None, help="output folder (default: SWEEP_DIR)")


def _add_scenarios(sub) -> None:
    scen = _command(
        sub,
        "scenarios",
        help="list the built-in scenarios, or print one's TOML",
        description="List the built-in scenarios with one line each (the default), or "
        "print one's TOML to copy and edit.",
        examples=[
            "ccmpc scenarios",
            "ccmpc scenarios show paper-dynamic-obstacles > mine.toml",
            "ccmpc check mine.toml",
        ],
    )
    actions = scen.add_subparsers(
        dest="scenarios_command", metavar="ACTION", parser_class=_Parser, help="one of:"
    )
    _command(
        actions,
        "list",
        help="the built-in scenarios, one line each (the default)",
        description="List the built-in scenarios with one line each.",
        examples=["ccmpc scenarios list"],
    )
    show = _command(
        actions,
        "show",
        help="print a built-in scenario's TOML",
        description="Print a built-in scenario's TOML file to stdout, to copy and edit.",
        examples=[
            "ccmpc scenarios show paper-dynamic-obstacles > mine.toml",
            "ccmpc scenarios show swarm-20 | less",
        ],
    )
    show.add_argument("name", help="a built-in scenario's name (`ccmpc scenarios` lists them)")


def _add_check(sub) -> None:
    check = _command(
        sub,
        "check",
        help="validate a scenario TOML file",
        description="Validate a scenario TOML file: prints a one-line summary, or what is "
        "wrong by key (exit status 2).",
        examples=[
            "ccmpc check mine.toml",
            "ccmpc scenarios show paper-formation-change > v.toml",
            "ccmpc check v.toml",
        ],
    )
    check.add_argument("file", help="the scenario TOML file")


def _add_animate(sub) -> None:
    anim = _command(
        sub,
        "animate",
        help="animation of a finished run (GIF, MP4 with ffmpeg)",
        description="Write RUN_DIR/animation.gif (and animation.mp4 where ffmpeg is "
        "available) from a finished run's trajectory.npz.",
        examples=[
            "ccmpc animate runs/paper-dynamic-obstacles-ccmpc-seed1",
            "ccmpc animate runs/mine --no-mp4",
        ],
    )
    anim.add_argument("run_dir", help="a `ccmpc run` output folder (holding trajectory.npz)")
    anim.add_argument(
        "--no-mp4", action="store_true", help="GIF only, even where ffmpeg is available"
    )


def _add_view(sub) -> None:
    view = _command(
        sub,
        "view",
        help="3D rerun recording of a finished run (rerun-sdk)",
        description="Write a 3D rerun recording (.rrd) of a finished run and open the "
        "rerun viewer where a display is available (needs the `view` extra).",
        examples=[
            "ccmpc view runs/paper-dynamic-obstacles-ccmpc-seed1",
            "ccmpc view runs/mine --no-open --out mine.rrd",
        ],
    )
    view.add_argument("run_dir", help="a `ccmpc run` output folder (holding trajectory.npz)")
    view.add_argument("--out", help="the .rrd to write (default: RUN_DIR/recording.rrd)")
    view.add_argument("--no-open", action="store_true", help="write the .rrd only, open no viewer")


def _add_demo(sub) -> None:
    demo = _command(
        sub,
        "demo",
        help="run a solver demo (cartpole)",
        description="Run a demo of the C/GMRES solver: the cart-pole swing-up prints the "
        "solver, the result and the time per update, and saves a figure.",
        examples=[
            "ccmpc demo cartpole",
            "ccmpc demo cartpole --duration 5 --out swing-up.png",
        ],
    )
    demo.add_argument("name", choices=["cartpole"], help="the demo")
    demo.add_argument("--out", default=None, help="figure file, PNG (default cartpole.png)")
    demo.add_argument(
        "--duration",
        type=_positive_float("--duration"),
        default=None,
        help="simulated time, s (default: the demo's, 10 s)",
    )
