"""The ``corobot`` dispatcher: every sub-command listed, only the named one imported."""

from __future__ import annotations

import subprocess
import sys

import pytest

from corobot_env.cli import SUBCOMMANDS, _command_of, build_parser, main


def test_help_lists_every_sub_command(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for name in SUBCOMMANDS:
        assert name in out


def test_the_command_is_the_first_positional_word() -> None:
    assert _command_of(["fuse", "log.csv", "--out", "x"]) == "fuse"
    assert _command_of(["--version"]) == ""
    assert _command_of(["nosuch", "fuse"]) == ""


def test_a_full_parser_knows_every_sub_command_s_arguments() -> None:
    args = build_parser().parse_args(["worlds", "check", "x.json"])
    assert args.command == "worlds" and callable(args._run)


def test_naming_one_sub_command_imports_no_other() -> None:
    code = (
        "import sys; from corobot_env.cli import build_parser; build_parser('synth');"
        "print(sorted(m for m in sys.modules if m.startswith('corobot_env.cli.')"
        " and m != 'corobot_env.cli._checks'))"  # the shared argument checks are always loaded
    )
    out = subprocess.run(
        [sys.executable, "-c", code], check=True, capture_output=True, text=True
    ).stdout
    assert out.strip() == "['corobot_env.cli.synth']"


def test_no_command_prints_help_and_fails(capsys: pytest.CaptureFixture[str]) -> None:
    assert main([]) == 1
    assert "COMMAND" in capsys.readouterr().out
