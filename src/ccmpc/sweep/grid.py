"""Sweep grids: ``--set KEY=V1,V2,...`` parsing, validation and run keys.

A sweep is the product of the ``--set`` values, the methods and the seeds.
Keys name scenario or controller settings:

* ``delta`` (short for ``controller.delta``);
* ``controller.<field>`` for any numeric field of
  :class:`~ccmpc.avoidance.config.ControllerConfig`;
* ``noise.<field>`` for any field of :class:`~ccmpc.scenarios.schema.NoiseConfig`;
* ``formation.speed`` and ``formation.ramp_time``.

Every run has a canonical key, the JSON of (method, seed, params) with sorted
keys, by which finished runs are recognised when a sweep resumes.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
from dataclasses import dataclass
from typing import Any

from ccmpc.avoidance.config import METHODS, ControllerConfig
from ccmpc.errors import ScenarioError
from ccmpc.scenarios.schema import NoiseConfig, Scenario

__all__ = ["RunSpec", "apply_params", "build_grid", "parse_set", "run_key", "valid_keys"]

ALIASES = {"delta": "controller.delta"}


def _numeric_fields(cls) -> list[str]:
    out = []
    defaults = cls()
    for f in dataclasses.fields(cls):
        value = getattr(defaults, f.name)
        if isinstance(value, int | float) and not isinstance(value, bool):
            out.append(f.name)
    return out


def valid_keys() -> list[str]:
    """Every key ``--set`` accepts."""
    keys = ["delta"]
    keys += [f"controller.{k}" for k in _numeric_fields(ControllerConfig)]
    keys += [f"noise.{k}" for k in _numeric_fields(NoiseConfig)]
    keys += ["formation.speed", "formation.ramp_time"]
    return keys


def parse_set(text: str) -> tuple[str, list[float]]:
    """``KEY=V1,V2,...`` -> (canonical key, values); ScenarioError naming the problem."""
    if "=" not in text:
        raise ScenarioError(f"--set {text!r}: expected KEY=V1,V2,...")
    key, _, values = text.partition("=")
    key = key.strip()
    if key not in valid_keys():
        raise ScenarioError(f"--set {key!r}: unknown key; valid keys: {', '.join(valid_keys())}")
    parsed = []
    for item in values.split(","):
        item = item.strip()
        try:
            value = float(item)
        except ValueError:
            raise ScenarioError(f"--set {key}: {item!r} is not a number") from None
        if not math.isfinite(value):
            raise ScenarioError(f"--set {key}: {item!r} is not finite")
        parsed.append(value)
    if not parsed:
        raise ScenarioError(f"--set {key}: no values")
    return ALIASES.get(key, key), parsed


def apply_params(scenario: Scenario, params: dict[str, float]) -> Scenario:
    """The scenario with the sweep's settings applied (and validated)."""
    controller, noise, formation = scenario.controller, scenario.noise, scenario.formation
    for key, value in params.items():
        section, _, name = key.partition(".")
        target = {"controller": controller, "noise": noise, "formation": formation}[section]
        current = getattr(target, name)
        if isinstance(current, int) and not isinstance(current, bool):
            if value != int(value) or value < 1:
                raise ScenarioError(f"--set {key}: {value:g} must be a positive integer")
            value = int(value)
        elif value < 0:
            raise ScenarioError(f"--set {key}: {value:g} must be >= 0")
        updated = dataclasses.replace(target, **{name: value})
        if section == "controller":
            controller = updated
        elif section == "noise":
            noise = updated
        else:
            formation = updated
    if not 0.0 < controller.delta < 0.5:
        raise ScenarioError(f"--set delta: {controller.delta:g} must lie in (0, 0.5)")
    if controller.zeta * controller.sampling_time > 1.0 + 1e-12:
        raise ScenarioError("--set: zeta * sampling_time must stay <= 1")
    if formation.ramp_time <= 0:
        raise ScenarioError("--set formation.ramp_time: must be > 0")
    return scenario.replace(controller=controller, noise=noise, formation=formation)


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep."""

    scenario: str
    method: str
    seed: int
    params: tuple[tuple[str, float], ...]
    duration: float | None

    @property
    def params_dict(self) -> dict[str, float]:
        return dict(self.params)

    @property
    def key(self) -> str:
        return run_key(self.method, self.seed, self.params_dict)


def run_key(method: str, seed: int, params: dict[str, Any]) -> str:
    """Canonical identity of a run (sorted JSON)."""
    return json.dumps({"method": method, "params": params, "seed": seed}, sort_keys=True)


def build_grid(
    scenario: str,
    methods: list[str],
    sets: list[tuple[str, list[float]]],
    runs: int,
    first_seed: int,
    duration: float | None,
) -> list[RunSpec]:
    """The product of the --set values, the methods and the seeds."""
    for m in methods:
        if m not in METHODS:
            raise ScenarioError(f"--methods: unknown method {m!r}; valid: {', '.join(METHODS)}")
    keys = [k for k, _ in sets]
    if len(set(keys)) != len(keys):
        raise ScenarioError("--set: the same key is given twice")
    value_lists = [v for _, v in sets] or [[]]
    combos = itertools.product(*value_lists) if sets else [()]
    specs = []
    for combo in combos:
        params = tuple(zip(keys, combo, strict=True))
        for method in methods:
            for seed in range(first_seed, first_seed + runs):
                specs.append(RunSpec(scenario, method, seed, params, duration))
    return specs
