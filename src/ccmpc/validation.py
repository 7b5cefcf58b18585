"""Checks a frozen configuration dataclass runs on its own fields at construction.

A field declares what it may hold through its type annotation (``float``, ``int``,
``bool``, ``str``, ``tuple[float, float, float]`` or ``float | None``, a number that
may be left unset) and its metadata: an
:class:`Interval` (``interval``, of each entry for 3 numbers) and, for a string,
its ``choices``. :func:`check_fields` reads both for every field of a dataclass
instance, converts the values to the declared type (an integer given for a number
becomes a float, a list of 3 numbers a tuple) and raises
:class:`~ccmpc.errors.ConfigError` naming the key relative to the dataclass
(``std[0]: must be >= 0, got -0.1``). Whoever reads a file or a command-line
setting into the dataclass adds where the key came from (``s.toml: wind.``).

Only the foundation (:mod:`ccmpc.errors`) is imported, so every layer may use it.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Callable, Collection
from dataclasses import dataclass
from typing import Any

from ccmpc.errors import ConfigError

__all__ = ["Interval", "check_fields", "check_integer", "check_number", "field_kind"]


@dataclass(frozen=True)
class Interval:
    """The values a number may take: from ``low`` to ``high`` (None: unbounded), each end
    open or closed. The reference pages show it; :func:`check_fields` enforces it."""

    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False

    def __contains__(self, value: float) -> bool:
        if self.low is not None and (value <= self.low if self.low_open else value < self.low):
            return False
        return not (
            self.high is not None and (value >= self.high if self.high_open else value > self.high)
        )

    def __str__(self) -> str:
        if self.high is None:
            return "any" if self.low is None else f"{'>' if self.low_open else '>='} {self.low:g}"
        if self.low is None:
            return f"{'<' if self.high_open else '<='} {self.high:g}"
        left, right = "(" if self.low_open else "[", ")" if self.high_open else "]"
        return f"{left}{self.low:g}, {self.high:g}{right}"

    def refusal(self, value: float) -> str | None:
        """Why ``value`` is outside the interval (None when it is inside): ``must be >
        0, got -1`` for a one-sided interval, ``must lie in [0, 1), got 1`` otherwise."""
        if value in self:
            return None
        verb = "must lie in" if self.low is not None and self.high is not None else "must be"
        return f"{verb} {self}, got {value:g}"


def _type_name(value: Any) -> str:
    return f"{type(value).__name__} {value!r}"


def check_number(key: str, value: Any, interval: Interval | None = None) -> float:
    """``value`` as a finite float within ``interval``; ConfigError naming ``key``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ConfigError(key, f"expected a number, got {_type_name(value)}")
    if not isinstance(value, float):  # a float (or a NumPy float) is kept as it is
        value = float(value)
    if not math.isfinite(value):
        raise ConfigError(key, f"must be finite, got {value}")
    reason = None if interval is None else interval.refusal(value)
    if reason:
        raise ConfigError(key, reason)
    return value


def check_integer(key: str, value: Any, interval: Interval | None = None) -> int:
    """``value`` as an integer within ``interval``; ConfigError naming ``key``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ConfigError(key, f"expected an integer, got {_type_name(value)}")
    value = int(value)
    reason = None if interval is None else interval.refusal(value)
    if reason:
        raise ConfigError(key, reason)
    return value


def _vector(key: str, value: Any, interval: Interval | None) -> tuple[float, float, float]:
    if isinstance(value, str) or not isinstance(value, list | tuple) or len(value) != 3:
        raise ConfigError(key, f"expected a list of 3 numbers, got {value!r}")
    x, y, z = (check_number(f"{key}[{i}]", v, interval) for i, v in enumerate(value))
    return x, y, z


def _boolean(key: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(key, f"expected true or false, got {value!r}")
    return value


def _string(key: str, value: Any, choices: Collection[str] | None) -> str:
    if not isinstance(value, str):
        raise ConfigError(key, f"expected a string, got {_type_name(value)}")
    if choices is not None and value not in choices:
        raise ConfigError(key, f"expected one of {', '.join(choices)}, got {value!r}")
    return value


def field_kind(f: dataclasses.Field) -> str | None:
    """``"number"``, ``"integer"``, ``"bool"``, ``"string"``, ``"vector"`` (3 numbers),
    ``"optional number"`` (a number or None) from a field's annotation, or None for any
    other type (not checked here)."""
    kinds = {"float": "number", "int": "integer", "bool": "bool", "str": "string",
             "tuple[float, float, float]": "vector",
             "float | None": "optional number"}  # fmt: skip
    return kinds.get(f.type if isinstance(f.type, str) else getattr(f.type, "__name__", ""))


def _checked(f: dataclasses.Field, value: Any, interval: Interval | None) -> Any:
    kind = field_kind(f)
    if kind == "number" or (kind == "optional number" and value is not None):
        return check_number(f.name, value, interval)
    if kind == "integer":
        return check_integer(f.name, value, interval)
    if kind == "vector":
        return _vector(f.name, value, interval)
    if kind == "bool":
        return _boolean(f.name, value)
    if kind == "string":
        return _string(f.name, value, f.metadata.get("choices"))
    return value


def _metadata_interval(f: dataclasses.Field) -> Interval | None:
    return f.metadata.get("interval")


def check_fields(
    instance: Any,
    *,
    interval_of: Callable[[dataclasses.Field], Interval | None] = _metadata_interval,
    skip: Collection[str] = (),
) -> None:
    """Check and convert every field of the frozen dataclass ``instance`` in place (see
    the module docs); ``interval_of`` gives a field's interval (default: its
    ``interval`` metadata), fields named in ``skip`` are left to the caller.

    Raises:
        ConfigError: the first field that is of the wrong type, not finite, outside
            its interval or not one of its choices; ``field`` is its key
            (``std[0]`` for an entry).
    """
    for f in dataclasses.fields(instance):
        if f.name in skip:
            continue
        value = getattr(instance, f.name)
        checked = _checked(f, value, interval_of(f))
        if checked is not value:
            object.__setattr__(instance, f.name, checked)
