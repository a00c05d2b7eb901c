"""``gait simulate NAME``: simulated data-collection sessions written as a real recording."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

HELP = "simulate data-collection sessions of a registered simulator and write them as a ROS bag"
DESCRIPTION = """\
Walk a simulated subject through N data-collection sessions and write ONE recording. Simulators
that record are marked in `gait replay --list-sims`; each system's recorder
(replay/systems/<name>/record.py) runs its own data-collection protocol and documents the topics
it writes, and the system's recipe in datasets/ ingests them (sessions follow each other with a
silence, so each becomes one episode). For example, with the knee prosthesis:

  gait simulate knee-fsm --sessions 2 --out sessions.mcap --format mcap
  gait simulate knee-fsm --sessions 1 --out session.bag --format bag --seed 3 --updates 10
  gait simulate knee-fsm --sessions 4 --subjects 0,1,2,3 --updates 70 --out four.mcap
  gait ingest sessions.mcap --mapping datasets/knee-fsm-sim/mapping.toml --out data/knee-sim

--format mcap|db3 with an --out ending in .mcap/.db3 writes a bare storage file; another --out
path becomes a ROS 2 bag folder. --format bag writes a ROS 1 bag. --set key=value sets a simulator
option (as for `gait replay`).
"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("simulator", metavar="NAME", help="which simulator (e.g. knee-fsm)")
    p.add_argument("--sessions", type=int, default=2, help="number of sessions (default 2)")
    p.add_argument("--out", required=True, type=Path, help="output path (must not exist)")
    p.add_argument(
        "--format",
        dest="fmt",
        choices=("mcap", "db3", "bag"),
        default="mcap",
        help="mcap / db3 (ROS 2) or bag (ROS 1); default mcap",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the sessions (default 0)")
    p.add_argument(
        "--updates", type=int, default=None,
        help="updates per session (default: the simulator's own)",
    )
    p.add_argument(
        "--cycles-per-update",
        type=int,
        default=None,
        help="gait cycles each update is held for (default: the simulator's own)",
    )
    p.add_argument("--subject", type=int, default=0, help="simulated subject id (default 0)")
    p.add_argument(
        "--subjects",
        default=None,
        metavar="ID,ID,...",
        help="one simulated subject id per session (training data from several people); "
        "overrides --subject",
    )
    p.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=None,
        metavar="KEY=VALUE",
        help="a simulator option (repeatable)",
    )
    p.add_argument("--json", action="store_true", help="print the summary as JSON")


def run(args: argparse.Namespace) -> int:
    from gaitdata.commands.common import parse_sets, print_json
    from gaitdata.errors import ConfigError
    from replay.simulators import make

    sim = make(args.simulator, parse_sets(args.sets))
    options: dict[str, Any] = {
        "sessions": args.sessions,
        "fmt": args.fmt,
        "seed": args.seed,
        "subject": args.subject,
    }
    if args.subjects is not None:
        try:
            options["subjects"] = [int(v) for v in str(args.subjects).split(",") if v.strip()]
        except ValueError:
            raise ConfigError(
                f"--subjects {args.subjects!r}: expected comma-separated integer ids, e.g. 0,1,2"
            ) from None
    if args.updates is not None:
        options["updates"] = args.updates
    if args.cycles_per_update is not None:
        options["cycles_per_update"] = args.cycles_per_update
    s = sim.record(args.out, **options)
    if args.json:
        print_json(s.to_dict())
    else:
        for line in s.lines():
            print(line)
    return 0
