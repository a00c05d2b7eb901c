"""``gait replay``: validate a policy in closed loop (simulator) or open loop (logged dataset)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from gaitdata.commands.common import merge, parse_sets, print_entries, print_json, read_toml

HELP = "validate a policy: closed loop in a simulator with safety gates, or open loop on a dataset"
DESCRIPTION = """\
Validate a policy artifact before it goes onto a device.

Closed loop (--sim NAME, default: the declared default; `gait replay --list-sims` lists them): every
episode starts from its own initial setting (seeded, drawn from --spread of the simulator's safe
range around its nominal setting) and applies the policy's updates; the run lasts UPDATES + hold
updates (the problem's deadline, 10 + 10 for the knee). Safety gates come from the simulator's
problem spec — action_bounds, rate_limit, safe_range, its signal ranges (the knee's
knee_range_of_motion), finite, convergence into the tolerance band by UPDATES and staying there —
plus the simulator's own (the knee's torque_limit).

Simulator options and gate limits: --sim-config FILE.toml and repeatable --set key=value (a value
is read as TOML). Top-level keys are the simulator's options (see --list-sims --json); the
[gates] table overrides limits, in display units:
  --set cycles_per_update=7                         a knee-fsm option
  --set gates.tolerance.peak_error_rad=3            band half-width (°) of every phase's peak error
  --set gates.tolerance.SWF.duration_error=3        one dimension (%)
  --set gates.knee_range_of_motion.high=85          a signal range's limit (°)
  --set gates.torque_limit.limit_nm=90              a simulator gate's parameter

Open loop (--dataset DIR): the policy's action on every logged state against the logged action
(MAE, RMSE, max error, bias per action and per phase).

Closed loop on a dask cluster (--cluster local:N | tcp://HOST:PORT; pip install
'gaitdata[cluster]'): the episodes run in chunks on the workers (every repeat of a --subject in
one chunk) and the report is the local run's, episode for episode, bit for bit. A policy artifact
is loaded by each worker from the same path (a shared file system for remote workers).

Exit status: 0 every gate passed, 1 a gate failed (failing gates and their first violations are
printed), 2 bad input. --json prints the report (every episode with its own `passed`).

Ask/tell training (--sim NAME without POLICY, for a simulator with a training protocol, e.g.
force-field): the paper's protocol per simulated subject
(transparent trials before, 6 + 15 optimised trials, transparent trials after) for every
--optimizer group (bo, greedy, random) over --subjects simulated subjects; the report has J, EG, TE
per trial and group, the pre/post change of TE and EG beside the paper's, the recommended λ
against each subject's true optimum (regret) and the GP posterior plots. Options by --set, e.g.
--set incumbent=posterior_mean, --set beta_j_per_m=200, --set transparent_trials=5.

Statistics (closed loop): every report carries the pass rate per gate and overall with a
--confidence interval (Clopper–Pearson; --interval wilson), seeded bootstrap intervals of every
per-episode metric and the requirement trace (each gate's limit, its source, the worst value, the
margin and the episode). Two claims (docs/validation.md):
  --target-rate P     episodes in batches (--batch) until Wald's SPRT of P against
                      P + --indifference decides pass / fail, or --max-episodes are used
                      (undecided); exit 0 only for pass; error levels 1 − --confidence both ways
  --compare BASE CAND both policies on the same people, seeds and initial settings: paired
                      differences per gate and metric with intervals, McNemar / Wilcoxon tests,
                      non-inferiority at --margin; exit 0 when the candidate is not worse

examples:
  gait replay --list-sims
  gait replay --sim force-field --optimizer bo,greedy --subjects 20 --report out/ff
  gait replay policies/knee-pi --sim knee-fsm --episodes 20 --spread 1.0 --report out/replay
  gait replay policies/knee-pi --dataset data/knee-heldout --json
  gait replay policies/knee-pi --sim knee-fsm --episodes 400 --spread 1.0 --cluster local:2
  gait replay policies/knee-pi --target-rate 0.8 --max-episodes 200
  gait replay --compare policies/knee-paper policies/knee-pi --episodes 30 --margin 0.05
