"""The TOML reader: tables mapped onto the scenario's dataclasses.

The reader parses and maps; it checks no value. It refuses what is not a table
where a table belongs and every unknown key, fills in what a key left out means in
a file where that differs from the field's default (``toml_default``: ``goal``
defaults to ``start``), demands the required keys, picks the vehicle model a
``[vehicle]`` table names and reads a single number for ``wind.std`` as the same
std on every axis. The dataclasses check the values themselves
(:mod:`ccmpc.scenarios.sections`); their :class:`~ccmpc.errors.ConfigError`
becomes a :class:`~ccmpc.errors.ScenarioError` that names the file and the key
(``s.toml: wind.std[0]: must be >= 0, got -0.1``).
"""

from __future__ import annotations

import dataclasses
import tomllib
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TypeVar, cast

from ccmpc.avoidance.config import ControllerConfig
from ccmpc.errors import ConfigError, ScenarioError
from ccmpc.scenarios.sections import (
    CommunicationConfig,
    FormationSpec,
    NoiseConfig,
    ObstacleSpec,
    PlantConfig,
    RandomTransitions,
    Scenario,
    SensingConfig,
    SimulationConfig,
    UAVSpec,
    WindConfig,
)
from ccmpc.vehicles import VEHICLES, AttitudeMultirotor, VehicleModel
from ccmpc.world.motion_registry import MOTION_MODELS, PARAMETERS

__all__ = ["load_scenario", "parse_scenario"]

T = TypeVar("T")

#: the tables read by one dataclass each, by their key
_TABLES: dict[str, type] = {
    "formation": FormationSpec,
    "noise": NoiseConfig,
    "simulation": SimulationConfig,
    "plant": PlantConfig,
    "sensing": SensingConfig,
    "communication": CommunicationConfig,
}

#: the top-level keys that must be given, with what they are
_REQUIRED_TOP = {"name": "a short name for the scenario", "duration": "simulated time in seconds"}

_TOP = {"name", "duration", "seed", "uav", "obstacle", "controller", "vehicle", "wind",
        "random_transitions"} | set(_TABLES)  # fmt: skip


def _fail(source: str, key: str, reason: str) -> ScenarioError:
    return ScenarioError(f"{source}: {key}: {reason}")


def _built(source: str, key: str, build: Callable[[], T]) -> T:
    """``build()``, its ConfigError named by the file and the key under ``key``."""
    try:
        return build()
    except ConfigError as exc:
        raise _fail(source, f"{key}.{exc.field}" if key else exc.field, exc.reason) from None


def _table(source: str, key: str, value: Any, allowed: set[str]) -> dict[str, Any]:
    """``value`` as a table holding only ``allowed`` keys."""
    if not isinstance(value, dict):
        raise _fail(source, key, f"expected a table, got {type(value).__name__}")
    unknown = sorted(set(value) - allowed)
    if unknown:
        raise _fail(
            source,
            f"{key}.{unknown[0]}" if key else unknown[0],
            f"unknown key; valid keys: {', '.join(sorted(allowed))}",
        )
    return value


def _left_out(f: dataclasses.Field, values: dict[str, Any], defaults: dict[str, Any]) -> Any:
    """What the key of ``f`` left out of a file means, by its ``toml_default``: the
    value of another key of the table (given or its default), or a TOML value."""
    toml_default = f.metadata["toml_default"]
    if toml_default in values:
        return values[toml_default]
    if toml_default in defaults:
        return defaults[toml_default]
    return tomllib.loads(f"value = {toml_default}")["value"]


def _field_defaults(known: Sequence[dataclasses.Field]) -> dict[str, Any]:
    out = {}
    for f in known:
        if f.default is not dataclasses.MISSING:
            out[f.name] = f.default
        elif f.default_factory is not dataclasses.MISSING:
            out[f.name] = f.default_factory()
    return out


def _section(source: str, key: str, cls: type[T], data: Any,
             known: Sequence[dataclasses.Field] | None = None) -> T:  # fmt: skip
    """The dataclass ``cls`` from the table ``data`` at ``key`` (``known``: the fields
    that are keys, default every field of ``cls``)."""
    known = dataclasses.fields(cast(Any, cls)) if known is None else known
    values = dict(_table(source, key, data, {f.name for f in known}))
    defaults = _field_defaults(known)
    for f in known:
        if f.name not in values and f.name not in defaults and not f.metadata.get("toml_default"):
            raise _fail(source, f"{key}.{f.name}", "missing")
    for f in known:
        if f.name not in values and f.metadata.get("toml_default") is not None:
            values[f.name] = _left_out(f, values, defaults)
    return _built(source, key, lambda: cls(**values))


def _wind_from(source: str, data: Any) -> WindConfig:
    """``[wind]``; one number for ``std`` is the std of every axis."""
    table = dict(_table(source, "wind", data, {f.name for f in dataclasses.fields(WindConfig)}))
    std = table.get("std")
    if isinstance(std, int | float) and not isinstance(std, bool):
        table["std"] = [std] * 3
    return _section(source, "wind", WindConfig, table)


