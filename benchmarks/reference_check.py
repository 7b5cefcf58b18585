"""Byte-identical reference check: two commits (or trees) give the same run outputs.

Usage::

    python benchmarks/reference_check.py --other-commit REV [--quick] [--keep DIR]
    python benchmarks/reference_check.py --other-src OTHER_TREE/src [--quick] [--keep DIR]
    python benchmarks/reference_check.py --this-commit REV1 --other-commit REV2 [--quick]

Runs the reference set with ``ccmpc run ... --seed 1 --no-timing`` (solve times
written as zeros, so that two runs of the same code give the same bytes) once
with this tree's ``src`` and once with the other tree's, each run in a
process of its own, the two trees alternating (this tree first for the first
run, the other first for the next, and so on), and compares ``trajectory.npz``
and ``metrics.json`` of each pair byte for byte. The reference set:

* every built-in scenario (``src/ccmpc/scenarios/builtin``), its own method,
  8 s of simulated time;
* ``paper-dynamic-obstacles``, CCMPC and deterministic, its full 30 s.

``--quick`` runs ``paper-dynamic-obstacles``, CCMPC and deterministic, 8 s
only. ``--other-commit REV`` checks REV out with ``git worktree add`` into a
temporary folder, which is removed afterwards; ``--other-src DIR`` takes a
tree's ``src`` folder as it is. "This tree" is the working tree's ``src``
(uncommitted edits included), or with ``--this-commit REV`` a worktree of REV.
Each child checks that it imported ``ccmpc`` from the tree it was given. Both
trees use the environment's code cache (``CCMPC_CACHE_DIR``): a generated
module's name hashes the problem, the template and the generator, so trees
whose generated code differs do not share modules; the package's own numba
functions are cached beside each tree's sources, so the first run of a fresh
worktree compiles them (minutes).

Prints, per run and file, ``identical`` or ``differs``; for a differing
``trajectory.npz`` the arrays that differ with the largest absolute difference
of each, for a differing ``metrics.json`` the keys that differ (with the
difference of numbers); then a table of every run. Writes the same as JSON
(``--json``, default ``benchmarks/results/reference_check.json``) with the
provenance (commit, CPU, cores, command) and both trees' commits. Exit
status 0 if every file of every run is identical, 1 if any differs or a run
failed, 2 on bad input (a missing tree, an unknown revision). Not part of the
test suite; see CONTRIBUTING.md.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from provenance import (
    REPOSITORY,
    default_out,
    describe,
    provenance,
    recorded_path,
    shown,
    tree_commit,
)

#: the files of a run that must not move
FILES = ("trajectory.npz", "metrics.json")
#: differences listed per file at most (the count of the rest is printed)
SHOWN = 8

#: the child: import ccmpc from the given tree (checked), then the CLI
_CHILD = r"""
import sys
from pathlib import Path
import ccmpc
where = Path(ccmpc.__file__).resolve().parent.parent
if where != Path(sys.argv[1]).resolve():
    sys.exit(f"reference_check: ccmpc imported from {where}, not {sys.argv[1]}")
from ccmpc.cli import main
sys.exit(main(sys.argv[2:]))
"""


#: simulated time of the short runs, s
SHORT_S = 8.0
#: the built-in scenarios' folder of this tree
BUILTIN = REPOSITORY / "src" / "ccmpc" / "scenarios" / "builtin"
#: the paper's scenario and the methods of its Table 1
PAPER, PAPER_METHODS = "paper-dynamic-obstacles", ("ccmpc", "deterministic")


@dataclass(frozen=True)
class Run:
    """One run of the reference set."""

    scenario: str
    method: str | None = None  # None: the scenario's
    duration_s: float | None = None  # None: the scenario's

    @property
    def name(self) -> str:
        """The run's folder name (unique in a set)."""
        length = "full" if self.duration_s is None else f"{self.duration_s:g}s"
        return f"{self.scenario}-{self.method or 'default'}-{length}"

    def arguments(self, out: Path) -> list[str]:
        """The ``ccmpc`` arguments of this run, writing into ``out``."""
        args = ["run", self.scenario, "--seed", "1", "--no-timing"]
        if self.method is not None:
            args += ["--method", self.method]
        if self.duration_s is not None:
            args += ["--duration", f"{self.duration_s:g}"]
        return [*args, "--out", str(out)]

    def label(self) -> str:
        method = self.method or "its own method"
        length = "its duration" if self.duration_s is None else f"{self.duration_s:g} s"
        return f"{self.scenario}, {method}, seed 1, {length}"


def quick_set() -> tuple[Run, ...]:
    """The paper's scenario, both methods of Table 1, short."""
    return tuple(Run(PAPER, method, SHORT_S) for method in PAPER_METHODS)


