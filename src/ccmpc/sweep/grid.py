"""Sweep grids: ``--set KEY=V1,V2,...`` parsing, its application and run keys.

A sweep is the product of the ``--set`` values, the methods and the seeds.
Keys name scenario or controller settings:

* ``delta`` (short for ``controller.delta``);
* ``controller.<name>`` for the numeric settings of
  :class:`~ccmpc.avoidance.config.ControllerConfig` that declare themselves
  sweepable (``ControllerConfig.sweep_keys()``: not the solver's numerical
  internals or the sampling time);
* ``noise.<field>`` for any field of :class:`~ccmpc.scenarios.sections.NoiseConfig`;
* ``sensing.<field>`` for any field of :class:`~ccmpc.scenarios.sections.SensingConfig`
  (latency in steps, dropout probability) and ``sensing.estimate`` (a name:
  ``kalman`` or ``raw``, a key whose values are words);
* ``communication.delay`` (s), ``communication.loss`` (probability, < 1) and
  ``communication.neighbours`` (a name: ``estimate`` or ``plan``) of
  :class:`~ccmpc.scenarios.sections.CommunicationConfig`;
* ``formation.speed``, ``formation.ramp_time`` and ``formation.offset_scale``
  (a sweep-only key: every ``[[uav]]`` offset and target offset multiplied by
  it, for studies of the formation spacing);
* ``obstacles.acceleration_std_scale`` (sweep-only: the world's
  ``acceleration_std`` of every white-noise obstacle multiplied by it, the
  tracker's model left alone; 2 makes a matched scenario's obstacles twice as
  unpredictable, in acceleration std, as the tracker assumes);
* ``wind.std`` (m/s, >= 0: the gusts' stationary std, the same on every axis) and
  ``wind.time_constant`` (s, > 0) of ``[wind]``.

A ``section.field`` key is applied as a :func:`dataclasses.replace` of that section
of the scenario, which checks the new value itself (the message names the key:
``--set wind.std[0]: must be >= 0, got -1``); the sweep-only keys are named changes
of the scenario (:data:`DERIVED_KEYS`).

Keys joined by ``+`` form one axis of the grid: ``--set
noise.position_std+noise.velocity_std=0.03,0.09`` sets both to 0.03, then
both to 0.09 (two grid points, not four). Each run's params still list every
key on its own.

Every run has a canonical key, the sorted JSON of (scenario hash, method, seed,
params, duration), by which finished runs are recognised when a sweep resumes.
The scenario hash (:func:`scenario_hash`) is taken over the resolved scenario's
content, not its file name: a built-in and a copy of its TOML, or a file that
only gained a comment, are the same scenario; an edited value is not. The
duration is the simulated time the run actually gets (``--duration`` or the
scenario's). Records without these fields (no ``scenario_hash``) have the key
of (method, seed, params) with both left null.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
from dataclasses import dataclass
from typing import Any

from ccmpc.analysis.run_records import KEY_ALIASES, run_key
from ccmpc.avoidance.config import ControllerConfig, NeighbourhoodSettings
from ccmpc.avoidance.registry import method_names
from ccmpc.errors import ConfigError, ScenarioError, UsageError
from ccmpc.scenarios.sections import (
    ESTIMATES,
    NEIGHBOUR_SOURCES,
    CommunicationConfig,
    NoiseConfig,
    Scenario,
    SensingConfig,
)
from ccmpc.validation import Interval, check_number

__all__ = [
    "RunSpec",
    "apply_params",
    "build_grid",
    "parse_set",
    "scenario_hash",
    "valid_keys",
]

#: keys whose values are names, with the names they accept
WORD_KEYS = {"sensing.estimate": ESTIMATES, "communication.neighbours": NEIGHBOUR_SOURCES}

#: the sweep-only key that scales the formation's offsets
OFFSET_SCALE = "formation.offset_scale"
ACCELERATION_SCALE = "obstacles.acceleration_std_scale"
WIND_KEYS = ("wind.std", "wind.time_constant")


def _numeric_fields(cls) -> list[str]:
    return [f.name for f in dataclasses.fields(cls) if f.type in ("float", "int")]


def valid_keys() -> list[str]:
    """Every key ``--set`` accepts."""
    keys = ["delta"]
    keys += [f"controller.{k}" for k in ControllerConfig.sweep_keys()]
    keys += [f"noise.{k}" for k in _numeric_fields(NoiseConfig)]
    keys += [f"sensing.{k}" for k in _numeric_fields(SensingConfig)]
    keys += [f"communication.{k}" for k in _numeric_fields(CommunicationConfig)]
    keys += list(WORD_KEYS)
    keys += ["formation.speed", "formation.ramp_time", OFFSET_SCALE, ACCELERATION_SCALE]
    keys += list(WIND_KEYS)
    return keys


def parse_set(text: str) -> tuple[str, list[float | str]]:
    """``KEY=V1,V2,...`` (or ``KEY1+KEY2=V1,...``, one axis setting all the keys)
    -> (canonical key(s) joined by ``+``, values); UsageError naming the problem."""
    if "=" not in text:
        raise UsageError(f"--set {text!r}: expected KEY=V1,V2,...")
    joined, _, values = text.partition("=")
    keys = [k.strip() for k in joined.split("+")]
    for key in keys:
        if key not in valid_keys():
            raise UsageError(f"--set {key!r}: unknown key; valid keys: {', '.join(valid_keys())}")
    key = "+".join(keys)
    canonical = [KEY_ALIASES.get(k, k) for k in keys]
    if len(set(canonical)) != len(canonical):
        raise UsageError(f"--set {key}: the same key is joined twice")
    words = [k for k in canonical if k in WORD_KEYS]
    if words and len(words) != len(canonical):
        raise UsageError(f"--set {key}: {words[0]} takes names, it cannot be joined to numbers")
    parsed = [_parsed_value(key, words, item.strip()) for item in values.split(",")]
    if not parsed:
        raise UsageError(f"--set {key}: no values")
    return "+".join(canonical), parsed


def _parsed_value(key: str, words: list[str], item: str) -> float | str:
    """One value of ``--set key=...``: a name every key of ``words`` accepts, or a
    finite number."""
    for w in words:
        if item not in WORD_KEYS[w]:
            raise UsageError(f"--set {w}: {item!r} is not one of {', '.join(WORD_KEYS[w])}")
    if words:
        return item
    try:
        value = float(item)
    except ValueError:
        raise UsageError(f"--set {key}: {item!r} is not a number") from None
    if not math.isfinite(value):
        raise UsageError(f"--set {key}: {item!r} is not finite")
    return value


def _scaled_offsets(scenario: Scenario, scale: float) -> Scenario:
    """Every UAV's offset and target offset multiplied by scale (> 0)."""
    scale = check_number(OFFSET_SCALE, scale, Interval(0.0, low_open=True))
    uavs = tuple(
        dataclasses.replace(
            u,
            offset=tuple(scale * c for c in u.offset),
            target_offset=tuple(scale * c for c in u.target_offset),
        )
        for u in scenario.uavs
    )
    return scenario.replace(uavs=uavs)


