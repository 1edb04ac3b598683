"""The ``corobot`` command: one sub-command per pipeline stage.

Each sub-command lives in its own module ``corobot_env.cli.<name>`` exposing
``add_arguments(parser)`` and ``run(args) -> int``; this dispatcher only wires them, so stages
stay independent and a missing optional dependency affects only its own sub-command.
Errors the project raises on purpose (:class:`~corobot_env.core.errors.CorobotError`), argparse's
refusals and file-system errors are printed as one line ``corobot CMD: error: …`` and exit with
status 2, never as a traceback; output paths are checked for writability before the command
starts (:mod:`corobot_env.cli._checks`).
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys
from collections.abc import Sequence

from corobot_env import __version__
from corobot_env.cli._checks import OneLineParser, check_outputs, fail
from corobot_env.core.errors import CorobotError

#: sub-command → (module, one-line help), in pipeline order.
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "fuse": ("corobot_env.cli.fuse", "fuse a sensor log into a NED trajectory and CLOUD.npz"),
    "synth": ("corobot_env.cli.synth", "synthesise thesis-format GPS/INS CSV from logged poses"),
    "terrain": ("corobot_env.cli.terrain", "build the implicit terrain map from CLOUD.npz"),
    "worlds": ("corobot_env.cli.worlds", "build worlds and generate scenario suites"),
    "demo": ("corobot_env.cli.demo", "run the thesis closed loop (RHC + PI) on the campus"),
    "bench": ("corobot_env.cli.bench", "compare planners on a scenario suite"),
    "train": ("corobot_env.cli.train", "train an RL agent with stable-baselines3"),
    "eval": ("corobot_env.cli.evaluate", "evaluate a policy on a suite's test split"),
    "deploy": ("corobot_env.cli.deploy", "run a policy on the Corobot (or its emulator)"),
}


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The argument parser with every sub-command whose module is installed.

    Args:
        command: import only this sub-command's module (the others get their one-line help
            and no arguments), so ``corobot fuse …`` does not pay for torch, numba or matplotlib
            imports of other stages; ``""`` imports none (``corobot --help``); None imports all.
    """
    parser = OneLineParser(prog="corobot", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"corobot-env {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module_name, help_text) in SUBCOMMANDS.items():
        if importlib.util.find_spec(module_name) is None:
            continue
        p = sub.add_parser(name, help=help_text, description=help_text)
        if command is None or command == name:
            module = importlib.import_module(module_name)
            module.add_arguments(p)
            p.set_defaults(_run=module.run, _folders=getattr(module, "OUTPUT_FOLDERS", ()))
    return parser


def _command_of(argv: Sequence[str]) -> str:
    """The sub-command named by ``argv`` (its first positional word), or "" when none is."""
    for word in argv:
        if not word.startswith("-"):
            return word if word in SUBCOMMANDS else ""
    return ""


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``corobot`` console script."""
    words = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(_command_of(words))
    args = parser.parse_args(words)
    if not getattr(args, "_run", None):
        parser.print_help()
        return 1
    try:
        check_outputs(args, args._folders)
        return int(args._run(args) or 0)
    except CorobotError as exc:
        return fail(args.command, exc)
    except OSError as exc:  # a file that vanished or filled the disk mid-run: still one line
        return fail(args.command, f"{exc.filename or ''}: {exc.strerror or exc}".lstrip(": "))
    except KeyboardInterrupt:
        print(f"corobot {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
