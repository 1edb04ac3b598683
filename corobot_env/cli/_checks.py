"""Checks every sub-command runs on its arguments before any long work.

Output paths (``--out``, ``--save``, ``--png``, ``--plot``, ``--mesh``, ``--ply``) are probed
for writability at once, so a typo or a read-only folder is refused in the first second, not
after a 60 s benchmark; argparse's own errors come out as the same one line
``corobot CMD: error: …`` (exit 2) as the project's errors do.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path
from typing import Any, NoReturn

from corobot_env.core.errors import CorobotError

#: Attributes of a parsed command line that name something the command will write.
OUTPUT_OPTIONS = ("out", "save", "png", "plot", "mesh", "ply")


class CliError(CorobotError, ValueError):
    """A command-line argument the command cannot use (the message names the option)."""


class OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose refusals are one line ``PROG: error: MESSAGE`` (exit 2)."""

    def error(self, message: str) -> NoReturn:
        """Print the one-line refusal and exit with status 2."""
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def check_writable(path: Path, option: str) -> None:
    """Raise :class:`CliError` unless something can be created at ``path``.

    The nearest existing folder on the way to ``path`` must accept a new file (probed by
    creating and removing one: permissions, read-only mounts and ``/proc`` all count), and no
    part of the way may be a file.
    """
    path = Path(path)
    probe = path if path.is_dir() else path.parent
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise CliError(f"{option} {path}: {probe} is a file, not a folder")
    try:
        with tempfile.TemporaryFile(dir=probe):
            pass
    except OSError as exc:
        raise CliError(f"{option} {path}: cannot write in {probe} ({exc.strerror or exc})") from exc


def check_outputs(args: argparse.Namespace, folders: tuple[str, ...] = ()) -> None:
    """:func:`check_writable` on every output option the command line sets.

    ``folders`` names the options that are output folders: an existing file there is refused.
    """
    for name in OUTPUT_OPTIONS:
        value: Any = getattr(args, name, None)
        if isinstance(value, (str, Path)) and str(value):
            path = Path(value)
            if name in folders and path.exists() and not path.is_dir():
                raise CliError(f"--{name} {path}: is a file; an output folder is needed")
            check_writable(path, f"--{name}")


def positive_int(text: str) -> int:
    """An argparse type: an integer ≥ 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} must be ≥ 1")
    return value


def fail(command: str, message: object) -> int:
    """Print ``corobot COMMAND: error: MESSAGE`` on stderr; returns 2 (the exit status)."""
    print(f"corobot {command}: error: {message}", file=sys.stderr)
    return 2
