"""``gait evaluate``: a policy's expected cost from logged data (off-policy evaluation)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from gaitdata.commands.common import print_json

HELP = "estimate a policy's expected cost from a logged dataset (FQE, per-decision IS, DR)"
DESCRIPTION = """\
Off-policy evaluation: how would POLICY do on the people in DATASET, from the logs alone?

The estimand is the expected discounted cost (--gamma) from the logged initial states: the
cost per frame is --cost COLUMN, else the negated next.reward, else the stage cost of the
next state from the problem whose action names the dataset's action has (hook stage_cost; the
ankle's eq. 6). Fitted-Q evaluation (a linear
quadratic-feature Q fitted to its fixed point) estimates it for the policy's action
(predict(state)); with --target-std S > 0 the policy is Gaussian of width S around it (SI units
of the action) and per-decision importance sampling and the doubly robust estimator come beside
FQE, with the logging policy's log-densities from the dataset's action.logging_log_prob column
when present, else estimated (linear-Gaussian least squares). Intervals: percentile bootstrap over
episodes (--boot resamples, --seed). When the logged actions do not cover the policy's (support
overlap below --min-overlap) it stops with exit 2 and reports the overlap. docs/validation.md
gives the validation against simulators' ground truth.

Exit status: 0 estimated, 2 bad input or not covered.

examples:
  gait evaluate policies/ankle-actor data/ankle-logged --gamma 0.8 --target-std 0.02
  gait evaluate policies/ankle-actor data/ankle-logged --json --report out/ope
"""
ORDER = 75


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("policy", metavar="POLICY", help="policy artifact directory (`gait fit`)")
    p.add_argument("dataset", metavar="DATASET", type=Path, help="logged LeRobot dataset")
    p.add_argument("--gamma", type=float, default=0.8, help="discount (default 0.8)")
    p.add_argument("--target-std", type=float, default=0.0, metavar="S",
                   help="Gaussian width of the policy's action, SI (default 0: deterministic, "
                   "FQE only)")
    p.add_argument("--state", default="observation.state", help="state feature")
    p.add_argument("--action", default="action", help="action feature")
    p.add_argument("--cost", default=None, metavar="COLUMN",
                   help="per-frame cost column (default: −next.reward)")
    p.add_argument("--boot", type=int, default=200, metavar="B",
                   help="bootstrap resamples of the episodes (default 200)")
    p.add_argument("--confidence", type=float, default=0.95, metavar="C",
                   help="interval level (default 0.95)")
    p.add_argument("--min-overlap", type=float, default=0.9, metavar="F",
                   help="smallest support overlap accepted (default 0.9)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="seed (default 0)")
    p.add_argument("--report", type=Path, default=None, metavar="DIR",
                   help="write report.json and report.md into DIR")
    p.add_argument("--json", action="store_true", help="print the result as JSON")


def _check(args: argparse.Namespace) -> None:
    from gaitdata.errors import ConfigError

    problems = []
    if not Path(args.policy).exists():
        problems.append(f"{args.policy}: policy artifact not found; pass the directory `gait fit` "
                        "wrote")
    if not args.dataset.is_dir():
        problems.append(f"{args.dataset}: dataset folder not found")
    if not 0 < args.gamma <= 1:
        problems.append(f"--gamma must be in (0, 1], got {args.gamma:g}")
    if not args.target_std >= 0:
        problems.append(f"--target-std must be >= 0, got {args.target_std:g}")
    if args.boot < 1:
        problems.append(f"--boot must be at least 1, got {args.boot}")
    if not 0 < args.confidence < 1:
        problems.append(f"--confidence must be in (0, 1), got {args.confidence:g}")
    if not 0 <= args.min_overlap <= 1:
        problems.append(f"--min-overlap must be in [0, 1], got {args.min_overlap:g}")
    if problems:
        raise ConfigError(problems)


def _lines(doc: dict[str, Any]) -> list[str]:
    level = f"{100 * doc['fqe']['confidence']:g} %"
    out = [
        f"off-policy evaluation of {doc['policy'].get('path')} on {doc['dataset']['path']}: "
        f"{doc['episodes']} episodes, {doc['frames']} frames, gamma {doc['gamma']:g}, cost "
        f"{doc['dataset']['cost']}",
        f"  support overlap {100 * doc['support_overlap']:.1f} %; logging policy "
        f"{doc['behaviour_policy']}",
    ]
    for key, name in (("fqe", "FQE"), ("pdis", "per-decision IS"), ("dr", "doubly robust"),
                      ("wpdis", "weighted PDIS"), ("wdr", "weighted DR")):
        iv = doc.get(key)
        if iv is None:
            out.append(f"  {name:<16} n/a (needs --target-std > 0)")
        else:
            out.append(f"  {name:<16} {iv['estimate']:.5g}  {level} [{iv['low']:.5g}, "
                       f"{iv['high']:.5g}]")
    if doc.get("ess_fraction") is not None:
        out.append(f"  importance weights: effective sample size {100 * doc['ess_fraction']:.1f} "
                   "% of the episodes")
    return out


def run(args: argparse.Namespace) -> int:
    from gaitdata.util import atomic_write, to_jsonable
    from replay.validation.logged import evaluate_logged

    _check(args)
    doc = evaluate_logged(
        args.policy, args.dataset, gamma=args.gamma, target_std=args.target_std,
        state=args.state, action=args.action, cost=args.cost, n_boot=args.boot,
        confidence=args.confidence, seed=args.seed, min_overlap=args.min_overlap,
    )
    if args.report is not None:
        args.report.mkdir(parents=True, exist_ok=True)
        text = json.dumps(to_jsonable(doc), indent=2, allow_nan=False) + "\n"
        md = "\n".join(["# Off-policy evaluation", "", "```text", *_lines(doc), "```", "",
                        "Everything: `report.json`.", ""])
        atomic_write(args.report / "report.json",
                     lambda p: p.write_text(text, encoding="utf-8"))
        atomic_write(args.report / "report.md", lambda p: p.write_text(md, encoding="utf-8"))
        doc["files"] = {"json": str(args.report / "report.json"),
                        "markdown": str(args.report / "report.md")}
    if args.json:
        print_json(doc)
    else:
        for line in _lines(doc):
            print(line)
    return 0
