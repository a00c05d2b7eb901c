"""``gait demo [NAME]``: one system's whole loop — simulate, ingest, fit, validate, report."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

HELP = "one system's whole loop on an embedded default (--list shows the demos)"
DESCRIPTION = """\
One system's whole toolkit loop on an embedded default: simulate sessions, ingest them, fit a
policy, validate it and write a report (each system's demo says which stages it runs).

  gait demo                     the default demo (marked in --list), in about a minute
  gait demo NAME [--quick]      one system's demo; --quick is a short run
  gait demo --list [--json]     every demo of every installed distribution

System options: --set key=value (each demo refuses the keys it does not know; e.g. the knee's
episodes, sessions, session_updates, updates, hold_updates, policy = model | paper | duration).

Everything goes under --out (default ./demo-output/NAME/, one folder per demo, so two demos never
mix their policies and reports). Exit status 0 when every safety gate passed, 1 when one failed,
2 for bad input.
"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "system",
        metavar="SYSTEM",
        nargs="?",
        default=None,
        help="which system's demo (default: the declared default; see --list)",
    )
    p.add_argument("--list", action="store_true", help="list the demos and exit")
    p.add_argument("--json", action="store_true", help="with --list: print the list as JSON")
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help="output folder (default ./demo-output/NAME/)",
    )
    p.add_argument("--seed", type=int, default=0, metavar="S", help="training seed (default 0)")
    p.add_argument("--quick", action="store_true", help="a short run (for tests and a first look)")
    p.add_argument(
        "--episodes",
        type=int,
        default=None,
        metavar="N",
        help="validation episodes (default: the system's; the knee's 3)",
    )
    p.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=None,
        metavar="KEY=VALUE",
        help="a system option (repeatable)",
    )


def run(args: argparse.Namespace) -> int:
    from gaitdata.commands.common import parse_sets, print_json
    from gaitdata.errors import ConfigError
    from replay.demos import default_name, get_demo, registered_demos

    if args.list:
        return _list(registered_demos(), default_name, args.json, print_json)
    problems = []
    if args.seed < 0:
        problems.append(f"--seed must be >= 0, got {args.seed}")
    if args.episodes is not None and args.episodes < 1:
        problems.append(f"--episodes must be at least 1, got {args.episodes}")
    if problems:
        raise ConfigError(problems)
    demo = get_demo(args.system)
    options: dict[str, Any] = parse_sets(args.sets)
    if args.episodes is not None:
        options["episodes"] = args.episodes
    out = args.out if args.out is not None else Path("demo-output") / demo.name
    status: int = demo.run(
        out,
        seed=args.seed,
        quick=args.quick,
        options=options,
        log=lambda s: print(s, flush=True),
    )
    return status


def _list(demos: list[Any], default_name: Any, as_json: bool, print_json: Any) -> int:
    from gaitdata.errors import ConfigError

    try:
        default: str | None = default_name()
    except ConfigError:
        default = None
    rows = [dict(d.to_dict(), default=d.name == default) for d in demos]
    if as_json:
        print_json({"demos": rows})
        return 0
    from gaitdata.commands.common import print_entries

    print_entries(rows)
    return 0
