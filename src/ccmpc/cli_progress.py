"""What the command line shows on a terminal while it works.

Two things share one status line of stderr: the progress bar of a run or a
sweep (:class:`ProgressBar`) and, above it while ccmpc compiles its kernels, a
spinner with the compilation's message and the time spent so far
(:class:`CompileSpinner`, a :mod:`logging` handler on the logger
``ccmpc.compile``). When the compilation ends the spinner's text is cleared and
the progress bar is drawn again where it was.

Nothing is written unless the stream is a terminal: redirected to a file, a
pipe or a CI log, the command's output holds only its results.

The library reports a compilation with two INFO records on ``ccmpc.compile``:
one with ``extra={"ccmpc_phase": "start", "ccmpc_estimate_s": float | None}``
whose message says what is compiled (and roughly how long it takes), one with
``extra={"ccmpc_phase": "end", "ccmpc_elapsed_s": float}``.
"""

from __future__ import annotations

import contextlib
import logging
import shutil
import sys
import threading
import time
from collections.abc import Callable, Iterator
from typing import TextIO

__all__ = [
    "COMPILE_LOGGER",
    "CompileSpinner",
    "ProgressBar",
    "StatusLine",
    "compile_spinner",
]

#: the logger on which the library reports compilation (phases ``start`` and ``end``)
COMPILE_LOGGER = "ccmpc.compile"

#: the spinner's frames (ASCII, so that any terminal shows them)
SPINNER_FRAMES = "|/-\\"

#: ANSI: erase from the cursor to the end of the line
_ERASE_LINE = "\x1b[K"


def _is_terminal(stream: TextIO) -> bool:
    isatty = getattr(stream, "isatty", None)
    try:
        return bool(isatty and isatty())
    except (OSError, ValueError):  # a closed or detached stream
        return False


class StatusLine:
    """One line of a terminal stream, redrawn in place.

    It holds a base text (a progress bar) and an overlay (a compilation
    spinner); the overlay is shown while it is set, the base otherwise. Writes
    are serialized by a lock, so a spinner thread and the main thread can both
    draw. On a stream that is not a terminal every method is a no-op.

    Args:
        stream: where to draw (default: ``sys.stderr`` at construction).
        width: the line's width in characters; longer texts are cut so that the
            line never wraps (default: the terminal's width, read at each draw).
    """

    def __init__(self, stream: TextIO | None = None, width: int | None = None):
        self.stream = sys.stderr if stream is None else stream
        self.active = _is_terminal(self.stream)
        self._width = width
        self._lock = threading.Lock()
        self._base: str | None = None
        self._overlay: str | None = None
        self._shown = ""  # what the line holds now

    def set_base(self, text: str | None) -> None:
        """Set (or, with None, drop) the base text; drawn unless an overlay is set."""
        with self._lock:
            self._base = text
            self._draw()

    def set_overlay(self, text: str | None) -> None:
        """Set (or, with None, drop) the overlay, shown in place of the base text."""
        with self._lock:
            self._overlay = text
            self._draw()

    def end_line(self) -> None:
        """Keep what the line shows and move to the next line (the base is dropped)."""
        with self._lock:
            self._base = None
            if self.active and self._shown:
                self.stream.write("\n")
                self.stream.flush()
            self._shown = ""

    def _draw(self) -> None:
        if not self.active:
            return
        text = self._overlay if self._overlay is not None else self._base
        text = "" if text is None else text[: self._columns()]
        if text == self._shown:
            return
        self.stream.write(f"\r{text}{_ERASE_LINE}" if text else f"\r{_ERASE_LINE}")
        self.stream.flush()
        self._shown = text

    def _columns(self) -> int:
        if self._width is not None:
            return self._width
        return max(shutil.get_terminal_size(fallback=(80, 24)).columns - 1, 10)