def _scaled_accelerations(scenario: Scenario, scale: float) -> Scenario:
    """Every white-noise obstacle's ``acceleration_std`` multiplied by scale (>= 0)."""
    scale = check_number(ACCELERATION_SCALE, scale, Interval(0.0))
    if not any(o.motion == "white-noise" for o in scenario.obstacles):
        raise ConfigError(ACCELERATION_SCALE, "the scenario has no white-noise obstacle")
    obstacles = tuple(
        dataclasses.replace(o, acceleration_std=scale * o.acceleration_std)
        if o.motion == "white-noise"
        else o
        for o in scenario.obstacles
    )
    return scenario.replace(obstacles=obstacles)


#: the sweep-only keys: each a named change of the scenario by one number
DERIVED_KEYS = {OFFSET_SCALE: _scaled_offsets, ACCELERATION_SCALE: _scaled_accelerations}

#: keys whose number stands for a field of another shape: ``wind.std`` is every axis's std
_VALUE_SHAPES = {"wind.std": lambda value: (value, value, value)}


def _field_value(key: str, current: Any, value: Any) -> Any:
    """``value`` of ``--set key`` in the type of the field's ``current`` value: an
    integer for an integer field (a sweep's values are numbers)."""
    if key in _VALUE_SHAPES:
        return _VALUE_SHAPES[key](value)
    if isinstance(current, int) and not isinstance(current, bool) and isinstance(value, float):
        if value != int(value):
            raise ConfigError(key, f"expected an integer, got {value:g}")
        return int(value)
    return value


def _with_section(scenario: Scenario, section: str, values: dict[str, Any]) -> Scenario:
    """The scenario with fields of one section replaced; the section checks them
    (ConfigError named ``section.field``)."""
    current = getattr(scenario, section)
    try:
        updated = dataclasses.replace(current, **values)
    except ConfigError as exc:
        raise ConfigError(f"{section}.{exc.field}", exc.reason) from None
    return scenario.replace(**{section: updated})


def _applied(scenario: Scenario, params: dict[str, Any]) -> Scenario:
    sections: dict[str, dict[str, Any]] = {}
    for key, value in params.items():
        if key in DERIVED_KEYS:
            scenario = DERIVED_KEYS[key](scenario, value)
            continue
        section, _, name = key.partition(".")
        current = getattr(getattr(scenario, section), name)
        sections.setdefault(section, {})[name] = _field_value(key, current, value)
    for section, values in sections.items():
        scenario = _with_section(scenario, section, values)
    return scenario


def apply_params(scenario: Scenario, params: dict[str, Any]) -> Scenario:
    """The scenario with the sweep's settings applied: each ``section.field`` key a
    :func:`dataclasses.replace` of that section, which checks itself, and each key of
    :data:`DERIVED_KEYS` its named change; the key ``plant`` (from ``--plant``) names
    the true vehicle.

    Raises:
        ScenarioError: a value the section refuses, ``--set KEY: reason``.
    """
    settings = {k: v for k, v in params.items() if k != "plant"}
    try:
        scenario = _applied(scenario, settings)
    except ConfigError as exc:
        raise ScenarioError(f"--set {exc.field}: {exc.reason}") from None
    if "plant" in params:
        from ccmpc.sim.simulate import with_plant

        scenario = with_plant(scenario, params["plant"])
    return scenario


