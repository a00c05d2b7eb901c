"""``gait tuples DATASET --config tuples.toml --out FILE.parquet``: per-cycle transition tuples."""

from __future__ import annotations

import argparse
from typing import Any

HELP = "build per-phase transition tuples (x, u, x') from a dataset's gait cycles"
DESCRIPTION = """\
Build the (x, u, x') transition tuples of a system (--problem NAME, or `problem` in the config;
default: the one registered problem whose setting names are the dataset's action names), by the
tuples hook that system registers. For the knee prosthesis (--problem knee-fsm): windows of
consecutive gait cycles under one constant action (at most `average`, default 7), x = the mean
per-phase state [peak_error_rad, duration_error] of a window, u = the change of that phase's
impedance parameters before the next window, x' = the next window's mean state. Writes one parquet
file (TupleSet) and prints the tuples per phase and the mean |x|.

tuples.toml (every key optional):
  knee = "observation.state.knee_angle"
  contact = "observation.state.load_z"   # or events = "heel_strike"
  fsm = "observation.fsm_phase"          # else derived from kinematics
  action = "action"
  average = 7
  normalize = true
  normalize_scope = "phase"              # or "global"
  target = "winter"                      # or a CSV path of a normalised cycle
  problem = "knee-fsm"                   # or --problem

example:
  gait tuples data/knee --problem knee-fsm --config tuples.toml --out tuples.parquet
"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("dataset", metavar="DATASET", help="a LeRobot v3.0 dataset folder")
    p.add_argument(
        "--config", metavar="TOML", default=None, help="tuples config TOML (optional: defaults)"
    )
    p.add_argument("--out", metavar="FILE.parquet", required=True, help="where to write the tuples")
    p.add_argument(
        "--problem",
        metavar="NAME",
        default=None,
        help="the registered problem whose tuples to build (e.g. knee-fsm); default: the config's "
        "problem, else the one whose setting names are the dataset's action names",
    )
    p.add_argument("--json", action="store_true", help="print the summary as JSON")


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from gaitdata.commands._common import print_json
    from gaitdata.lerobot import Dataset
    from gaitdata.tuples import TuplesConfig, extract

    cfg = TuplesConfig.from_toml(args.config) if args.config else TuplesConfig()
    ds = Dataset.open(args.dataset)
    ts = extract(ds, cfg, problem=args.problem)
    path = ts.save(args.out)
    x, _, _ = ts.denormalize()
    per_phase: dict[str, dict[str, Any]] = {}
    for ph in ts.phases:
        m = ts.phase == ph
        per_phase[ph] = {
            "tuples": int(m.sum()),
            "mean_abs_x": dict(
                zip(ts.state_names, np.abs(x[m]).mean(axis=0).tolist(), strict=True)
            ),
        }
    summary = {
        "out": str(path),
        "tuples": len(ts),
        "normalized": cfg.normalize,
        "cycles": ts.provenance.get("cycles"),
        "phases": per_phase,
    }
    if args.json:
        print_json(summary)
        return 0
    print(
        f"{path}: {len(ts)} tuples from {summary['cycles']} cycles "
        f"(average {cfg.average}, normalized {cfg.normalize})"
    )
    for ph, d in per_phase.items():
        mx = ", ".join(f"{k} {v:.4g}" for k, v in d["mean_abs_x"].items())
        print(f"  {ph}: {d['tuples']} tuples; mean |x|: {mx}")
    if len(ts) == 0:
        print(
            "  no tuples: need consecutive windows of cycles with the system's per-cycle state and "
            "a logged action (check --config and --problem)"
        )
    return 0
