"""``gait simulate knee-fsm``: simulated data-collection sessions written as a real ROS bag."""

from __future__ import annotations

import argparse

HELP = "simulate knee-prosthesis data-collection sessions and write them as a ROS bag"
DESCRIPTION = """\
Walk one simulated prosthesis wearer (replay.sims.KneeFSMBatch: 1-DOF knee, 4-phase FSM impedance
control) through N data-collection sessions driven by an exploratory behaviour policy (impedance
updates within the Table I step bounds, each held for C cycles and applied at a heel strike) and
write ONE ROS bag: /knee/joint_states (JointState, >= 500 Hz), /load_cell (WrenchStamped, 1 kHz),
/impedance (Float64MultiArray, the 12 parameters), /fsm/state (Int32). Sessions follow each other
with a 5 s silence; datasets/knee-fsm-sim/mapping.toml ingests them as one episode each.

  gait simulate knee-fsm --sessions 2 --out sessions.mcap --format mcap
  gait simulate knee-fsm --sessions 1 --out session.bag --format bag --seed 3 --updates 10
  gait ingest sessions.mcap --mapping datasets/knee-fsm-sim/mapping.toml --out data/knee-sim

--format mcap|db3 with an --out ending in .mcap/.db3 writes a bare storage file; another --out
path becomes a ROS 2 bag folder. --format bag writes a ROS 1 bag.
"""

SIMULATORS = ("knee-fsm",)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("simulator", choices=SIMULATORS, help="which simulator (knee-fsm)")
    p.add_argument("--sessions", type=int, default=2, help="number of sessions (default 2)")
    p.add_argument("--out", required=True, help="output bag path (must not exist)")
    p.add_argument(
        "--format",
        dest="fmt",
        choices=("mcap", "db3", "bag"),
        default="mcap",
        help="mcap / db3 (ROS 2) or bag (ROS 1); default mcap",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the sessions (default 0)")
    p.add_argument("--updates", type=int, default=35, help="impedance updates per session (35)")
    p.add_argument(
        "--cycles-per-update",
        type=int,
        default=7,
        help="gait cycles each update is held for (default 7, the paper's averaging)",
    )
    p.add_argument("--subject", type=int, default=0, help="simulated subject id (default 0)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")


def run(args: argparse.Namespace) -> int:
    from gaitdata.commands._common import print_json
    from replay.sims.record import record_sessions

    s = record_sessions(
        args.out,
        sessions=args.sessions,
        fmt=args.fmt,
        seed=args.seed,
        updates=args.updates,
        cycles_per_update=args.cycles_per_update,
        subject=args.subject,
    )
    if args.json:
        print_json(
            {
                "path": str(s.path),
                "format": s.fmt,
                "sessions": s.sessions,
                "updates": s.updates,
                "cycles_per_update": s.cycles_per_update,
                "subject": s.subject,
                "seed": s.seed,
                "messages": s.messages,
                "session_start_ns": s.session_start_ns,
                "session_end_ns": s.session_end_ns,
                "duration_s": s.duration_s,
            }
        )
        return 0
    print(
        f"wrote {s.path} ({s.fmt}): {s.sessions} session(s) of subject {s.subject}, "
        f"{s.updates} update(s) x {s.cycles_per_update} cycles, {s.duration_s:.1f} s"
    )
    for topic, n in s.messages.items():
        print(f"  {topic}: {n} messages")
    return 0
