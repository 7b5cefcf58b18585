"""The terminal status line: the progress bar and the compile spinner fed by the
``ccmpc.compile`` log records; nothing at all on a stream that is not a terminal."""

from __future__ import annotations

import io
import logging
import sys
import time

import pytest

from ccmpc import cli
from ccmpc.cli_progress import (
    COMPILE_LOGGER,
    CompileSpinner,
    ProgressBar,
    StatusLine,
    compile_spinner,
)

MESSAGE = "compiling the OCP's kernels (cold cache, about 40 s)"


class FakeTerminal(io.StringIO):
    """A stream that says it is a terminal."""

    def isatty(self) -> bool:
        return True


def screen(text: str) -> list[str]:
    """The lines a terminal shows after ``text`` (carriage return, erase-line, newline)."""
    lines = [""]
    column = 0
    i = 0
    while i < len(text):
        if text.startswith("\x1b[K", i):
            lines[-1] = lines[-1][:column]
            i += 3
            continue
        char = text[i]
        if char == "\r":
            column = 0
        elif char == "\n":
            lines.append("")
            column = 0
        else:
            line = lines[-1]
            lines[-1] = line[:column] + char + line[column + 1 :]
            column += 1
        i += 1
    return lines


def record(phase: str | None, message: str = MESSAGE, **extra) -> logging.LogRecord:
    rec = logging.LogRecord(COMPILE_LOGGER, logging.INFO, __file__, 1, message, None, None)
    if phase is not None:
        rec.ccmpc_phase = phase
    for key, value in extra.items():
        setattr(rec, key, value)
    return rec


class Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def spinner(stream, clock=None, interval=60.0, width=200):
    """A spinner whose thread never ticks on its own (interval 60 s): the test ticks."""
    line = StatusLine(stream, width=width)
    return line, CompileSpinner(line, interval=interval, clock=clock or Clock())


def test_nothing_is_written_to_a_stream_that_is_not_a_terminal():
    stream = io.StringIO()
    line, handler = spinner(stream)
    handler.handle(record("start", ccmpc_estimate_s=40.0))
    handler.tick()
    handler.handle(record("end", ccmpc_elapsed_s=3.0))
    bar = ProgressBar("run", line)
    bar(0.5)
    bar.close()
    handler.close()
    assert stream.getvalue() == ""
    assert handler._thread is None  # no spinner thread either


def test_start_shows_the_message_and_the_elapsed_time_and_end_clears_it():
    stream, clock = FakeTerminal(), Clock()
    _, handler = spinner(stream, clock)
    handler.handle(record("start", ccmpc_estimate_s=40.0))
    assert screen(stream.getvalue()) == [f"| {MESSAGE}: 0 s"]
    clock.now += 12.4
    handler.tick()
    assert screen(stream.getvalue()) == [f"/ {MESSAGE}: 12 s"]
    handler.handle(record("end", "compiled in 12.4 s", ccmpc_elapsed_s=12.4))
    assert screen(stream.getvalue()) == [""]
    handler.close()


def test_the_progress_bar_comes_back_when_the_compilation_ends():
    stream, clock = FakeTerminal(), Clock()
    line, handler = spinner(stream, clock)
    bar = ProgressBar("sweep swap-2", line, width=10)
    bar(0.4)
    assert screen(stream.getvalue())[-1].startswith("sweep swap-2 [####......]  40%")
    handler.handle(record("start", ccmpc_estimate_s=None))
    assert screen(stream.getvalue())[-1] == f"| {MESSAGE}: 0 s"
    bar(0.6)  # the bar moves on under the spinner, which stays on screen
    assert screen(stream.getvalue())[-1] == f"| {MESSAGE}: 0 s"
    handler.handle(record("end", ccmpc_elapsed_s=1.0))
    assert screen(stream.getvalue())[-1].startswith("sweep swap-2 [######....]  60%")
    bar.close()
    assert screen(stream.getvalue())[-2].startswith("sweep swap-2 [######....]  60%")
    assert screen(stream.getvalue())[-1] == ""  # the bar keeps its line, the cursor moved on
    handler.close()