def _vehicle_from(source: str, data: Any) -> VehicleModel:
    """``[vehicle]``: ``model`` (a name of :data:`ccmpc.vehicles.VEHICLES`) and any
    parameter of that model."""
    every = {f.name for cls in VEHICLES.values() for f in dataclasses.fields(cast(Any, cls))}
    table = _table(source, "vehicle", data, {"model"} | every)
    name = table.get("model", AttitudeMultirotor.name)
    if not isinstance(name, str) or name not in VEHICLES:
        raise _fail(
            source, "vehicle.model", f"unknown model {name!r}; valid: {', '.join(VEHICLES)}"
        )
    cls = VEHICLES[name]
    params = {k: v for k, v in table.items() if k != "model"}
    allowed = {f.name for f in dataclasses.fields(cast(Any, cls))}
    for k in params:
        if k not in allowed:
            raise _fail(
                source,
                f"vehicle.{k}",
                f"not a parameter of {name}; valid: {', '.join(sorted(allowed))}",
            )
    return _built(source, "vehicle", lambda: cls(**params))


def _list_of(source: str, key: str, data: Any, reason: str) -> list[Any]:
    if not isinstance(data, list):
        raise _fail(source, key, reason)
    return data


def _obstacles_from(source: str, data: Any) -> tuple[ObstacleSpec, ...]:
    """``[[obstacle]]``; a motion parameter is a key of its own motion only."""
    obstacles = []
    for i, entry in enumerate(_list_of(source, "obstacle", data, "expected [[obstacle]] tables")):
        key = f"obstacle[{i}]"
        motion = entry.get("motion", "constant-velocity") if isinstance(entry, dict) else None
        if isinstance(motion, str) and motion in MOTION_MODELS:
            for p in PARAMETERS:
                if p in entry and p not in MOTION_MODELS[motion]:
                    owner = next(m for m, ps in MOTION_MODELS.items() if p in ps)
                    raise _fail(
                        source, f"{key}.{p}", f"only for motion = {owner!r} (this is {motion!r})"
                    )
        obstacles.append(_section(source, key, ObstacleSpec, entry))
    return tuple(obstacles)


def _uavs_from(source: str, data: dict[str, Any], seed: Any) -> tuple[Any, ...]:
    """(the UAVs, the ``[random_transitions]`` that drew them or None)."""
    if "random_transitions" not in data:
        entries = _list_of(
            source, "uav", data.get("uav", []), "at least one [[uav]] table is required"
        )
        return tuple(_section(source, f"uav[{i}]", UAVSpec, e) for i, e in enumerate(entries)), None
    if "uav" in data:
        raise _fail(source, "uav", "not with [random_transitions] (it draws the UAVs)")
    spec = _section(source, "random_transitions", RandomTransitions, data["random_transitions"])
    return _built(source, "", lambda: spec.draw(seed)), spec


def parse_scenario(data: dict[str, Any], source: str = "<scenario>") -> Scenario:
    """The :class:`Scenario` of a parsed TOML document (dict), checked.

    Examples:
        >>> import tomllib
        >>> import ccmpc
        >>> data = tomllib.loads(ccmpc.builtin_toml("swap-2"))
        >>> data["controller"] = {"delta": 0.7}
        >>> ccmpc.parse_scenario(data, source="mine.toml")
        Traceback (most recent call last):
            ...
        ccmpc.errors.ScenarioError: mine.toml: controller.delta: must lie in (0, 0.5), got 0.7
    """
    _table(source, "", data, _TOP)
    for key, what in _REQUIRED_TOP.items():
        if key not in data:
            raise _fail(source, key, f"missing ({what})")
    seed = data.get("seed", 1)
    tables: dict[str, Any] = {
        key: _section(source, key, cls, data.get(key, {})) for key, cls in _TABLES.items()
    }
    settings = ControllerConfig.setting_fields()
    controller = _section(
        source, "controller", ControllerConfig, data.get("controller", {}), settings
    )
    vehicle = _vehicle_from(source, data.get("vehicle", {}))
    wind = _wind_from(source, data.get("wind", {}))
    obstacles = _obstacles_from(source, data.get("obstacle", []))
    uavs, random_transitions = _uavs_from(source, data, seed)
    return _built(source, "", lambda: Scenario(
        name=data["name"], duration=data["duration"], uavs=uavs, obstacles=obstacles,
        controller=controller, vehicle=vehicle, wind=wind, seed=seed, source=source,
        random_transitions=random_transitions, **tables,
    ))  # fmt: skip


def load_scenario(path: str | Path) -> Scenario:
    """Read and check a scenario TOML file.

    Examples:
        >>> import pathlib, tempfile
        >>> import ccmpc
        >>> path = pathlib.Path(tempfile.mkdtemp()) / "mine.toml"
        >>> text = ccmpc.builtin_toml("swap-2").replace("duration = 25.0", "duration = 12.0")
        >>> _ = path.write_text(text)
        >>> scenario = ccmpc.load_scenario(path)
        >>> scenario.name, scenario.duration
        ('swap-2', 12.0)
    """
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ScenarioError(f"{path}: no such file") from None
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read ({exc.strerror})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: TOML syntax error: {exc}") from None
    return parse_scenario(data, source=str(path))
