"""``gait simulate knee-fsm|hip-lift``: simulated sessions written as a real ROS bag."""

from __future__ import annotations

import argparse

HELP = "simulate sessions (knee-fsm tuning, hip-lift demonstrations) and write them as a ROS bag"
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

hip-lift (replay.sims.hip_lift, papers/therapist-taught-gmm-gmr-foot-drop.txt): N sessions of
--cycles gait cycles of one patient with foot drop on the left, harnessed to a TDE-impedance
robot; --mode demonstration (a simulated therapist moves the robot; --skill experienced |
inexperienced), unassisted, or imitation (--policy DIR, a GMR artifact). Topics:
/markers/toe_left|right (PointStamped, 100 Hz), /robot/ee_pose (PoseStamped, 200 Hz),
/robot/joint_states (JointState), /force_sensor (WrenchStamped); ingest with
datasets/hip-lift-sim/mapping.toml.

  gait simulate hip-lift --sessions 5 --cycles 10 --out demos.mcap
  gait ingest demos.mcap --mapping datasets/hip-lift-sim/mapping.toml --out data/hip-lift

--format mcap|db3 with an --out ending in .mcap/.db3 writes a bare storage file; another --out
path becomes a ROS 2 bag folder. --format bag writes a ROS 1 bag.
"""

SIMULATORS = ("knee-fsm", "hip-lift")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("simulator", choices=SIMULATORS, help="which simulator (knee-fsm, hip-lift)")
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
    p.add_argument("--cycles", type=int, default=10,
                   help="hip-lift: gait cycles per session (default 10, the paper's)")
    p.add_argument("--mode", choices=("demonstration", "unassisted", "imitation"),
                   default="demonstration", help="hip-lift: who lifts (default demonstration)")
    p.add_argument("--skill", choices=("experienced", "inexperienced"), default="experienced",
                   help="hip-lift: the simulated therapist's skill (inexperienced lifts late)")
    p.add_argument("--policy", default=None, metavar="DIR",
                   help="hip-lift --mode imitation: the policy artifact the robot follows")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")


def _hip_lift(args: argparse.Namespace) -> int:
    from gaitdata.commands._common import print_json
    from gaitdata.errors import ConfigError
    from replay.sims.hip_lift import HipLiftConfig
    from replay.sims.hip_lift.record import record_sessions
    from replay.sims.hip_lift.validate import policy_function

    if args.cycles < 2:
        raise ConfigError(f"--cycles must be at least 2, got {args.cycles}")
    if (args.mode == "imitation") != (args.policy is not None):
        raise ConfigError("--policy DIR is needed with --mode imitation, and only then")
    pol = policy_function(args.policy) if args.policy is not None else None
    cfg = HipLiftConfig(cycles=args.cycles, therapist_skill=args.skill)
    s = record_sessions(args.out, sessions=args.sessions, mode=args.mode, fmt=args.fmt,
                        seed=args.seed, cycles=args.cycles, subject=args.subject, config=cfg,
                        policy=pol)
    if args.json:
        print_json({"path": str(s.path), "format": s.fmt, "mode": s.mode,
                    "sessions": s.sessions, "cycles": s.cycles, "subject": s.subject,
                    "seed": s.seed, "messages": s.messages,
                    "session_start_ns": s.session_start_ns, "duration_s": s.duration_s})
        return 0
    print(f"wrote {s.path} ({s.fmt}): {s.sessions} {s.mode} session(s) of patient {s.subject}, "
          f"{s.cycles} cycles each, {s.duration_s:.1f} s")
    for topic, n in s.messages.items():
        print(f"  {topic}: {n} messages")
    return 0


def run(args: argparse.Namespace) -> int:
    from gaitdata.commands._common import print_json
    from replay.sims.record import record_sessions

    if args.simulator == "hip-lift":
        return _hip_lift(args)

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