def test_nested_compilations_show_the_latest_open_one():
    stream, clock = FakeTerminal(), Clock()
    _, handler = spinner(stream, clock)
    handler.handle(record("start", "compiling A"))
    clock.now += 5
    handler.handle(record("start", "compiling B"))
    assert screen(stream.getvalue())[-1].endswith("compiling B: 0 s")
    clock.now += 2
    handler.handle(record("end", ccmpc_elapsed_s=2.0))
    assert screen(stream.getvalue())[-1].endswith("compiling A: 7 s")
    handler.handle(record("end", ccmpc_elapsed_s=7.0))
    assert screen(stream.getvalue()) == [""]
    handler.handle(record("end", ccmpc_elapsed_s=7.0))  # an unmatched end is harmless
    handler.close()


def test_records_without_a_phase_are_ignored():
    stream = FakeTerminal()
    _, handler = spinner(stream)
    handler.handle(record(None, "cache hit"))
    assert stream.getvalue() == ""
    handler.close()


def test_a_long_message_is_cut_to_the_line_width():
    stream = FakeTerminal()
    _, handler = spinner(stream, width=20)
    handler.handle(record("start", "x" * 100))
    assert all(len(line) <= 20 for line in screen(stream.getvalue()))
    handler.close()


def test_the_thread_spins_while_a_compilation_is_open_and_stops_at_its_end():
    stream = FakeTerminal()
    line = StatusLine(stream, width=200)
    handler = CompileSpinner(line, interval=0.01)
    handler.handle(record("start"))
    frames = set()
    deadline = time.monotonic() + 5.0
    while len(frames) < 3 and time.monotonic() < deadline:
        frames.add(screen(stream.getvalue())[-1][0])
        time.sleep(0.005)
    assert len(frames) >= 3, frames  # the spinner turned on its own
    handler.handle(record("end", ccmpc_elapsed_s=0.1))
    assert handler._thread is None
    written = stream.getvalue()
    time.sleep(0.05)
    assert stream.getvalue() == written  # no drawing after the end
    assert screen(written) == [""]
    handler.close()


def test_compile_spinner_installs_on_the_logger_and_removes_itself():
    logger = logging.getLogger(COMPILE_LOGGER)
    level = logger.level
    stream = FakeTerminal()
    with compile_spinner(StatusLine(stream, width=200)) as handler:
        assert handler in logger.handlers and logger.isEnabledFor(logging.INFO)
        logger.info(MESSAGE, extra={"ccmpc_phase": "start", "ccmpc_estimate_s": 40.0})
        assert screen(stream.getvalue())[-1].endswith(f"{MESSAGE}: 0 s")
    assert handler not in logger.handlers and logger.level == level
    assert screen(stream.getvalue()) == [""]  # an open compilation is cleared on exit


def compiling_check(ns):
    """A stand-in for `ccmpc check` that compiles (reports a start and an end)."""
    logger = logging.getLogger(COMPILE_LOGGER)
    logger.info(MESSAGE, extra={"ccmpc_phase": "start", "ccmpc_estimate_s": 40.0})
    logger.info("compiled", extra={"ccmpc_phase": "end", "ccmpc_elapsed_s": 0.01})
    print("checked")
    return 0


def test_main_shows_the_compilation_on_a_terminal_only(monkeypatch, capsys):
    monkeypatch.setattr(cli, "cmd_check", compiling_check)
    assert cli.main(["check", "x.toml"]) == 0
    out = capsys.readouterr()
    assert out.out == "checked\n" and out.err == ""  # captured stderr is not a terminal

    terminal = FakeTerminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    assert cli.main(["check", "x.toml"]) == 0
    assert MESSAGE in terminal.getvalue()
    assert screen(terminal.getvalue()) == [""]
    assert capsys.readouterr().out == "checked\n"


@pytest.mark.parametrize("phase", ["start", "end"])
def test_a_broken_stream_does_not_break_the_compilation(phase, monkeypatch):
    class Broken(FakeTerminal):
        def write(self, text):
            raise OSError("terminal gone")

    _, handler = spinner(Broken())
    errors = []
    monkeypatch.setattr(handler, "handleError", lambda rec: errors.append(rec))
    handler.handle(record("start"))
    handler.handle(record(phase, ccmpc_elapsed_s=0.0))
    assert errors  # logging's error path, not an exception in the compiling code
    handler.close()
