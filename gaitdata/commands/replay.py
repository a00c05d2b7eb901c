"""``gait replay``: validate a policy in closed loop (simulator) or open loop (logged dataset)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from gaitdata.commands._common import print_json

HELP = "validate a policy: closed loop in a simulator with safety gates, or open loop on a dataset"
DESCRIPTION = """\
Validate a policy artifact before it goes onto a device.

Closed loop (default, --sim knee-fsm): every episode starts from its own initial impedance set
(seeded, inside the simulator's safe range) and applies the policy's updates; the run lasts
UPDATES + hold updates (10 + 10 by default). Safety gates: action_bounds (Table I), rate_limit,
safe_range, knee_range_of_motion (-5..80 deg), torque_limit, finite, convergence (every phase's
peak error within +-TOL deg and duration error within +-TOL % of the cycle by update UPDATES and
staying there).

Open loop (--dataset DIR): the policy's action on every logged state against the logged action
(MAE, RMSE, max error, bias per action and per phase).

Exit status: 0 every gate passed, 1 a gate failed (failing gates and their first violations are
printed), 2 bad input.

examples:
  gait replay policies/knee-pi --sim knee-fsm --episodes 20 --seed 0 --report out/replay
  gait replay policies/knee-pi --dataset data/knee-heldout --json
"""

_FIRST_VIOLATIONS = 3


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("policy", metavar="POLICY", nargs="?", default=None,
                   help="policy artifact directory (from `gait fit`); not used by "
                   "--sim force-field, which trains with --optimizer")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument(
        "--sim", default=None, metavar="NAME", help="closed-loop simulator (default: knee-fsm)"
    )
    mode.add_argument(
        "--dataset",
        type=Path,
        default=None,
        metavar="DIR",
        help="open-loop replay on this LeRobot dataset",
    )
    p.add_argument(
        "--episodes",
        type=int,
        default=3,
        metavar="N",
        help="closed loop: episodes (simulated subjects / initial sets; default 3)",
    )
    p.add_argument(
        "--updates",
        type=int,
        default=10,
        metavar="K",
        help="closed loop: convergence deadline in updates (default 10, the paper's)",
    )
    p.add_argument(
        "--hold-updates",
        type=int,
        default=10,
        metavar="H",
        help="closed loop: updates after the deadline the errors must stay in band (default 10)",
    )
    p.add_argument("--seed", type=int, default=0, metavar="S", help="seed (default 0)")
    p.add_argument(
        "--subject",
        type=int,
        default=None,
        metavar="ID",
        help="closed loop: the simulated person for every episode (e.g. the one the training "
        "sessions were recorded on, as in the paper); default: episode i walks subject i",
    )
    p.add_argument(
        "--tolerance-peak-deg",
        type=float,
        default=2.0,
        metavar="DEG",
        help="peak-error band half-width in degrees (default 2)",
    )
    p.add_argument(
        "--tolerance-duration-pct",
        type=float,
        default=2.0,
        metavar="PCT",
        help="duration-error band half-width in percent of the cycle (default 2)",
    )
    p.add_argument(
        "--knee-rom-deg",
        type=float,
        nargs=2,
        default=(-5.0, 80.0),
        metavar=("MIN", "MAX"),
        help="allowed knee angle range (default -5 80)",
    )
    p.add_argument(
        "--torque-limit-nm",
        type=float,
        default=None,
        metavar="NM",
        help="peak torque limit (default: the simulator's device limit)",
    )
    p.add_argument(
        "--mode",
        choices=("auto", "cycle", "frame"),
        default="auto",
        help="open loop: per-cycle (knee per-phase policy) or per-frame (default auto)",
    )
    p.add_argument(
        "--tuples-config",
        type=Path,
        default=None,
        metavar="FILE.toml",
        help="open loop, cycle mode: tuples config (default: the knee recipe's features)",
    )
    p.add_argument(
        "--report",
        type=Path,
        default=None,
        metavar="DIR",
        help="write report.json, report.md and PNG plots into DIR",
    )
    p.add_argument("--json", action="store_true", help="print the report as JSON on stdout")
    ff = p.add_argument_group("force-field (--sim force-field)")
    ff.add_argument("--optimizer", default="bo,greedy", metavar="NAMES",
                    help="comma-separated optimiser groups: bo, greedy, random (default "
                    "bo,greedy); each trains its own twin of the simulated population")
    ff.add_argument("--subjects", type=int, default=20, metavar="N",
                    help="simulated subjects per group (default 20)")
    ff.add_argument("--sim-config", type=Path, default=None, metavar="FILE.toml",
                    help="simulator and protocol settings")
    ff.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="one simulator or protocol setting (repeatable)")


def _settings(args: argparse.Namespace) -> dict[str, object]:
    import tomllib

    from gaitdata.errors import ConfigError

    values: dict[str, object] = {}
    if args.sim_config is not None:
        try:
            with open(args.sim_config, "rb") as fh:
                values.update(tomllib.load(fh))
        except OSError as err:
            raise ConfigError(f"{args.sim_config}: cannot read ({err.strerror})") from err
        except tomllib.TOMLDecodeError as err:
            raise ConfigError(f"{args.sim_config}: not valid TOML ({err})") from err
    for item in args.set:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ConfigError(f"--set {item!r}: expected KEY=VALUE")
        values[key.strip()] = value.strip()
    return values


def _force_field(args: argparse.Namespace) -> int:
    from gaitdata.errors import ConfigError
    from replay.sims.force_field_sim import ForceFieldSimulator

    names = [n.strip() for n in args.optimizer.split(",") if n.strip()]
    unknown = [n for n in names if n not in ("bo", "greedy", "random")]
    if unknown or not names or len(set(names)) != len(names):
        raise ConfigError(
            f"--optimizer {args.optimizer!r}: expected distinct names among bo, greedy, random"
        )
    if args.policy is not None:
        raise ConfigError("--sim force-field trains with --optimizer; it takes no POLICY")
    sim = ForceFieldSimulator(_settings(args))
    from tqdm import tqdm

    total = sim.protocol.n_training
    with tqdm(total=total, desc="training trials", unit="trial", disable=args.json,
              file=sys.stderr) as bar:
        def step(_k: int) -> None:
            bar.update(1)

        groups = sim.train(names, args.subjects, args.seed, progress=step)
    doc = sim.report_doc(groups, n_subjects=args.subjects, seed=args.seed)
    paths = (sim.write_report(groups, args.report, n_subjects=args.subjects, seed=args.seed)
             if args.report is not None else {})
    if args.json:
        if paths:
            doc["files"] = {k: str(v) for k, v in paths.items()}
        print_json(doc)
    else:
        from replay.sims.force_field_report import markdown

        for line in markdown(doc["summary"]):
            print(line)
        for g in doc["gates"]:
            print(f"gate {g['name']}: {'passed' if g['passed'] else 'FAILED'}")
        if paths:
            print("report: " + ", ".join(str(p) for p in paths.values()))
    for g in doc["gates"]:
        for prob in g["problems"]:
            print(f"gait replay:   {g['name']}: {prob}", file=sys.stderr)
    return 0 if doc["passed"] else 1


def run(args: argparse.Namespace) -> int:
    from gaitdata.errors import ConfigError

    if args.sim == "force-field":
        return _force_field(args)
    problems = []
    if args.tolerance_peak_deg <= 0:
        problems.append(f"--tolerance-peak-deg must be positive, got {args.tolerance_peak_deg:g}")
    if args.tolerance_duration_pct <= 0:
        problems.append(
            f"--tolerance-duration-pct must be positive, got {args.tolerance_duration_pct:g}"
        )
    if args.episodes < 1:
        problems.append(f"--episodes must be at least 1, got {args.episodes}")
    if args.subject is not None and args.subject < 0:
        problems.append(f"--subject must be a non-negative subject id, got {args.subject}")
    if args.updates < 1:
        problems.append(f"--updates must be at least 1, got {args.updates}")
    if args.hold_updates < 0:
        problems.append(f"--hold-updates must be at least 0, got {args.hold_updates}")
    if args.policy is None:
        problems.append("POLICY is required (a policy artifact directory from `gait fit`)")
    elif not Path(args.policy).exists():
        problems.append(
            f"{args.policy}: policy artifact not found; pass the directory `gait fit` wrote"
        )
    if args.dataset is not None and not args.dataset.is_dir():
        problems.append(f"{args.dataset}: dataset folder not found (--dataset)")
    if problems:
        raise ConfigError(problems)

    from replay.gates import GateConfig
    from replay.open_loop import OpenLoopReport, open_loop
    from replay.report import write_report
    from replay.validate import ValidationReport, validate

    report: OpenLoopReport | ValidationReport
    if args.dataset is not None:
        report = open_loop(
            args.policy, args.dataset, mode=args.mode, tuples_config=args.tuples_config
        )
    else:
        gates = GateConfig(
            tolerance_peak_deg=args.tolerance_peak_deg,
            tolerance_duration_pct=args.tolerance_duration_pct,
            converge_within=args.updates,
            hold_updates=args.hold_updates,
            knee_rom_deg=(float(args.knee_rom_deg[0]), float(args.knee_rom_deg[1])),
            torque_limit_nm=args.torque_limit_nm,
        )
        report = validate(
            args.policy,
            args.sim or "knee-fsm",
            episodes=args.episodes,
            updates=args.updates,
            seed=args.seed,
            gates=gates,
            subjects=None if args.subject is None else [args.subject] * args.episodes,
        )
    paths = write_report(report, args.report) if args.report is not None else {}
    out = sys.stderr if args.json else sys.stdout
    if args.json:
        d = report.to_dict()
        if paths:
            d["files"] = {k: str(v) for k, v in paths.items()}
        print_json(d)
    else:
        for line in report.summary_lines():
            print(line, file=out)
    for g in report.failed_gates:
        print(
            f"gait replay: gate {g.name} failed ({len(g.violations)} violations)", file=sys.stderr
        )
        for v in g.violations[:_FIRST_VIOLATIONS]:
            print(f"gait replay:   {g.name}: {v.message}", file=sys.stderr)
    if paths:
        print("report: " + ", ".join(str(p) for p in paths.values()), file=out)
    return 0 if report.passed else 1
