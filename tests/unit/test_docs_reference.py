"""The reference pages cannot drift from the code.

The generated pages (docs/gen_reference.py) must equal what the generator makes of the
code now; the generated and the hand-written pages must name every command and flag,
every scenario key and controller setting, every solver status, every key of a real
metrics.json and every array of a real trajectory.npz.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import re
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
REFERENCE = ROOT / "docs" / "reference"


@pytest.fixture(scope="module")
def generator():
    spec = importlib.util.spec_from_file_location(
        "gen_reference", ROOT / "docs" / "gen_reference.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def pages(generator):
    return generator.render()


def _page(name: str) -> str:
    return (REFERENCE / name).read_text()


def _first_column(text: str) -> set[str]:
    """The code spans in the first column of every Markdown table row."""
    names = set()
    for line in text.splitlines():
        match = re.match(r"\| (.*?) \|", line)
        if match:
            names.update(re.findall(r"`([^`]+)`", match.group(1)))
    return names


def test_generated_pages_equal_the_committed_files(pages):
    assert set(pages) == {"cli.md", "scenario-keys.md", "solver-statuses.md"}
    stale = [name for name, text in pages.items() if _page(name) != text]
    assert not stale, (
        f"docs/reference/{', '.join(stale)} out of date with the code; regenerate with: "
        "python docs/gen_reference.py"
    )


def test_generation_is_deterministic_and_independent_of_the_terminal(generator, monkeypatch):
    first = generator.render()
    monkeypatch.setenv("COLUMNS", "40")
    assert generator.render() == first


def test_check_mode_reports_a_stale_page(generator, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(generator, "REFERENCE", tmp_path)
    assert generator.main(["--check"]) == 1
    assert "python docs/gen_reference.py" in capsys.readouterr().err
    assert generator.main([]) == 0
    assert generator.main(["--check"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "cli.md",
        "scenario-keys.md",
        "solver-statuses.md",
    ]


def _parsers(parser: argparse.ArgumentParser):
    yield parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for child in action.choices.values():
                yield from _parsers(child)


def test_cli_page_has_every_command_flag_and_example():
    from ccmpc.cli_parser import build_parser

    text = _page("cli.md")
    parsers = list(_parsers(build_parser()))
    assert len(parsers) == 12  # ccmpc, 9 commands, scenarios list and show
    for parser in parsers:
        assert f"`{parser.prog}` {{#{parser.prog.replace(' ', '-')}}}" in text, parser.prog
        for action in parser._actions:
            for flag in action.option_strings:
                if flag not in ("-h", "--help"):
                    assert f"`{flag}" in text, (parser.prog, flag)
        for line in (parser.epilog or "").splitlines()[1:]:
            if line.strip().startswith("ccmpc"):
                assert line.strip() in text, line


def test_scenario_keys_page_has_every_key_and_controller_setting():
    from ccmpc.avoidance.config import ControllerConfig
    from ccmpc.scenarios import schema
    from ccmpc.sweep.grid import valid_keys
    from ccmpc.vehicles import VEHICLES

    text = _page("scenario-keys.md")
    settings = ControllerConfig.setting_fields()
    assert len(settings) >= 60
    controller = text[text.index("## `[controller]`") : text.index("## Keys of `--set`")]
    rows = re.findall(r"^\| `(\w+)` \|", controller, flags=re.MULTILINE)
    assert rows == [f.name for f in settings]
    assert f"The formation controller's {len(settings)} settings" in controller
    for f in settings:
        row = next(line for line in controller.splitlines() if line.startswith(f"| `{f.name}` |"))
        plain = row.replace("\\|", "|").replace("\\*", "*")
        assert " ".join(f.metadata["doc"].split()) in plain, f.name
        sweepable = f"controller.{f.name}" in valid_keys()
        assert row.split(" | ")[5] == ("yes" if sweepable else ""), f.name

    for cls in (
        schema.FormationSpec,
        schema.UAVSpec,
        schema.ObstacleSpec,
        schema.RandomTransitions,
        schema.NoiseConfig,
        schema.SimulationConfig,
        schema.PlantConfig,
        schema.WindConfig,
        schema.SensingConfig,
        schema.CommunicationConfig,
    ):
        for f in dataclasses.fields(cls):
            assert f"| `{f.name}` |" in text, (cls.__name__, f.name)
    for name, cls in VEHICLES.items():
        assert f'`model = "{name}"`' in text
        for f in dataclasses.fields(cls):
            assert f"| `{f.name}` |" in text, (name, f.name)
    for key in ("name", "duration", "seed"):
        assert f"| `{key}` |" in text
    # the defaults shown are the code's: spot checks against independent literals
    assert "| `delta` | number | - | `0.003` | (0, 0.5) | yes |" in text
    assert '| `shooting` | string | — | `"single"` | one of `"single"`, `"multiple"` |' in text
    assert "| `duration` | number | s | required | > 0 |" in text


def test_solver_statuses_page_has_every_status_and_response(generator):
    from ccmpc.ocp.status import SolverStatus

    text = _page("solver-statuses.md")
    for status in SolverStatus:
        kind = "refused" if status.failed else "taken"
        assert re.search(rf"^\| `{int(status)}` \| \[`{status.name}`\].*\| {kind} \|", text, re.M)
        assert f"### `{status.name}`" in text
    assert set(generator.CONTROLLER_RESPONSE) == {s.name for s in SolverStatus}


def test_output_files_page_names_every_key_and_array_of_a_real_run(tmp_path):
    import ccmpc

    scenario = ccmpc.builtin_scenario("paper-dynamic-obstacles")
    result = ccmpc.simulate(scenario, method="potential-field", duration=0.05)
    ccmpc.write_run(result, tmp_path)
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    with np.load(tmp_path / "trajectory.npz") as data:
        arrays = {name: data[name] for name in data.files}

    text = _page("output-files.md")
    named = _first_column(text)
    keys = set(metrics) | set(metrics["uavs"][0])
    assert len(keys) > 20
    assert not keys - named, keys - named
    for name in ("chance_margin_m", "solve_time_ms", "collision_steps_during"):
        row = next(line for line in text.splitlines() if line.startswith(f"| `{name}` |"))
        for sub in metrics[name]:
            assert f"`{sub}`" in row, (name, sub)

    section = text[text.index("### `trajectory.npz`") : text.index("## A sweep folder")]
    rows = dict(re.findall(r"^\| `(\w+)` \| (\([^|]*\)) \|", section, flags=re.MULTILINE))
    assert set(rows) == set(arrays)
    sizes = {"K": result.t.size, "n": 3, "n_o": 2, "B": 2 + 3 - 1, "n_u": 4}
    for name, shape in rows.items():
        dims = [d.strip() for d in shape.strip("(),").split(",") if d.strip()]
        expected = tuple(sizes[d] if d in sizes else int(d) for d in dims)
        assert arrays[name].shape == expected, (name, shape, arrays[name].shape)
    dtypes = dict(re.findall(r"^\| `(\w+)` \| \([^|]*\) \| (\w+) \|", section, flags=re.MULTILINE))
    for name, dtype in dtypes.items():
        assert arrays[name].dtype == np.dtype(dtype), (name, dtype)


def test_api_page_documents_every_public_name():
    import ccmpc

    text = _page("api.md")
    documented = set(re.findall(r"^::: ccmpc\.(\w+)$", text, flags=re.MULTILINE))
    assert "::: ccmpc\n" in text
    assert documented == set(ccmpc.__all__) - {"__version__"}


def test_every_reference_page_is_in_the_nav():
    text = (ROOT / "mkdocs.yml").read_text()
    for page in sorted(REFERENCE.glob("*.md")):
        assert f"reference/{page.name}" in text, page.name
