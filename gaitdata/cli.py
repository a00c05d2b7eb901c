"""The ``gait`` command: a thin typed shell over the functions of gaitdata, learners and replay.

The subcommands come from the registry (:mod:`gaitdata.registry`, kind ``commands``): each entry
names a module exposing::

    HELP: str                                  # one line for ``gait --help``
    DESCRIPTION: str                           # the text of ``gait NAME --help``
    def add_arguments(p: argparse.ArgumentParser) -> None
    def run(args: argparse.Namespace) -> int   # exit status

The built-ins are declared in the project's ``[project.entry-points."gaitdata.commands"]`` table
(``gait fit`` and ``gait bo`` live in ``learners.commands``, ``gait simulate``, ``replay`` and
``demo`` in ``replay.commands``: this module imports none of them by name); another installed
distribution adds a command the same way. Command modules import only the standard library at
module level; numpy, the readers, learners and replay are imported inside ``run`` so that
``gait --help`` and ``gait info`` start fast and ``import gaitdata`` never pulls in torch or cvxpy.

Exit status: 0 success, 1 a failed validation (a safety gate), 2 bad input (one line per problem on
stderr, no traceback), 130 interrupted.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from typing import Any

from gaitdata import registry
from gaitdata.util import VERSION

__all__ = ["COMMANDS", "build_parser", "command_names", "main"]

COMMANDS: tuple[str, ...] = (
    "info",
    "inspect",
    "ingest",
    "cycles",
    "tuples",
    "edit",
    "view",
    "fit",
    "bo",
    "simulate",
    "replay",
    "demo",
)
"""The order ``gait --help`` lists the commands in (the order of a user's day); a registered command
not named here follows, by name. Which commands exist is the registry's business."""


def _terminal_columns() -> int:
    """``shutil.get_terminal_size().columns`` (``COLUMNS`` if a positive integer and ``LINES``
    too, else the terminal of ``sys.__stdout__``, else 80) without importing :mod:`shutil`, which
    argparse's formatter imports for it (with bz2 and lzma: ~5 ms of every command, issue 31)."""
    try:
        columns = int(os.environ["COLUMNS"])
    except (KeyError, ValueError):
        columns = 0
    try:
        lines = int(os.environ["LINES"])
    except (KeyError, ValueError):
        lines = 0
    if columns <= 0 or lines <= 0:
        try:
            size = os.get_terminal_size(sys.__stdout__.fileno())  # type: ignore[union-attr]
        except (AttributeError, ValueError, OSError):
            size = os.terminal_size((80, 24))
        if columns <= 0:
            columns = size.columns or 80
    return columns


class _Formatter(argparse.HelpFormatter):
    """argparse's formatter at the width it would choose itself (:func:`_terminal_columns` − 2)."""

    def __init__(self, prog: str, indent_increment: int = 2, max_help_position: int = 24,
                 width: int | None = None) -> None:
        super().__init__(prog, indent_increment, max_help_position,
                         _terminal_columns() - 2 if width is None else width)


class _RawDescription(_Formatter, argparse.RawDescriptionHelpFormatter):
    """:class:`argparse.RawDescriptionHelpFormatter` at the same width as :class:`_Formatter`."""


def command_names() -> list[str]:
    """Every registered command, in :data:`COMMANDS` order, then the others by name."""
    found = registry.names("commands")
    rank = {name: i for i, name in enumerate(COMMANDS)}
    return sorted(found, key=lambda n: (rank.get(n, len(rank)), n))


def _add(sub: Any, name: str) -> None:
    module = registry.load("commands", name)
    p = sub.add_parser(
        name,
        help=module.HELP,
        description=module.DESCRIPTION,
        formatter_class=_RawDescription,
    )
    module.add_arguments(p)
    p.set_defaults(_run=module.run)


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The argument parser with every registered subcommand (``only``: just that one — what
    ``main`` uses to run one command without importing or building the rest)."""
    parser = argparse.ArgumentParser(
        prog="gait",
        formatter_class=_Formatter,
        description=(
            "gaitdata: recorded gait logs of prostheses, orthoses and exoskeletons -> LeRobot v3.0 "
            "datasets -> gait cycles and tuples -> offline policies -> validation by replay."
        ),
        epilog="Run `gait COMMAND --help` for a command's options. Exit status: 0 ok, "
        "1 a safety gate failed, 2 bad input.",
    )
    parser.add_argument("--version", action="version", version=f"gaitdata {VERSION}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in command_names():
        if only is None or name == only:
            _add(sub, name)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``gait`` console script; returns the exit status."""
    from gaitdata.errors import GaitDataError

    argv = list(argv) if argv is not None else sys.argv[1:]
    first = next((a for a in argv if not a.startswith("-")), None)
    known = first is not None and first in registry.names("commands")
    try:
        parser = build_parser(first if known and argv[0] == first else None)
    except GaitDataError as err:  # a command entry that cannot be imported
        for line in err.problems:
            print(f"gait: error: {line}", file=sys.stderr)
        return err.exit_code
    args = parser.parse_args(argv)
    if getattr(args, "_run", None) is None:
        parser.print_help(sys.stderr)
        return 2
    try:
        status: int = args._run(args)
        return status
    except GaitDataError as err:
        for line in err.problems:
            print(f"gait {args.command}: error: {line}", file=sys.stderr)
        return err.exit_code
    except KeyboardInterrupt:
        print(f"gait {args.command}: interrupted; nothing was written", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `gait cycles … | head`: the reader went away; not an error of ours
        import os

        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
