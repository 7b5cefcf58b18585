"""The command line's surface: `ccmpc scenarios show` round-trips through `ccmpc check`;
every argument has help and every command an epilog of example command lines that
parse."""

from __future__ import annotations

import argparse
import shlex
import subprocess
import sys

import pytest

from ccmpc import cli
from ccmpc.scenarios import builtin_names, builtin_scenario, builtin_toml, load_scenario

pytestmark = pytest.mark.integration


def ccmpc(*args, **kwargs):
    return subprocess.run(
        [sys.executable, "-m", "ccmpc.cli", *args], capture_output=True, text=True, **kwargs
    )


# --- `ccmpc scenarios` ------------------------------------------------------------------


def test_show_paper_scenario_to_a_file_round_trips_through_check(tmp_path):
    mine = tmp_path / "mine.toml"
    with mine.open("w") as stdout:  # `ccmpc scenarios show paper-dynamic-obstacles > mine.toml`
        proc = subprocess.run(
            [sys.executable, "-m", "ccmpc.cli", "scenarios", "show", "paper-dynamic-obstacles"],
            stdout=stdout,
            stderr=subprocess.PIPE,
            text=True,
        )
    assert proc.returncode == 0 and proc.stderr == ""
    assert mine.read_text() == builtin_toml("paper-dynamic-obstacles")
    check = ccmpc("check", str(mine))
    assert check.returncode == 0, check.stderr
    assert check.stdout == f"{mine}: ok (paper-dynamic-obstacles: 3 UAVs, 2 obstacles, 30 s)\n"


@pytest.mark.parametrize("name", builtin_names())
def test_every_builtin_shown_round_trips_through_check(name, tmp_path, capsys):
    assert cli.main(["scenarios", "show", name]) == 0
    path = tmp_path / f"{name}.toml"
    path.write_text(capsys.readouterr().out)
    assert cli.main(["check", str(path)]) == 0
    assert capsys.readouterr().out.startswith(f"{path}: ok ({name}: ")
    builtin = builtin_scenario(name)
    assert load_scenario(path).replace(source=builtin.source) == builtin  # the same scenario


def test_scenarios_alone_and_scenarios_list_print_one_line_per_builtin(capsys):
    assert cli.main(["scenarios"]) == 0
    alone = capsys.readouterr().out
    assert cli.main(["scenarios", "list"]) == 0
    assert capsys.readouterr().out == alone
    lines = alone.splitlines()
    assert [line.split()[0] for line in lines] == builtin_names()


def test_show_of_an_unknown_name_is_one_line_naming_it_and_the_builtins():
    proc = ccmpc("scenarios", "show", "paper-dynamic")
    assert proc.returncode == 2 and proc.stdout == ""
    assert "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    assert "'paper-dynamic'" in proc.stderr
    assert all(name in proc.stderr for name in builtin_names())


def test_show_without_a_name_or_an_unknown_action_exits_2():
    for args in (["scenarios", "show"], ["scenarios", "shwo"]):
        proc = ccmpc(*args)
        assert proc.returncode == 2 and "Traceback" not in proc.stderr
        assert proc.stderr.splitlines()[-1].startswith("ccmpc scenarios")


def test_a_reader_that_closes_the_pipe_early_is_no_error():
    proc = subprocess.run(
        f"{shlex.quote(sys.executable)} -m ccmpc.cli scenarios show swarm-20 | head -c 1",
        shell=True,
        capture_output=True,
        text=True,
    )
    assert proc.stdout == "#" and proc.stderr == ""


# --- help and examples --------------------------------------------------------------------


def parsers(parser: argparse.ArgumentParser, path=("ccmpc",)):
    """(command path, parser) of the parser and every sub-parser, depth first."""
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, child in action.choices.items():
                yield from parsers(child, (*path, name))


def example_lines(epilog: str) -> list[str]:
    """The command lines of an epilog's ``examples:`` block (continuations joined)."""
    block = epilog.split("examples:\n", 1)[1].split("\n\n", 1)[0]
    return [line.strip() for line in block.replace("\\\n", " ").splitlines() if line.strip()]


def test_every_command_and_every_argument_has_help():
    missing = []
    for path, parser in parsers(cli.build_parser()):
        for action in parser._actions:
            if not action.help or action.help == argparse.SUPPRESS:
                missing.append(f"{' '.join(path)}: {action.option_strings or action.dest}")
            if isinstance(action, argparse._SubParsersAction):
                missing += [
                    f"{' '.join(path)} {choice.dest}"
                    for choice in action._choices_actions
                    if not choice.help
                ]
        if not parser.description and len(path) > 1:
            missing.append(f"{' '.join(path)}: description")
    assert not missing, missing


def test_every_command_has_examples_and_they_parse():
    parser = cli.build_parser()
    for path, sub in parsers(parser):
        assert sub.epilog and "examples:\n" in sub.epilog, " ".join(path)
        lines = example_lines(sub.epilog)
        assert lines, " ".join(path)
        if len(path) > 1:  # a command's own examples use that command
            assert any(shlex.split(line)[: len(path)] == list(path) for line in lines), path
        for line in lines:
            for command in line.split("&&"):
                words = shlex.split(command.split(">")[0].split("|")[0])
                assert words[0] == "ccmpc", line
                if words[1:] == ["COMMAND", "--help"]:
                    continue
                try:
                    parser.parse_args(words[1:])
                except SystemExit:
                    pytest.fail(f"example of {' '.join(path)} does not parse: {line}")


def test_help_of_every_command_prints_and_exits_0(capsys):
    for path, _ in parsers(cli.build_parser()):
        with pytest.raises(SystemExit) as exit_:
            cli.main([*path[1:], "--help"])
        assert exit_.value.code == 0
        out = capsys.readouterr().out
        assert out.startswith(f"usage: {' '.join(path)}") and "examples:" in out


def test_build_parser_has_no_side_effects(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    first = cli.build_parser().format_help()
    assert cli.build_parser().format_help() == first
    assert list(tmp_path.iterdir()) == []


def test_demo_flags_reach_the_demo(monkeypatch):
    from ccmpc.examples import cartpole_demo

    calls = []
    monkeypatch.setattr(cartpole_demo, "main", lambda argv, prog: calls.append(argv) or 0)
    assert cli.main(["demo", "cartpole"]) == 0
    assert cli.main(["demo", "cartpole", "--duration", "2.5", "--out", "x.png"]) == 0
    assert calls == [[], ["--out", "x.png", "--duration", "2.5"]]
