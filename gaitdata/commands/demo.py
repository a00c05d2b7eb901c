"""``gait demo``: simulate, ingest, segment, fit and validate — the whole loop in one command."""

from __future__ import annotations

import argparse
from pathlib import Path

HELP = "the whole loop on a simulated knee prosthesis (default) or another system's demo"
DESCRIPTION = """\
gait demo [SYSTEM]: SYSTEM is "knee" (the default) or "il-vs-rl".

The knee demo runs the whole toolkit on an embedded default, in about a minute:

  1 simulate  two exploratory sessions of the knee-prosthesis simulator into a ROS 2 MCAP bag
  2 ingest    the bag into a LeRobot v3.0 dataset with datasets/knee-fsm-sim/mapping.toml
  3 segment   gait cycles
  4 tuples    per-phase (x, u, x') tuples averaged over 7 cycles
  5 fit       quadratic policy iteration per phase (papers/offline-policy-iteration-knee-prosthesis)
  6 validate  closed loop from three initial impedance sets the training never used
  7 report    report.json, report.md and plots (errors, impedance, knee angle before/after)

Everything goes under --out (default ./demo-output/). Exit status 0 when every safety gate
passed, 1 when one failed, 2 for bad input.

gait demo il-vs-rl [--quick] (papers/il-vs-rl-transtibial-prosthesis-mujoco.txt): expert
demonstrations of the MuJoCo walker as LeRobot datasets, behaviour cloning and PPO for the
prosthetic right ankle for each observation set (full/reduced/minimal) and limb condition
(original/prosthesis), closed-loop evaluation against the expert; writes comparison.json, run.json
and fig6_mae.png, fig7_steps.png, fig8_cycles.png. --quick: test-suite size (a few thousand PPO
steps, 600-step roll-outs); the full run takes tens of minutes (README).
"""

SYSTEMS = ("knee", "il-vs-rl")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("system", nargs="?", default="knee", metavar="SYSTEM",
                   help="which demo: knee (default) or il-vs-rl")
    p.add_argument("--quick", action="store_true",
                   help="il-vs-rl: test-suite size instead of the full comparison")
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

    if args.system not in SYSTEMS:
        raise ConfigError(f"gait demo: unknown system {args.system!r}; expected one of "
                          f"{', '.join(SYSTEMS)}")
    if args.system == "il-vs-rl":
        return _il_vs_rl(args)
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


def _il_vs_rl(args: argparse.Namespace) -> int:
    from gaitdata.errors import ConfigError

    if args.seed < 0:
        raise ConfigError(f"--seed must be >= 0, got {args.seed}")
    from replay.sims.transtibial.comparison import ComparisonConfig, run_il_vs_rl

    cfg = ComparisonConfig.quick_config(args.seed) if args.quick else ComparisonConfig(
        seed=args.seed)
    run_il_vs_rl(args.out, cfg, log=lambda s: print(s, flush=True))
    return 0
