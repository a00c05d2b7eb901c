"""``gait demo``: simulate, ingest, segment, fit and validate — the whole loop in one command."""

from __future__ import annotations

import argparse
from pathlib import Path

HELP = "the whole loop on a simulated knee prosthesis: bag -> dataset -> policy -> validation"
DESCRIPTION = """\
The whole toolkit on an embedded default, in about a minute:

  1 simulate  two exploratory sessions of the knee-prosthesis simulator into a ROS 2 MCAP bag
  2 ingest    the bag into a LeRobot v3.0 dataset with datasets/knee-fsm-sim/mapping.toml
  3 segment   gait cycles
  4 tuples    per-phase (x, u, x') tuples averaged over 7 cycles
  5 fit       quadratic policy iteration per phase (papers/offline-policy-iteration-knee-prosthesis)
  6 validate  closed loop from three initial impedance sets the training never used
  7 report    report.json, report.md and plots (errors, impedance, knee angle before/after)

Everything goes under --out (default ./demo-output/). Exit status 0 when every safety gate
passed, 1 when one failed, 2 for bad input.
"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--out",
        type=Path,
        default=Path("demo-output"),
        metavar="DIR",
        help="output folder (default ./demo-output/)",
    )
    p.add_argument("--seed", type=int, default=0, metavar="S", help="training seed (default 0)")
    p.add_argument(
        "--episodes",
        type=int,
        default=3,
        metavar="N",
        help="validation episodes / initial impedance sets (default 3)",
    )
    p.add_argument(
        "--session-updates",
        type=int,
        default=70,
        metavar="K",
        help="exploratory impedance updates per recorded session (default 70: with 2 sessions "
        "that gives 140 tuples per phase, the paper's N = 140)",
    )


def run(args: argparse.Namespace) -> int:
    from gaitdata.errors import ConfigError

    problems = []
    if args.seed < 0:
        problems.append(f"--seed must be >= 0, got {args.seed}")
    if args.episodes < 1:
        problems.append(f"--episodes must be at least 1, got {args.episodes}")
    if args.session_updates < 2:
        problems.append(f"--session-updates must be at least 2, got {args.session_updates}")
    if problems:
        raise ConfigError(problems)
    from replay.demo import run_demo

    result = run_demo(
        args.out,
        seed=args.seed,
        episodes=args.episodes,
        session_updates=args.session_updates,
        log=lambda s: print(s, flush=True),
    )
    return result.status
