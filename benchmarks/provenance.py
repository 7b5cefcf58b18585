"""Where a benchmark figure comes from: the commit, the machine and the command.

Every benchmark script records :func:`provenance` in its JSON (key
``provenance``) and prints :func:`describe` of it, so that a figure can be
traced to the code it measured and reproduced:

* ``commit``: the repository's ``HEAD``; ``dirty`` is true when tracked files
  of ``src/`` or ``benchmarks/`` (results aside) differ from it (the figure is
  then of uncommitted code);
* ``cpu_model``: ``platform.processor()``, or the ``model name`` of
  ``/proc/cpuinfo`` where that is empty (Linux), else ``"unknown"``;
* ``cores``: ``os.cpu_count()``, and ``usable_cores`` the ones this process may
  run on (``os.sched_getaffinity``, where the platform has it);
* ``command``: the command line, with the script's path relative to the
  repository and any absolute path outside it replaced by a placeholder
  (``OTHER_SRC`` for the value of ``--other-src``, ``PATH/<name>`` for a path
  that follows no flag), so that no machine's folders end up in a committed
  file; scripts that take another source tree record that tree's commit
  themselves (:func:`tree_commit`).

Not part of the package: the scripts import it as a sibling module
(``python benchmarks/<name>.py`` puts this folder first on ``sys.path``).
"""

from __future__ import annotations

import os
import platform
import shlex
import subprocess
import sys
from pathlib import Path

#: the repository's root folder (this file is benchmarks/provenance.py)
REPOSITORY = Path(__file__).resolve().parents[1]
#: where each benchmark writes its result by default: results/<benchmark>.json
RESULTS = REPOSITORY / "benchmarks" / "results"


def default_out(benchmark: str) -> Path:
    """``benchmarks/results/<benchmark>.json`` of this repository (any working folder)."""
    return RESULTS / f"{benchmark}.json"


def shown(path: str | os.PathLike[str]) -> str:
    """``path`` relative to the repository when it lies inside it, else as given."""
    resolved = Path(path).resolve()
    try:
        return str(resolved.relative_to(REPOSITORY))
    except ValueError:
        return str(path)


def cpu_model() -> str:
    """The CPU's model name: ``platform.processor()``, else /proc/cpuinfo's, else unknown."""
    name = platform.processor().strip()
    if name and name not in (platform.machine(), "unknown"):
        return name
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.partition(":")[2].strip()
    except OSError:
        pass
    return name or "unknown"


def _git(folder: Path, *args: str) -> subprocess.CompletedProcess[str] | None:
    try:
        return subprocess.run(
            ["git", "-C", str(folder), *args], capture_output=True, text=True, check=False
        )
    except OSError:
        return None


def tree_commit(folder: str | os.PathLike[str]) -> str | None:
    """The ``HEAD`` commit of the git checkout that holds ``folder``, or None."""
    done = _git(Path(folder), "rev-parse", "HEAD")
    if done is None or done.returncode != 0:
        return None
    return done.stdout.strip() or None


def _dirty() -> bool | None:
    done = _git(
        REPOSITORY,
        "status",
        "--porcelain",
        "--untracked-files=no",
        "--",
        "src",
        "benchmarks",
        ":!benchmarks/results",
    )
    if done is None or done.returncode != 0:
        return None
    return bool(done.stdout.strip())


def _placeholder(flag: str | None, path: str) -> str:
    if flag and flag.startswith("--"):
        return flag.lstrip("-").replace("-", "_").upper()
    return f"PATH/{Path(path).name}"


def _token(token: str, flag: str | None) -> str:
    """One argument as the command records it (absolute paths made relative or hidden)."""
    if token.startswith("--") and "=" in token:
        name, _, value = token.partition("=")
        return f"{name}={_token(value, name)}"
    if not os.path.isabs(token):
        return token
    relative = shown(token)
    return relative if not os.path.isabs(relative) else _placeholder(flag, token)


def recorded_path(path: str | os.PathLike[str] | None, flag: str) -> str | None:
    """``path`` as a result file records it: relative inside the repository, else the
    placeholder of ``flag`` (``--other-src`` -> ``OTHER_SRC``); None stays None."""
    return None if path is None else _token(str(Path(path).resolve()), flag)


def recorded_command(words: list[str]) -> str:
    """A command (argument list) as a result file records it: a shell line with
    absolute paths relative inside the repository and ``PATH/<name>`` outside it."""
    return shlex.join(_token(word, None) for word in words)


def command_line(argv: list[str] | None = None) -> str:
    """The command that ran this script, as a shell line (see the module docstring)."""
    argv = list(sys.argv if argv is None else argv)
    script = shown(argv[0]) if argv else "?"
    words = ["python", script]
    previous: str | None = None
    for token in argv[1:]:
        words.append(_token(token, previous))
        previous = token
    return shlex.join(words)


def provenance(argv: list[str] | None = None) -> dict:
    """The commit, machine and command of this run, for the result's JSON."""
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:  # not on every platform
        usable = os.cpu_count()
    return {
        "commit": tree_commit(REPOSITORY),
        "dirty": _dirty(),
        "cpu_model": cpu_model(),
        "cores": os.cpu_count(),
        "usable_cores": usable,
        "python": platform.python_version(),
        "platform": platform.platform(),
        "command": command_line(argv),
    }


def describe(record: dict) -> str:
    """One line for the printed report: commit, CPU, cores and command."""
    commit = (record.get("commit") or "unknown commit")[:12]
    if record.get("dirty"):
        commit += " with uncommitted changes"
    return (
        f"commit {commit}; {record.get('cpu_model')}, {record.get('cores')} cores; "
        f"command: {record.get('command')}"
    )
