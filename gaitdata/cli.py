"""The ``gait`` command: a thin typed shell over the functions of gaitdata, learners and replay.

Each subcommand lives in its own module ``gaitdata.commands.<name>`` exposing::

    HELP: str                                  # one line for ``gait --help``
    DESCRIPTION: str                           # the text of ``gait NAME --help``
    def add_arguments(p: argparse.ArgumentParser) -> None
    def run(args: argparse.Namespace) -> int   # exit status

Command modules import only the standard library at module level; numpy, the readers, learners and
replay are imported inside ``run`` so that ``gait --help`` and ``gait info`` start fast and
``import gaitdata`` never pulls in torch or cvxpy.

Exit status: 0 success, 1 a failed validation (a safety gate), 2 bad input (one line per problem on
stderr, no traceback), 130 interrupted.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from gaitdata.util import VERSION

__all__ = ["COMMANDS", "build_parser", "main"]

COMMANDS: tuple[str, ...] = (
    "info",
    "inspect",
    "ingest",
    "cycles",
    "tuples",
    "fit",
    "simulate",
    "replay",
    "demo",
)
"""Subcommands in the order ``gait --help`` lists them (the order of a user's day)."""


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser (every subcommand registered)."""
    parser = argparse.ArgumentParser(
        prog="gait",
        description=(
            "gaitdata: recorded gait logs of prostheses, orthoses and exoskeletons -> LeRobot v3.0 "
            "datasets -> gait cycles and tuples -> offline policies -> validation by replay."
        ),
        epilog="Run `gait COMMAND --help` for a command's options. Exit status: 0 ok, "
        "1 a safety gate failed, 2 bad input.",
    )
    parser.add_argument("--version", action="version", version=f"gaitdata {VERSION}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        module = importlib.import_module(f"gaitdata.commands.{name}")
        p = sub.add_parser(
            name,
            help=module.HELP,
            description=module.DESCRIPTION,
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``gait`` console script; returns the exit status."""
    from gaitdata.errors import GaitDataError

    parser = build_parser()
    args = parser.parse_args(list(argv) if argv is not None else None)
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
