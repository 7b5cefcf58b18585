"""Scenarios: the TOML schema and the built-in scenarios."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from ccmpc.errors import ScenarioError
from ccmpc.scenarios.reader import load_scenario, parse_scenario
from ccmpc.scenarios.sections import Scenario

__all__ = [
    "Scenario",
    "builtin_names",
    "builtin_scenario",
    "builtin_toml",
    "describe_builtins",
    "load_scenario",
    "parse_scenario",
    "resolve_scenario",
]


def _builtin_dir():
    return resources.files("ccmpc.scenarios").joinpath("builtin")


def builtin_names() -> list[str]:
    """Names of the built-in scenarios.

    Examples:
        >>> import ccmpc
        >>> "paper-dynamic-obstacles" in ccmpc.builtin_names()
        True
    """
    return sorted(p.name[:-5] for p in _builtin_dir().iterdir() if p.name.endswith(".toml"))


def describe_builtins() -> list[tuple[str, str]]:
    """(name, first comment line) of each built-in scenario."""
    rows = []
    for name in builtin_names():
        text = _builtin_dir().joinpath(f"{name}.toml").read_text()
        first = text.splitlines()[0].lstrip("# ").strip()
        rows.append((name, first))
    return rows


def builtin_toml(name: str) -> str:
    """The TOML text of built-in scenario ``name``, to copy and edit.

    Raises:
        ScenarioError: ``name`` is not a built-in scenario.

    Examples:
        >>> import ccmpc
        >>> text = ccmpc.builtin_toml("paper-dynamic-obstacles")
        >>> 'name = "paper-dynamic-obstacles"' in text
        True
    """
    if name not in builtin_names():
        raise ScenarioError(
            f"unknown built-in scenario {name!r}; built-ins: {', '.join(builtin_names())}"
        )
    return _builtin_dir().joinpath(f"{name}.toml").read_text()


def builtin_scenario(name: str) -> Scenario:
    """Built-in scenario ``name`` (``ccmpc scenarios`` lists them), validated.

    Examples:
        >>> import ccmpc
        >>> s = ccmpc.builtin_scenario("paper-dynamic-obstacles")
        >>> len(s.uavs), len(s.obstacles), s.duration
        (3, 2, 30.0)

    Raises:
        ScenarioError: ``name`` is not a built-in scenario.
    """
    builtin_toml(name)  # the error for an unknown name
    return resolve_scenario(name)


def resolve_scenario(name_or_path: str) -> Scenario:
    """A built-in scenario by name, or a scenario TOML file by path.

    Examples:
        >>> import ccmpc
        >>> ccmpc.resolve_scenario("paper-formation-change").name
        'paper-formation-change'
    """
    if name_or_path in builtin_names():
        with resources.as_file(_builtin_dir().joinpath(f"{name_or_path}.toml")) as path:
            scenario = load_scenario(path)
        return scenario.replace(source=name_or_path)
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        return load_scenario(path)
    raise ScenarioError(
        f"unknown scenario {name_or_path!r}: not a built-in ({', '.join(builtin_names())}) "
        "and not a .toml file"
    )