#: fields left out of the scenario hash at one value (path in the scenario's content,
#: value; for most their default): a scenario that sets a field to that value hashes
#: as one without the field, so the stores of its runs resume under either
def _optional_fields() -> tuple[tuple[tuple[str, ...], Any], ...]:
    return (
        (("noise", "obstacle_initial_velocity_std"), 1.0),
        (("controller", "neighbourhood"), dataclasses.asdict(NeighbourhoodSettings())),
        (("random_transitions",), None),
        (("controller", "solver", "project_inputs"), True),
        (("communication",), dataclasses.asdict(CommunicationConfig())),
        # 0 (the monitor off) rather than the default: runs without the monitor are
        # resumable by a scenario file that sets [controller] unconverged_residual = 0
        # (a --set value enters the run key, not the scenario hash, so --set cannot)
        (("controller", "solver", "unconverged_residual"), 0.0),
        (("controller", "solver", "unconverged_steps"), 10),
        (("controller", "avoidance", "delta_ceiling"), 0.0),
        (("controller", "avoidance", "relaxation_clearance"), 0.05),
        (("controller", "avoidance", "speed_lookahead"), 0.25),
    )


#: keys of each ``[[obstacle]]`` left out of the scenario hash at their default (the
#: per-obstacle tracking keys: an obstacle that does not set them hashes as before)
_OPTIONAL_OBSTACLE_KEYS = (
    ("measurement_std", None),
    ("detection_probability", 1.0),
    ("tracker_acceleration_std", None),
    ("tracker", "constant-velocity"),
)


def scenario_hash(scenario: Scenario) -> str:
    """SHA-256 (hex) of the scenario's canonical content: every validated field
    (defaults filled in) as sorted JSON, without ``source`` (where it was read from)
    and without the fields of ``_optional_fields`` and the obstacles' keys of
    ``_OPTIONAL_OBSTACLE_KEYS`` at their listed values."""
    content = dataclasses.asdict(scenario)
    del content["source"]
    for path, value in _optional_fields():
        *parents, name = path
        holder = content
        for key in parents:
            holder = holder[key]
        if name in holder and holder[name] == value:
            del holder[name]
    for obstacle in content["obstacles"]:
        for name, value in _OPTIONAL_OBSTACLE_KEYS:
            if obstacle.get(name, value) == value:
                obstacle.pop(name, None)
    content["vehicle"]["model"] = scenario.vehicle.name
    text = json.dumps(content, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep.

    ``duration`` is what ``simulate`` is given (None: the scenario's);
    ``scenario_hash`` and ``duration_s`` (the simulated time either way) identify
    the sweep the run belongs to and enter its key.
    """

    scenario: str
    method: str
    seed: int
    params: tuple[tuple[str, float], ...]
    duration: float | None
    scenario_hash: str | None = None
    duration_s: float | None = None

    @property
    def params_dict(self) -> dict[str, float]:
        return dict(self.params)

    @property
    def key(self) -> str:
        return run_key(
            self.method, self.seed, self.params_dict, self.scenario_hash, self.duration_s
        )


def build_grid(
    scenario: str,
    methods: list[str],
    sets: list[tuple[str, list[float]]],
    runs: int,
    first_seed: int,
    duration: float | None,
    *,
    resolved: Scenario | None = None,
) -> list[RunSpec]:
    """The product of the --set values, the methods and the seeds.

    ``resolved``: the scenario ``scenario`` names (default: resolved here); its
    hash and the simulated time (``duration``, or the scenario's if None) go
    into every run's key.
    """
    if not methods:
        raise UsageError(f"--methods: no method given; valid: {', '.join(method_names())}")
    for m in methods:
        if m not in method_names():
            raise UsageError(f"--methods: unknown method {m!r}; valid: {', '.join(method_names())}")
    if len(set(methods)) != len(methods):
        raise UsageError("--methods: the same method is given twice")
    axes = [k.split("+") for k, _ in sets]
    keys = [k for axis in axes for k in axis]
    if len(set(keys)) != len(keys):
        raise UsageError("--set: the same key is given twice")
    value_lists = [v for _, v in sets] or [[]]
    combos = itertools.product(*value_lists) if sets else [()]
    if resolved is None:
        from ccmpc.scenarios import resolve_scenario

        resolved = resolve_scenario(scenario)
    digest = scenario_hash(resolved)
    duration_s = float(resolved.duration if duration is None else duration)
    specs = []
    for combo in combos:
        params = tuple(
            (key, value) for axis, value in zip(axes, combo, strict=True) for key in axis
        )
        for method in methods:
            for seed in range(first_seed, first_seed + runs):
                specs.append(RunSpec(scenario, method, seed, params, duration, digest, duration_s))
    return specs
