"""``gait demo [SYSTEM]``: one system's whole loop — simulate, ingest, fit, validate, report."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

HELP = "the whole loop on an embedded default (default: the knee prosthesis; --list for others)"
DESCRIPTION = """\
The whole toolkit on an embedded default. Without SYSTEM, the knee prosthesis, in about a minute:

  1 simulate  four exploratory sessions (simulated people 0-3) into a ROS 2 MCAP bag
  2 ingest    the bag into a LeRobot v3.0 dataset with datasets/knee-fsm-sim/mapping.toml
  3 segment   gait cycles
  4 tuples    per-phase (x, u, x') tuples averaged over 7 cycles
  5 fit       quadratic policy iteration per phase (papers/offline-policy-iteration-knee-prosthesis)
              with Q-hat from an identified model, the duration weighted as the peak, and the
              safe-range projection (--set policy=paper: the paper's own LSTD-Q configuration)
  6 validate  the paper's protocol: 10 + 30 updates from three initial impedance sets the
              training never used, with starting errors like the paper's
  7 report    report.json, report.md and plots (errors, impedance, knee angle before/after)

`gait demo --list` shows every system's demo; `gait demo SYSTEM --quick` is a short run.
System options: --set key=value (the knee's: episodes, sessions, session_updates, updates,
hold_updates, policy = model | paper | duration; e.g. --set policy=paper for the paper's
configuration; the measurements behind each are in datasets/knee-fsm-sim/SWEEP.md).

Everything goes under --out (default ./demo-output/). Exit status 0 when every safety gate
passed, 1 when one failed, 2 for bad input.
"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "system",
        metavar="SYSTEM",
        nargs="?",
        default=None,
        help="which system's demo (default: knee-fsm; see --list)",
    )
    p.add_argument("--list", action="store_true", help="list the demos and exit")
    p.add_argument(
        "--out",
        type=Path,
        default=Path("demo-output"),
        metavar="DIR",
        help="output folder (default ./demo-output/)",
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
    from gaitdata.commands._common import parse_sets
    from gaitdata.errors import ConfigError
    from replay.demos import get_demo, registered_demos

    if args.list:
        for d in registered_demos():
            paper = f"  (papers/{d.paper})" if d.paper else ""
            print(f"{d.name:<12} {d.description}{paper}")
        return 0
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
    status: int = demo.run(
        args.out,
        seed=args.seed,
        quick=args.quick,
        options=options,
        log=lambda s: print(s, flush=True),
    )
    return status