def reference_set(builtin: Path = BUILTIN) -> tuple[Run, ...]:
    """Every built-in scenario short with its own method, then the paper's scenario
    in full with both methods of Table 1."""
    names = sorted(path.stem for path in builtin.glob("*.toml"))
    return (
        *(Run(name, None, SHORT_S) for name in names),
        *(Run(PAPER, method) for method in PAPER_METHODS),
    )


class BadInputError(Exception):
    """A missing tree or an unknown revision (exit status 2)."""


# ------------------------------------------------------------------ the trees
def _check_tree(src: Path, what: str) -> Path:
    if not (src / "ccmpc" / "__init__.py").is_file():
        raise BadInputError(f"{what} {src}: no ccmpc package there")
    return src.resolve()


def add_worktree(revision: str, folder: Path, flag: str = "--other-commit") -> Path:
    """``git worktree add --detach folder revision`` in this repository; its src
    (``flag``: the option that named the revision, for the messages)."""
    resolved = subprocess.run(
        [
            "git",
            "-C",
            str(REPOSITORY),
            "rev-parse",
            "--verify",
            "--quiet",
            f"{revision}^{{commit}}",
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    if resolved.returncode != 0:
        raise BadInputError(f"{flag} {revision}: not a commit of this repository")
    done = subprocess.run(
        ["git", "-C", str(REPOSITORY), "worktree", "add", "--detach", str(folder), revision],
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode != 0:
        raise BadInputError(
            f"{flag} {revision}: git worktree add failed: {done.stderr.strip().splitlines()[-1:]}"
        )
    return _check_tree(folder / "src", f"{flag} {revision}:")


def remove_worktree(folder: Path) -> None:
    """Undo :func:`add_worktree` (the folder and git's record of it)."""
    subprocess.run(
        ["git", "-C", str(REPOSITORY), "worktree", "remove", "--force", str(folder)],
        capture_output=True,
        check=False,
    )
    shutil.rmtree(folder, ignore_errors=True)
    subprocess.run(
        ["git", "-C", str(REPOSITORY), "worktree", "prune"], capture_output=True, check=False
    )


# ------------------------------------------------------------------ the runs
def run_once(src: Path, run: Run, out: Path, work: Path) -> tuple[int, float, str]:
    """(exit status, wall seconds, last stderr line) of one run with ``src`` first on
    ``PYTHONPATH``, in a fresh process whose working folder is ``work``."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(src) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    command = [sys.executable, "-c", _CHILD, str(src), *run.arguments(out)]
    start = time.perf_counter()
    done = subprocess.run(command, cwd=work, env=env, capture_output=True, text=True, check=False)
    tail = (done.stderr.strip().splitlines() or [""])[-1]
    return done.returncode, time.perf_counter() - start, tail


# ------------------------------------------------------------- comparisons
def _largest_difference(a: np.ndarray, b: np.ndarray) -> str:
    """How two arrays of one name differ, in a few words."""
    if a.shape != b.shape:
        return f"shape {a.shape} against {b.shape}"
    if a.dtype != b.dtype:
        return f"dtype {a.dtype} against {b.dtype}"
    if not (np.issubdtype(a.dtype, np.number) or a.dtype == np.bool_):
        return "values differ"
    x, y = a.astype(np.float64), b.astype(np.float64)
    nan_mismatch = int(np.count_nonzero(np.isnan(x) != np.isnan(y)))
    both = ~(np.isnan(x) | np.isnan(y))
    diff = np.abs(x[both] - y[both])
    finite = diff[np.isfinite(diff)]
    parts = [f"largest |difference| {finite.max():.3g}" if finite.size else "no finite difference"]
    parts.append(f"{int(np.count_nonzero(diff))} of {a.size} entries")
    if nan_mismatch:
        parts.append(f"NaN in one only at {nan_mismatch} entries")
    return ", ".join(parts)


def compare_npz(this: Path, other: Path) -> list[str]:
    """The arrays that differ between two trajectory.npz (empty: the arrays agree)."""
    with np.load(this, allow_pickle=False) as a, np.load(other, allow_pickle=False) as b:
        names_a, names_b = set(a.files), set(b.files)
        lines = [f"{n}: only in this tree" for n in sorted(names_a - names_b)]
        lines += [f"{n}: only in the other tree" for n in sorted(names_b - names_a)]
        for name in sorted(names_a & names_b):
            x, y = a[name], b[name]
            same = x.shape == y.shape and x.dtype == y.dtype
            if same and np.issubdtype(x.dtype, np.inexact):
                same = np.array_equal(x, y, equal_nan=True)
            elif same:
                same = np.array_equal(x, y)
            if not same:
                lines.append(f"{name}: {_largest_difference(x, y)}")
    return lines


def _flatten(value, path: str = "") -> dict[str, object]:
    if isinstance(value, dict):
        out: dict[str, object] = {}
        for key, item in value.items():
            out.update(_flatten(item, f"{path}.{key}" if path else str(key)))
        return out
    if isinstance(value, list):
        out = {}
        for index, item in enumerate(value):
            out.update(_flatten(item, f"{path}[{index}]"))
        return out
    return {path: value}


def compare_json(this: Path, other: Path) -> list[str]:
    """The keys that differ between two metrics.json (empty: the values agree)."""
    a = _flatten(json.loads(this.read_text()))
    b = _flatten(json.loads(other.read_text()))
    lines = [f"{k}: only in this tree" for k in sorted(a.keys() - b.keys())]
    lines += [f"{k}: only in the other tree" for k in sorted(b.keys() - a.keys())]
    for key in sorted(a.keys() & b.keys()):
        x, y = a[key], b[key]
        if x == y or (
            isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y)
        ):
            continue
        numbers = all(isinstance(v, int | float) and not isinstance(v, bool) for v in (x, y))
        lines.append(
            f"{key}: {x!r} against {y!r}" + (f" (|difference| {abs(x - y):.3g})" if numbers else "")
        )
    return lines


def compare_run(this: Path, other: Path) -> dict[str, list[str] | None]:
    """Per file: None if the bytes are identical, else the lines that say how they differ."""
    result: dict[str, list[str] | None] = {}
    for name in FILES:
        a, b = this / name, other / name
        if not a.is_file() or not b.is_file():
            missing = [t for t, f in (("this tree", a), ("the other tree", b)) if not f.is_file()]
            result[name] = [f"missing from {' and '.join(missing)}"]
        elif a.read_bytes() == b.read_bytes():
            result[name] = None
        else:
            lines = compare_npz(a, b) if name.endswith(".npz") else compare_json(a, b)
            result[name] = lines or ["the bytes differ, the values agree"]
    return result


# ------------------------------------------------------------------- main
@dataclass
class Outcome:
    """What one run gave on both trees."""

    run: Run
    status: dict[str, int]  # exit status per tree ("this", "other")
    seconds: dict[str, float]  # wall time per tree, s
    files: dict[str, list[str] | None]  # per file: None identical, else how it differs

    @property
    def identical(self) -> bool:
        return self.status["this"] == self.status["other"] and all(
            lines is None for lines in self.files.values()
        )

    def to_dict(self) -> dict:
        return {
            "run": self.run.name,
            "scenario": self.run.scenario,
            "method": self.run.method,
            "duration_s": self.run.duration_s,
            "exit_status": self.status,
            "wall_s": {tree: round(value, 1) for tree, value in self.seconds.items()},
            "files": {
                name: ("identical" if lines is None else lines)
                for name, lines in self.files.items()
            },
            "identical": self.identical,
        }


def run_pair(trees: dict[str, Path], run: Run, order: tuple[str, str], folder: Path) -> Outcome:
    """``run`` on both trees (in ``order``) into ``folder/<tree>/<run>``, compared."""
    status, seconds = {}, {}
    for tree in order:
        code, wall, tail = run_once(trees[tree], run, folder / tree / run.name, folder / "work")
        status[tree], seconds[tree] = code, wall
        print(
            f"  {run.name}, {tree} tree: exit status {code}, {wall:.0f} s"
            + (f" ({tail})" if code != 0 and tail else ""),
            flush=True,
        )
    files = compare_run(folder / "this" / run.name, folder / "other" / run.name)
    return Outcome(run, status, seconds, files)


def report(outcome: Outcome) -> None:
    """Print how one run compared."""
    print(outcome.run.label())
    if outcome.status["this"] != outcome.status["other"]:
        print(f"  exit status differs: {outcome.status['this']} against {outcome.status['other']}")
    for name, lines in outcome.files.items():
        if lines is None:
            print(f"  {name}: identical")
            continue
        print(f"  {name}: differs")
        for line in lines[:SHOWN]:
            print(f"    {line}")
        if len(lines) > SHOWN:
            print(f"    ... and {len(lines) - SHOWN} more")
    print(flush=True)


def table(outcomes: list[Outcome]) -> str:
    """A Markdown table: per run, the wall times and each file's verdict."""
    head = ["run", "this tree (s)", "other tree (s)", *FILES]
    rows = [
        [
            o.run.name,
            f"{o.seconds['this']:.0f}",
            f"{o.seconds['other']:.0f}",
            *("identical" if o.files[n] is None else "DIFFERS" for n in FILES),
        ]
        for o in outcomes
    ]
    widths = [max(len(r[i]) for r in [head, *rows]) for i in range(len(head))]

    def line(cells: list[str]) -> str:
        return "| " + " | ".join(c.ljust(w) for c, w in zip(cells, widths, strict=True)) + " |"

    return "\n".join([line(head), line(["-" * w for w in widths]), *map(line, rows)])


def check(this_src: Path, other_src: Path, runs: tuple[Run, ...], folder: Path) -> list[Outcome]:
    """Run ``runs`` on both trees into ``folder``, alternating which goes first; print
    each comparison and return them."""
    trees = {"this": this_src, "other": other_src}
    (folder / "work").mkdir(parents=True, exist_ok=True)
    outcomes = []
    for index, run in enumerate(runs):
        order = ("this", "other") if index % 2 == 0 else ("other", "this")
        outcomes.append(run_pair(trees, run, order, folder))
        report(outcomes[-1])
    return outcomes


def write_json(path: Path, record: dict) -> None:
    """``record`` as indented JSON at ``path`` (folders made, written then renamed)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(path.name + ".tmp")
    partial.write_text(json.dumps(record, indent=2) + "\n")
    partial.replace(path)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    other = parser.add_mutually_exclusive_group(required=True)
    other.add_argument(
        "--other-src", type=Path, default=None, help="the other tree's src folder (holding ccmpc/)"
    )
    other.add_argument(
        "--other-commit",
        default=None,
        metavar="REV",
        help="a commit of this repository, checked out with git worktree "
        "into a temporary folder (removed afterwards)",
    )
    parser.add_argument(
        "--this-commit",
        default=None,
        metavar="REV",
        help="check REV out (git worktree, as --other-commit) instead of using the working "
        "tree's src",
    )
    parser.add_argument(
        "--quick", action="store_true", help=f"only {PAPER}, both methods, {SHORT_S:g} s"
    )
    parser.add_argument(
        "--keep",
        type=Path,
        default=None,
        metavar="DIR",
        help="write the runs into DIR and keep them (default: a temporary folder, removed)",
    )
    parser.add_argument(
        "--json",
        type=Path,
        default=default_out("reference_check"),
        help="where to write the result (default: %(default)s)",
    )
    args = parser.parse_args(argv)
    runs = quick_set() if args.quick else reference_set()
    scratch = Path(tempfile.mkdtemp(prefix="ccmpc-reference-check-"))
    worktrees = [scratch / "this-tree", scratch / "other-tree"]
    try:
        if args.this_commit is not None:
            this_src = add_worktree(args.this_commit, worktrees[0], "--this-commit")
        else:
            this_src = (REPOSITORY / "src").resolve()
        if args.other_src is not None:
            other_src = _check_tree(args.other_src, "--other-src")
        else:
            other_src = add_worktree(args.other_commit, worktrees[1])
        folder = args.keep.resolve() if args.keep is not None else scratch / "runs"
        origin = provenance(argv=[sys.argv[0], *(sys.argv[1:] if argv is None else argv)])
        this_commit, other_commit = tree_commit(this_src), tree_commit(other_src)
        print(f"measured by: {describe(origin)}")
        print(
            f"this tree: commit {(this_commit or 'unknown')[:12]}"
            + (f" ({args.this_commit})" if args.this_commit else " (the working tree)")
        )
        print(
            f"other tree: commit {(other_commit or 'unknown')[:12]}"
            + (f" ({args.other_commit})" if args.other_commit else "")
        )
        print(f"{len(runs)} runs, each once per tree, alternating\n", flush=True)
        outcomes = check(this_src, other_src, runs, folder)
    except BadInputError as exc:
        print(f"reference_check: {exc}", file=sys.stderr)
        return 2
    finally:
        for worktree in worktrees:
            if worktree.exists():
                remove_worktree(worktree)
        shutil.rmtree(scratch, ignore_errors=True)
    identical = all(o.identical for o in outcomes)
    print(table(outcomes))
    write_json(
        args.json,
        {
            "provenance": origin,
            "this": {
                "commit": this_commit,
                "revision": args.this_commit,
                "working_tree": args.this_commit is None,
            },
            "other": {
                "commit": other_commit,
                "revision": args.other_commit,
                "src": recorded_path(args.other_src, "--other-src"),
            },
            "quick": args.quick,
            "files": list(FILES),
            "runs": [o.to_dict() for o in outcomes],
            "identical": identical,
        },
    )
    print(f"\nwrote {shown(args.json)}")
    print("all identical" if identical else "NOT identical: see the lines marked differs")
    return 0 if identical else 1


if __name__ == "__main__":
    sys.exit(main())