class ProgressBar:
    """A text progress bar on a :class:`StatusLine` (drawn only on a terminal).

    Call it with the fraction done (0 to 1); it redraws when the whole percent
    changes. :meth:`close` leaves the last state on screen and ends the line.

    Args:
        label: text in front of the bar.
        line: the status line to draw on (default: a new one on ``sys.stderr``).
        width: the bar's width in characters.
    """

    def __init__(self, label: str, line: StatusLine | None = None, width: int = 30):
        self.label = label
        self.width = width
        self.line = StatusLine() if line is None else line
        self.tty = self.line.active
        self.start = time.monotonic()
        self._last = -1

    def __call__(self, fraction: float) -> None:
        percent = int(fraction * 100)
        if percent == self._last:
            return
        self._last = percent
        filled = int(self.width * fraction)
        elapsed = time.monotonic() - self.start
        self.line.set_base(
            f"{self.label} [{'#' * filled}{'.' * (self.width - filled)}] "
            f"{percent:3d}% {elapsed:5.1f} s"
        )

    def close(self) -> None:
        self.line.end_line()


class CompileSpinner(logging.Handler):
    """Shows the compilation reported on ``ccmpc.compile`` as a spinner line.

    A ``start`` record opens a compilation: its message is drawn on the status
    line's overlay with a spinner and the seconds elapsed, redrawn every
    ``interval`` seconds by a background thread. An ``end`` record closes the
    latest open compilation; when none is left open the overlay is cleared and
    the line shows its base text (a progress bar) again. Records without a
    ``ccmpc_phase`` are ignored. On a status line that is not a terminal
    nothing is drawn and no thread is started.

    Args:
        line: the status line to draw on.
        interval: seconds between redraws of the spinner.
        clock: the clock for the elapsed time, s (``time.monotonic``).
    """

    def __init__(
        self,
        line: StatusLine,
        interval: float = 0.2,
        clock: Callable[[], float] = time.monotonic,
    ):
        super().__init__(level=logging.INFO)
        self.line = line
        self.interval = interval
        self.clock = clock
        self._open: list[tuple[str, float]] = []  # (message, start time), latest last
        self._frame = 0
        self._state = threading.RLock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def emit(self, record: logging.LogRecord) -> None:
        if not self.line.active:
            return
        phase = getattr(record, "ccmpc_phase", None)
        try:
            if phase == "start":
                with self._state:
                    self._open.append((record.getMessage(), self.clock()))
                    self._draw()
                self._ensure_thread()
            elif phase == "end":
                with self._state:
                    if self._open:
                        self._open.pop()
                    self._draw()
                    left = bool(self._open)
                if not left:
                    self._stop_thread()
        except Exception:  # a broken terminal must not break the compilation
            self.handleError(record)

    def text(self) -> str | None:
        """The spinner's line for the latest open compilation (None: none open)."""
        with self._state:
            if not self._open:
                return None
            message, started = self._open[-1]
            frame = SPINNER_FRAMES[self._frame % len(SPINNER_FRAMES)]
            return f"{frame} {message}: {self.clock() - started:.0f} s"

    def tick(self) -> None:
        """Draw the spinner's next frame (the background thread calls this)."""
        with self._state:
            self._frame += 1
            self._draw()

    def close(self) -> None:
        """Stop the spinner and clear its text (open compilations are dropped)."""
        self._stop_thread()
        with self._state:
            if self._open:
                self._open.clear()
                with contextlib.suppress(OSError, ValueError):  # a terminal gone or closed
                    self._draw()
        super().close()

    def _draw(self) -> None:
        # with self._state held: a tick never draws a compilation that has ended
        self.line.set_overlay(self.text())

    def _ensure_thread(self) -> None:
        if self._thread is not None:
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._spin, name="ccmpc-compile-spinner")
        self._thread.daemon = True
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.wait(self.interval):
            try:
                self.tick()
            except (OSError, ValueError):  # the terminal is gone or closed: stop spinning
                return

    def _stop_thread(self) -> None:
        thread, self._thread = self._thread, None
        if thread is not None:
            self._stop.set()
            if thread is not threading.current_thread():
                thread.join()


@contextlib.contextmanager
def compile_spinner(line: StatusLine) -> Iterator[CompileSpinner]:
    """Show ``ccmpc.compile``'s records on ``line`` inside the ``with`` block.

    Installs a :class:`CompileSpinner` on the logger and lets its INFO records
    through; on exit removes the handler, restores the logger's level and
    clears the spinner's text.
    """
    logger = logging.getLogger(COMPILE_LOGGER)
    handler = CompileSpinner(line)
    level = logger.level
    if not logger.isEnabledFor(logging.INFO):
        logger.setLevel(logging.INFO)
    logger.addHandler(handler)
    try:
        yield handler
    finally:
        logger.removeHandler(handler)
        logger.setLevel(level)
        handler.close()
