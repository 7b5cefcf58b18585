"""Exception hierarchy of ccmpc.

Every error the library raises on purpose derives from :class:`CcmpcError`, so a
caller can catch them all at once; the command line turns them into a one-line
message instead of a traceback: exit status 3 for a :class:`SolverError` (a
numerical failure), 2 for every other one (bad input).

``CcmpcError``
    ``ProblemDefinitionError`` — an optimal-control problem or solver setting is
    wrong (dimension mismatch, stray symbol, non-positive horizon, ...).
    ``InvalidArgumentError`` — a value handed over at run time is wrong (state
    vector of the wrong length, NaN in the parameters, ...).
    ``SolverError`` — the numerical method failed (non-finite or diverging
    optimality residual); the message says what to try.
    ``ConfigError`` — a configuration dataclass (e.g. ``ControllerConfig``) got
    an invalid value; ``field`` names it.
    ``ScenarioError`` — a scenario file or setting is invalid; the message names
    the file and key.
    ``UsageError`` — a command-line flag or an output folder is wrong (unknown
    method, a folder that holds another sweep's runs, ...); the message names
    the flag or folder.
    ``DataError`` — a file ccmpc wrote and reads back is corrupt (a runs.jsonl
    line, a trajectory.npz); the message names the file (and line).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ccmpc.ocp.cgmres import StepInfo


class CcmpcError(Exception):
    """Base class of every error raised on purpose by ccmpc.

    Examples:
        >>> import ccmpc
        >>> try:
        ...     ccmpc.resolve_scenario("no-such-scenario")
        ... except ccmpc.CcmpcError as error:
        ...     print(type(error).__name__)
        ScenarioError
    """


class ProblemDefinitionError(CcmpcError, ValueError):
    """An optimal-control problem or a solver setting is ill-defined."""


class InvalidArgumentError(CcmpcError, ValueError):
    """A run-time argument has the wrong shape or a non-finite value."""


class SolverError(CcmpcError, RuntimeError):
    """The numerical solver failed; the message says what to try next.

    Attributes:
        info: the :class:`ccmpc.ocp.cgmres.StepInfo` of the refused step, when the
            error comes from a C/GMRES step (None otherwise).
    """

    def __init__(self, message: str, *, info: StepInfo | None = None) -> None:
        super().__init__(message)
        self.info = info


class ConfigError(CcmpcError, ValueError):
    """A configuration dataclass got an invalid value.

    Attributes:
        field: the offending field's name.
        reason: what is wrong with it.
    """

    def __init__(self, field: str, reason: str) -> None:
        super().__init__(f"{field}: {reason}")
        self.field = field
        self.reason = reason


class ScenarioError(CcmpcError, ValueError):
    """A scenario (TOML file or built-in) is invalid; the message names the key."""


class UsageError(CcmpcError, ValueError):
    """A command-line flag or an output folder is wrong; the message names it."""


class DataError(CcmpcError, ValueError):
    """A file read back (runs.jsonl, trajectory.npz, ...) is corrupt; the message names
    the file, and the line where there is one."""
