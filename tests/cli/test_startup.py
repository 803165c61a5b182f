"""What the command line imports before it runs anything (its speed is measured by
``deepmotion bench startup``, not here), the parsers a command line builds, the help texts
shared between commands, and the commands ``train`` prints to run next."""

from __future__ import annotations

import argparse
import json
import os
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

import deepmotion
from deepmotion.cli.main import COMMAND_MODULES, GYM_EPILOG, build_parser, main
from deepmotion.cli.train_cmd import next_commands
from deepmotion.data.paths import DATA_HELP

HEAVY = ("torch", "numpy", "scipy", "matplotlib", "pandas", "PIL", "onnx", "gymnasium")
LIGHT_COMMANDS = list(COMMAND_MODULES)
# The fresh interpreters import the package under test (not another installed copy).
ENV = {**os.environ, "PYTHONPATH": str(Path(deepmotion.__file__).resolve().parents[1])}


def imported_after(code: str) -> list[str]:
    """The heavy packages in sys.modules after a fresh interpreter runs ``code``."""
    probe = f"{code}\nimport json, sys\nprint(json.dumps(sorted(set(sys.modules))))"
    done = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True, env=ENV
    )
    modules = json.loads(done.stdout.strip().splitlines()[-1])
    return [m for m in HEAVY if m in modules]


def test_importing_the_command_line_imports_no_heavy_package() -> None:
    assert imported_after("import deepmotion.cli.main") == []
    assert imported_after("import numpy") == ["numpy"]  # the probe sees a heavy import


@pytest.mark.parametrize("command", LIGHT_COMMANDS)
def test_a_subcommands_help_imports_no_heavy_package(command: str) -> None:
    code = (
        "from deepmotion.cli.main import build_parser\n"
        f"build_parser([{command!r}]).format_help()\n"
        "import contextlib, io\n"
        "with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):\n"
        f"    build_parser([{command!r}, '--help']).parse_args([{command!r}, '--help'])\n"
    )
    assert imported_after(code) == []


def _subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def test_each_module_registers_its_command_and_a_command_line_builds_only_its_own() -> None:
    assert list(_subcommands(build_parser())) == list(COMMAND_MODULES)
    for name in LIGHT_COMMANDS:
        assert list(_subcommands(build_parser([name, "--help"]))) == [name]
    # a top-level option or an unknown word builds them all (so the error lists them)
    assert len(_subcommands(build_parser(["--version"]))) == len(COMMAND_MODULES)
    assert len(_subcommands(build_parser(["nope"]))) == len(COMMAND_MODULES)


def test_python_dash_m_deepmotion_runs_the_command(tmp_path: Path) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "deepmotion", "export", "--help"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=ENV,
    )
    assert done.returncode == 0 and "usage: deepmotion export" in done.stdout


def test_the_top_level_help_names_the_gym_environment(capsys) -> None:
    envs = pytest.importorskip("deepmotion.envs")
    assert f"'{envs.ENV_ID}'" in GYM_EPILOG and f'make("{envs.ENV_ID}"' in GYM_EPILOG
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    assert envs.ENV_ID in out and "import deepmotion.envs" in out


def _data_helps(parser: argparse.ArgumentParser, where: str = "") -> list[tuple[str, str]]:
    """(command, help) of every --data option and scene-folders argument under ``parser``."""
    found = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                found += _data_helps(sub, f"{where} {name}".strip())
        elif "--data" in action.option_strings or (
            action.dest == "folders" and action.nargs == "*"
        ):
            found.append((where, action.help))
    return found


def test_every_data_option_says_where_data_is_looked_for() -> None:
    helps = [h for name in LIGHT_COMMANDS for h in _data_helps(build_parser([name]))]
    commands = {where for where, _ in helps}
    assert {"train", "reproduce", "sweep", "data check", "crowd calibrate"} <= commands
    assert {"bench lidar", "bench crowd", "bench detour", "bench training"} <= commands
    # evaluate adds where a checkpoint's own scenes are found
    assert all(text.startswith(DATA_HELP) for _, text in helps), helps
    assert "$DEEPMOTION_DATA" in DATA_HELP and "cache" in DATA_HELP


def test_train_prints_commands_that_parse(tmp_path: Path) -> None:
    out = tmp_path / "my runs" / "lstm"
    args = argparse.Namespace(
        out=str(out), data=[str(tmp_path / "a"), str(tmp_path / "b")], method="deepmotion_lstm"
    )
    evaluate, export = next_commands(args, out / "best.pt")
    for line, command in ((evaluate, "evaluate"), (export, "export")):
        argv = shlex.split(line)
        assert argv[0] == "deepmotion" and argv[1] == command
        parsed = build_parser(argv[1:]).parse_args(argv[1:])
        # evaluate takes several checkpoints, export one
        assert parsed.checkpoint in (str(out / "best.pt"), [str(out / "best.pt")])
    assert shlex.split(evaluate)[-4:] == [*args.data, "--out", str(out / "eval")]
    assert shlex.split(export)[-1] == str(out / "deepmotion_lstm.onnx")
    # without --data the defaults are left to the next command too
    args.data = None
    assert "--data" not in next_commands(args, out / "best.pt")[0]