"""

_FIRST_VIOLATIONS = 3


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "policy", metavar="POLICY", nargs="?", help="policy artifact directory (from `gait fit`)"
    )
    p.add_argument(
        "--list-sims",
        action="store_true",
        help="list the registered simulators (name, description, paper) and exit",
    )
    mode = p.add_mutually_exclusive_group()
    mode.add_argument(
        "--sim",
        default=None,
        metavar="NAME",
        help="closed-loop simulator (default: the declared default simulator, see --list-sims)",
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
        help="closed loop: episodes (simulated subjects / initial settings; default 3)",
    )
    p.add_argument(
        "--updates",
        type=int,
        default=None,
        metavar="K",
        help="closed loop: convergence deadline in updates (default: the problem's, "
        "10 for the knee as in the paper)",
    )
    p.add_argument(
        "--hold-updates",
        type=int,
        default=None,
        metavar="H",
        help="closed loop: updates after the deadline the state must stay in band "
        "(default: the problem's, 10 for the knee)",
    )
    p.add_argument(
        "--spread",
        type=float,
        default=0.5,
        metavar="F",
        help="closed loop: fraction of the safe range the initial settings are drawn "
        "from, in (0, 1] (1.0 = the whole safe range; default 0.5)",
    )
    p.add_argument("--seed", type=int, default=0, metavar="S", help="seed (default 0)")
    p.add_argument(
        "--subject",
        default=None,
        metavar="ID|FIRST-LAST",
        help="closed loop: the simulated person for every episode (e.g. the one the "
        "training sessions were recorded on, as in the paper), or a range of people, episode "
        "i walking FIRST + i (e.g. 100-129 with --episodes 30: people no training session "
        "walked); default: episode i walks subject i",
    )
    p.add_argument(
        "--sim-config",
        type=Path,
        default=None,
        metavar="FILE.toml",
        help="closed loop: simulator options and [gates] overrides",
    )
    p.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=None,
        metavar="KEY=VALUE",
        help="closed loop: one simulator option or gates.* override (repeatable; "
        "wins over --sim-config)",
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
    p.add_argument(
        "--cluster",
        metavar="SPEC",
        default=None,
        help="closed loop: run the episodes on a dask cluster: local:N (a LocalCluster of N "
        "workers) or tcp://HOST:PORT (a running scheduler)",
    )
    p.add_argument("--json", action="store_true", help="print the report as JSON on stdout")
    ff = p.add_argument_group(
        "ask/tell training (--sim NAME without POLICY, a simulator with a training protocol)"
    )
    ff.add_argument(
        "--optimizer",
        default=None,
        metavar="NAMES",
        help="optimiser group(s), comma-separated: bo, greedy, random (default bo,greedy); "
        "every group trains its own twin of the simulated population",
    )
    ff.add_argument(
        "--subjects", type=int, default=20, metavar="N",
        help="simulated subjects per group (default 20)",
    )
    _add_validation_arguments(p)


def _list_sims(as_json: bool) -> int:
    from replay.simulators import default_name, make, registered

    rows = []
    default = default_name()
    for info in registered():
        row = info.to_dict()
        row["default"] = info.name == default
        row["options"] = make(info.name).describe().get("options", {})
        row["gates"] = _gate_names(info.name)
        rows.append(row)
    if as_json:
        print_json({"simulators": rows})
        return 0
    print_entries(rows, lambda r, width: (
        f"{'':<{width}}  state {len(r['state'])}, action {len(r['action'])}; gates: "
        f"{', '.join(r['gates'])}"
    ))
    return 0


def _gate_names(name: str) -> list[str]:
    from replay.gates import gate_names
    from replay.simulators import make

    sim = make(name)
    return gate_names(sim.spec, sim.gates({}))


def gate_config(spec: Any, table: dict[str, Any], where: str = "[gates]") -> Any:
    """A :class:`~replay.gates.GateConfig` from a ``gates`` table (see the command's help)."""
    from gaitdata.errors import ConfigError
    from replay.gates import GateConfig

    table = dict(table)
    tolerance = table.pop("tolerance", {})
    if not isinstance(tolerance, dict):
        raise ConfigError(f"{where}: tolerance must be a table of state name = value")
    flat: dict[str, Any] = {}
    for k, v in tolerance.items():  # gates.tolerance.SWF.duration_error nests one level deeper
        if isinstance(v, dict):
            flat.update({f"{k}.{kk}": vv for kk, vv in v.items()})
        else:
            flat[k] = v
    ranges = {r.gate for r in spec.signal_ranges}
    limits: dict[str, tuple[Any, Any]] = {}
    sim: dict[str, dict[str, Any]] = {}
    problems = []
    for name, sub in table.items():
        if not isinstance(sub, dict):
            problems.append(f"{where}: {name} must be a table (e.g. gates.{name}.high = 85)")
        elif name in ranges:
            bad = sorted(set(sub) - {"low", "high"})
            if bad:
                problems.append(f"{where}: {name} takes low and high, not {', '.join(bad)}")
            limits[name] = (sub.get("low"), sub.get("high"))
        else:
            sim[name] = dict(sub)
    if problems:
        raise ConfigError(problems)
    return GateConfig(tolerance=flat, signal_limits=limits, sim=sim)


def _check(args: argparse.Namespace) -> None:
    from gaitdata.errors import ConfigError

    problems = []
    if args.policy is None:
        problems.append(
            "POLICY is missing: pass the policy artifact directory `gait fit` wrote "
            "(or --list-sims)"
        )
    elif not Path(args.policy).exists():
        problems.append(
            f"{args.policy}: policy artifact not found; pass the directory `gait fit` wrote"
        )
    if args.episodes < 1:
        problems.append(f"--episodes must be at least 1, got {args.episodes}")
    if args.cluster is not None and args.dataset is not None:
        problems.append("--cluster runs closed-loop episodes; it does not go with --dataset")
    if args.cluster is not None:
        from gaitdata.cluster import parse_cluster

        try:
            parse_cluster(args.cluster)
        except ConfigError as err:
            problems.extend(err.problems)
    if args.subject is not None:
        args.subject, problem = _subject_arg(str(args.subject))
        if problem:
            problems.append(problem)
        elif isinstance(args.subject, tuple) and (
            args.subject[1] - args.subject[0] + 1 != args.episodes
        ):
            first, last = args.subject
            problems.append(
                f"--subject {first}-{last} names {last - first + 1} people but --episodes is "
                f"{args.episodes}; give --episodes {last - first + 1} (one episode per person)"
            )
    if args.updates is not None and args.updates < 1:
        problems.append(f"--updates must be at least 1, got {args.updates}")
    if args.hold_updates is not None and args.hold_updates < 0:
        problems.append(f"--hold-updates must be at least 0, got {args.hold_updates}")
    if not 0 < args.spread <= 1:
        problems.append(f"--spread must be in (0, 1], got {args.spread:g}")
    if args.dataset is not None and not args.dataset.is_dir():
        problems.append(f"{args.dataset}: dataset folder not found (--dataset)")
    if args.dataset is not None and (args.sets or args.sim_config):
        problems.append(
            "--set and --sim-config configure a simulator; they do not go with --dataset"
        )
    if problems:
        raise ConfigError(problems)


def _ask_tell(args: argparse.Namespace) -> int:
    """A simulator with a training protocol (a ``train`` method: ``gait replay --sim NAME``
    without a policy) run with ask/tell optimisers."""
    from gaitdata import registry
    from gaitdata.errors import ConfigError
    from replay.simulators import make

    known = registry.names("optimizers")
    names = [n.strip() for n in (args.optimizer or "bo,greedy").split(",") if n.strip()]
    bad = [n for n in names if n not in known]
    problems = []
    if bad or not names or len(set(names)) != len(names):
        problems.append(
            f"--optimizer {args.optimizer!r}: expected distinct names among {', '.join(known)}"
        )
    if args.subjects < 1:
        problems.append(f"--subjects must be at least 1, got {args.subjects}")
    if problems:
        raise ConfigError(problems)
    cfg: dict[str, Any] = {}
    if args.sim_config is not None:
        cfg = read_toml(args.sim_config, "simulator config")
    cfg = merge(cfg, parse_sets(args.sets))
    sim: Any = make(args.sim, cfg)
    from tqdm import tqdm

    with tqdm(total=sim.protocol.n_training, desc="training trials", unit="trial",
              disable=args.json, file=sys.stderr) as bar:

        def step(_k: int) -> None:
            bar.update(1)

        groups = sim.train(names, args.subjects, args.seed, progress=step)
    doc = sim.report_doc(groups, n_subjects=args.subjects, seed=args.seed)
    paths = (
        sim.write_report(groups, args.report, n_subjects=args.subjects, seed=args.seed)
        if args.report is not None
        else {}
    )
    if args.json:
        if paths:
            doc["files"] = {k: str(v) for k, v in paths.items()}
        print_json(doc)
    else:
        from gaitdata import registry

        markdown = registry.hook(sim.spec.name, "summary_markdown")
        for line in markdown(doc["summary"]) if markdown is not None else []:
            print(line)
        for g in doc["gates"]:
            print(f"gate {g['name']}: {'passed' if g['passed'] else 'FAILED'}")
        if paths:
            print("report: " + ", ".join(str(p) for p in paths.values()))
    for g in doc["gates"]:
        if not g["passed"]:
            print(f"gait replay: gate {g['name']} failed ({g['n_violations']} violations)",
                  file=sys.stderr)
            for v in g["violations"][:_FIRST_VIOLATIONS]:
                print(f"gait replay:   {g['name']}: {v['message']}", file=sys.stderr)
    return 0 if doc["passed"] else 1


def run(args: argparse.Namespace) -> int:
    if args.list_sims:
        return _list_sims(args.json)
    if args.policy is None and args.sim is not None and _has_protocol(args.sim):
        return _ask_tell(args)
    if args.optimizer is not None:
        from gaitdata.errors import ConfigError

        raise ConfigError(
            "--optimizer goes with --sim NAME of a simulator with a training protocol and no "
            "POLICY (the ask/tell protocol)"
        )
    if args.compare is not None or args.target_rate is not None:
        return _claim(args)
    _check(args)
    from replay.logged import OpenLoopReport, open_loop
    from replay.report import write_report
    from replay.simulated import ValidationReport, validate

    report: OpenLoopReport | ValidationReport
    if args.dataset is not None:
        report = open_loop(
            args.policy, args.dataset, mode=args.mode, tuples_config=args.tuples_config
        )
    else:
        name, gates, cfg = _closed_loop_setup(args)
        report = validate(
            args.policy,
            name,
            episodes=args.episodes,
            updates=args.updates,
            hold_updates=args.hold_updates,
            seed=args.seed,
            gates=gates,
            spread=args.spread,
            sim_config=cfg,
            subjects=_subjects(args.subject, args.episodes),
            cluster=args.cluster,
            progress=args.cluster is not None and not args.json,
        )
    if isinstance(report, ValidationReport):
        report.confidence, report.interval_method = args.confidence, args.interval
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


def _has_protocol(name: str) -> bool:
    """Whether simulator ``name`` runs a training protocol of its own (a ``train`` method)."""
    from replay.simulators import get

    return callable(getattr(get(name).factory, "train", None))


def _subject_arg(text: str) -> tuple[int | tuple[int, int] | None, str | None]:
    """``--subject ID`` or ``FIRST-LAST`` (inclusive, non-negative ids): (value, problem)."""
    first, sep, last = text.partition("-")
    try:
        ids = (int(first), int(last)) if sep and first else (int(text), int(text))
    except ValueError:
        return None, (
            f"--subject must be a subject id or a range FIRST-LAST of ids (e.g. 0 or 100-129), "
            f"got {text!r}"
        )
    if ids[0] < 0 or ids[1] < ids[0]:
        return None, f"--subject must be non-negative ids with FIRST <= LAST, got {text!r}"
    return (ids if sep and first else ids[0]), None


def _subjects(subject: int | tuple[int, int] | None, episodes: int) -> list[int] | None:
    """The per-episode subject ids of ``--subject`` (None: the simulator's default)."""
    if subject is None:
        return None
    if isinstance(subject, tuple):
        return list(range(subject[0], subject[1] + 1))
    return [subject] * episodes


# ------------------------------------------------------------------------ statistics and claims


def _add_validation_arguments(p: argparse.ArgumentParser) -> None:
    """Interval options and the two claims (``--target-rate``, ``--compare``)."""
    g = p.add_argument_group("statistics and claims (closed loop; docs/validation.md)")
    g.add_argument(
        "--confidence", type=float, default=0.95, metavar="C",
        help="level of every interval; with --target-rate the SPRT's error levels are 1 − C "
        "(default 0.95)",
    )
    g.add_argument(
        "--interval", choices=("clopper-pearson", "wilson"), default="clopper-pearson",
        help="pass-rate interval (default clopper-pearson, exact)",
    )
    g.add_argument(
        "--target-rate", type=float, default=None, metavar="P",
        help="sequential claim: run batches of episodes until the pass rate is decided against P",
    )
    g.add_argument(
        "--indifference", type=float, default=0.1, metavar="D",
        help="with --target-rate: the SPRT tests P against P + D (default 0.1)",
    )
    g.add_argument(
        "--max-episodes", type=int, default=200, metavar="N",
        help="with --target-rate: episode budget, then `undecided` (default 200)",
    )
    g.add_argument(
        "--batch", type=int, default=10, metavar="B",
        help="with --target-rate: episodes per batch, one look per batch (default 10)",
    )
    g.add_argument(
        "--compare", nargs=2, default=None, metavar=("BASELINE", "CANDIDATE"),
        help="paired comparison of two policy artifacts on the same episodes (--episodes of them)",
    )
    g.add_argument(
        "--margin", type=float, default=0.05, metavar="M",
        help="with --compare: non-inferiority margin on the overall pass rate (default 0.05)",
    )


def _claim_problems(args: argparse.Namespace) -> list[str]:
    problems = []
    if args.compare is not None and args.target_rate is not None:
        problems.append("--compare and --target-rate are two claims; give one")
    if args.compare is not None and args.policy is not None:
        problems.append(
            f"--compare takes both policies (BASELINE CANDIDATE); drop POLICY {args.policy}"
        )
    if args.dataset is not None:
        problems.append("--compare and --target-rate run closed loop; they do not go with "
                        "--dataset")
    if not 0 < args.confidence < 1:
        problems.append(f"--confidence must be in (0, 1), got {args.confidence:g}")
    if args.compare is not None:
        for path in args.compare:
            if not Path(path).exists():
                problems.append(f"{path}: policy artifact not found (--compare)")
        if not args.margin >= 0:
            problems.append(f"--margin must be >= 0, got {args.margin:g}")
    else:
        if not 0 < args.target_rate < 1:
            problems.append(f"--target-rate must be in (0, 1), got {args.target_rate:g}")
        elif not (args.indifference > 0 and args.target_rate + args.indifference < 1):
            problems.append(
                f"--indifference must be > 0 with --target-rate + --indifference < 1, got "
                f"{args.indifference:g}"
            )
        if args.max_episodes < 1 or args.batch < 1:
            problems.append("--max-episodes and --batch must be at least 1")
        if args.confidence <= 0.5:
            problems.append("--confidence must be above 0.5 with --target-rate (errors 1 − C)")
        if args.subject is not None and "-" in str(args.subject):
            problems.append(
                "--target-rate walks new people batch by batch; --subject takes one id here"
            )
    return problems


def _closed_loop_setup(args: argparse.Namespace) -> tuple[str, Any, dict[str, Any]]:
    """(simulator name, GateConfig, simulator options) from --sim, --sim-config, --set."""
    from replay.simulators import default_name, get

    name = args.sim or default_name()
    info = get(name)
    cfg: dict[str, Any] = {}
    if args.sim_config is not None:
        cfg = read_toml(args.sim_config, "simulator config")
    cfg = merge(cfg, parse_sets(args.sets))
    gates_table = cfg.pop("gates", {})
    gates = gate_config(info.spec, gates_table if isinstance(gates_table, dict) else {})
    return name, gates, cfg


def _claim(args: argparse.Namespace) -> int:
    """``--target-rate`` or ``--compare``: run, print, write the report; exit 0 / 1."""
    from gaitdata.errors import ConfigError

    problems = _claim_problems(args)
    if not problems:
        saved = args.policy
        args.policy = args.compare[0] if args.compare is not None else args.policy
        try:
            _check(args)
        except ConfigError as err:
            problems += err.problems
        args.policy = saved if args.compare is not None else args.policy
    if problems:
        raise ConfigError(problems)
    doc = _compare(args) if args.compare is not None else _sequential(args)
    ok = bool(doc["not_worse"]) if args.compare is not None else doc["decision"] == "pass"
    paths = _write_claim(doc, args.report) if args.report is not None else {}
    if args.json:
        if paths:
            doc["files"] = {k: str(v) for k, v in paths.items()}
        print_json(doc)
    else:
        for line in _claim_lines(doc):
            print(line)
        if paths:
            print("report: " + ", ".join(str(p) for p in paths.values()))
    if not ok:
        what = doc.get("verdict") or f"decision {doc['decision']}"
        print(f"gait replay: {what}", file=sys.stderr)
    return 0 if ok else 1


def _validate_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    name, gates, cfg = _closed_loop_setup(args)
    return {
        "sim": name,
        "updates": args.updates,
        "hold_updates": args.hold_updates,
        "gates": gates,
        "spread": args.spread,
        "sim_config": cfg,
        "cluster": args.cluster,
    }


def _sequential(args: argparse.Namespace) -> dict[str, Any]:
    from gaitdata.stats import SPRT
    from replay.simulated import validate
    from replay.validation import sequential_claim

    kw = _validate_kwargs(args)
    alpha = 1.0 - args.confidence
    sprt = SPRT(args.target_rate, args.indifference, alpha, alpha, args.max_episodes)

    def run_batch(b: int, start: int, size: int) -> Any:
        subjects = ([int(args.subject)] * size if args.subject is not None
                    else list(range(start, start + size)))
        return validate(args.policy, episodes=size, seed=args.seed + b, subjects=subjects, **kw)

    doc = sequential_claim(run_batch, sprt, args.batch, confidence=args.confidence,
                           method=args.interval)
    return {"kind": "sequential_claim", "policy": str(args.policy), "sim": kw["sim"],
            "target_rate": args.target_rate, **doc}


def _compare(args: argparse.Namespace) -> dict[str, Any]:
    from replay.simulated import validate
    from replay.validation import paired_comparison

    kw = _validate_kwargs(args)
    subjects = _subjects(args.subject, args.episodes)
    reps = [validate(path, episodes=args.episodes, seed=args.seed, subjects=subjects, **kw)
            for path in args.compare]
    doc = paired_comparison(reps[0], reps[1], margin=args.margin, confidence=args.confidence,
                            seed=args.seed)
    doc["sim"] = kw["sim"]
    return doc


def _claim_lines(doc: dict[str, Any]) -> list[str]:
    """The human summary of a claim (also the body of its report.md)."""
    if doc["kind"] == "sequential_claim":
        iv = doc["interval"]
        d = doc["design"]
        return [
            f"sequential claim on {doc['sim']}: pass rate > {doc['target_rate']:g}? -> "
            f"{doc['decision'].upper()}",
            f"  {doc['passed']} of {doc['episodes']} episodes passed every gate; rate "
            f"{iv['estimate']:.3f}, {100 * iv['confidence']:g} % {iv['method']} interval "
            f"[{iv['low']:.3f}, {iv['high']:.3f}] (fixed-sample interval at the stop)",
            f"  {d['test']}: H0 rate {d['h0_rate']:g} vs H1 rate {d['h1_rate']:g}, "
            f"{doc['errors']}; batches of {doc['batch_size']}, at most {d['max_episodes']} "
            "episodes",
            *(f"  batch {b['batch']}: episodes {b['first_episode']}-"
              f"{b['first_episode'] + b['episodes'] - 1}, seed {b['seed']}, "
              f"{b['passed']}/{b['episodes']} passed" for b in doc["batches"]),
        ]
    o = doc["overall"]
    lines = [
        f"paired comparison on {doc['sim']}: {doc['episodes']} episodes, same people, seeds and "
        f"initial settings ({'yes' if doc['same_initial_settings'] else 'NO'})",
        f"  baseline {doc['baseline'].get('path')}, candidate {doc['candidate'].get('path')}",
        f"  {doc['verdict']}",
        "  per gate: candidate − baseline pass rate [interval], McNemar exact p",
    ]
    rows = [("overall", o), *doc["gates"].items()]
    for name, g in rows:
        d = g["difference"]
        lines.append(
            f"    {name:<22} {g['baseline_rate']:.3f} -> {g['candidate_rate']:.3f}: "
            f"{d['estimate']:+.3f} [{d['low']:+.3f}, {d['high']:+.3f}], p = {g['p_value']:.3g}"
        )
    lines.append("  per metric: candidate − baseline mean [interval], Wilcoxon signed-rank p")
    for name, m in doc["metrics"].items():
        d = m["difference"]
        lines.append(
            f"    {name:<32} {m['baseline_mean']:.4g} -> {m['candidate_mean']:.4g} {m['unit']}: "
            f"{d['estimate']:+.4g} [{d['low']:+.4g}, {d['high']:+.4g}], p = {m['p_value']:.3g}"
        )
    return lines


def _write_claim(doc: dict[str, Any], out_dir: Path) -> dict[str, Path]:
    import json

    from gaitdata.util import atomic_write, to_jsonable

    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {"json": out_dir / "report.json", "markdown": out_dir / "report.md"}
    text = json.dumps(to_jsonable(doc), indent=2, allow_nan=False) + "\n"
    title = ("# Sequential pass-rate claim" if doc["kind"] == "sequential_claim"
             else "# Paired comparison")
    md = "\n".join([title, "", "```text", *_claim_lines(doc), "```", "",
                    "Everything, per batch / gate / metric: `report.json`.", ""])
    atomic_write(paths["json"], lambda p: p.write_text(text, encoding="utf-8"))
    atomic_write(paths["markdown"], lambda p: p.write_text(md, encoding="utf-8"))
    return paths
