"""``gait fit LEARNER DATA --out DIR [--config FILE.toml] [--json]``: fit a policy artifact."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

HELP = "fit an offline policy (gait fit --list shows the learners) and write a policy artifact"
DESCRIPTION = """\
Fit a learner on DATA and write a policy artifact directory (policy.json + weights) at --out.

  gait fit --list [--json]                               the learners and the data each one fits
  gait fit pi tuples.parquet --out policies/knee-pi [--config pi.toml] [--json]

Each learner fits one kind of data, and DATA is read accordingly:

  tuples   a tuples parquet file written by `gait tuples` (x, u, cost, x', phase)
  frames   a LeRobot dataset directory; the config's [frames] table names the columns:
             [frames]
             x = ["observation.state"]          # inputs: features, feature.dim or feature[i]
             y = ["action"]                     # outputs
             episodes = [0, 1, 2]               # optional: the episodes to fit on
  trials   a .parquet or .csv trial file (columns subject, trial, param.<name>…, outcome.<name>…)

gmr  Gaussian mixture regression (papers/therapist-taught-gmm-gmr-foot-drop.txt) on frames; with
     an [lfd] table instead of [frames] it fits the paper's demonstration data: gait cycles cut at
     the affected foot's toe offs, each normalised to 5,000 samples, ξ = [Δx_p, ẋ_p,u, x_r]:

  gait fit gmr data/hip-lift --config datasets/hip-lift-sim/gmr.toml --out policies/hip-lift
  n_components = 9
  seed = 0
  [lfd]
  affected_x = "observation.state.toe_left_x"
  sound_x = "observation.state.toe_right_x"
  robot = "action.robot_lift"
  samples_per_cycle = 5000

bc   behaviour cloning (papers/il-vs-rl-transtibial-prosthesis-mujoco.txt, Sec. III-E): a torch
     MLP on frames ([frames] x -> y) of a dataset directory; writes weights.safetensors,
     training.png and the deployable TorchScript export policy.ts (torch.jit.load(path)(x));
     config example: datasets/transtibial-sim/bc.toml

pi   quadratic policy iteration (papers/offline-policy-iteration-knee-prosthesis.txt, Algorithm 1)
     on tuples; with FSM phases in the tuples, one policy per phase (PhasedPolicy) saved as one
     artifact. Prints the ||S(i+1) - S(i)||_F history per phase and writes convergence.png
     (Fig. 2 style) into the artifact directory. Its config, e.g.:

  gamma = 0.8
  Rx = [10.0, 1.0]          # diagonal, weights on the normalised state
  max_iter = 100
  tol = 1e-10
  solver = "exact"          # or "cvxpy"
  evaluation = "lstd"       # or "residual" (the paper's eq. 15), or "model": Q-hat from an
  model = "increment"       # identified x' = x + B u (or "linear": x' = A x + B u), the
  uncertainty = 1.0         # demo's default with Rx = [10.0, 10.0] (SWEEP.md section 12)
  safe_range = "knee"       # project each update onto the knee's safe range
  [action_bounds]           # per phase, physical (low, high) per action; default Table I
  SWF = [[-0.573, 0.573], [-0.0573, 0.0573], [-0.0349, 0.0349]]
  [phase_params.SWF]        # per phase, overrides of the parameters above (with gamma = 0.95
  Ru = [0.1, 0.1, 1.0]      # the "duration" design of datasets/knee-fsm-sim/SWEEP.md)
"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("learner", metavar="LEARNER", nargs="?", help="learner name (see --list)")
    p.add_argument(
        "data",
        metavar="DATA",
        type=Path,
        nargs="?",
        help="training data: tuples file, dataset directory or trials file (by the learner)",
    )
    p.add_argument("--out", type=Path, default=None, help="policy artifact directory to write")
    p.add_argument("--config", type=Path, default=None, help="TOML file of learner parameters")
    p.add_argument("--list", action="store_true", help="list the learners and exit")
    p.add_argument("--json", action="store_true", help="print a JSON summary instead of text")


def _read_config(path: Path | None) -> dict[str, Any]:
    from gaitdata.commands.common import read_toml

    return {} if path is None else read_toml(path, "config")


def kind_of(path: Path) -> str | None:
    """The data kind a path holds (``"frames"`` for a dataset directory), or ``None``."""
    if path.is_dir():
        return "frames" if (path / "meta" / "info.json").is_file() else None
    if not path.is_file():
        return None
    if path.suffix.lower() == ".csv":
        head = path.open(encoding="utf-8", errors="replace").readline()
        return "trials" if "param." in head and "outcome." in head else None
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        schema = pq.read_schema(path)
    except (OSError, pa.ArrowException):  # not parquet: the loader of the learner's kind says why
        return None
    if b"gaitdata.tuples" in (schema.metadata or {}):
        return "tuples"
    names = schema.names
    if any(n.startswith("param.") for n in names) and any(n.startswith("outcome.") for n in names):
        return "trials"
    return None


_HOW = {
    "tuples": "build a tuples file with `gait tuples DATASET --out tuples.parquet` and pass that",
    "frames": "pass a LeRobot dataset directory (from `gait ingest`) and name the columns in the "
    "config's [frames] table",
    "trials": "pass a trial file (.parquet or .csv with param.<name> and outcome.<name> columns)",
}


def load_data(kind: str, path: Path, name: str, config: dict[str, Any]) -> Any:
    """Read ``path`` as data of ``kind`` for learner ``name``; pops ``config``'s [frames]."""
    from gaitdata.errors import ConfigError

    if not path.exists():
        raise ConfigError(
            f"{path}: no such file or directory; `gait fit {name}` fits {kind}: {_HOW[kind]}"
        )
    found = kind_of(path)
    if kind == "tuples" and found == "frames":  # a dataset: its system's tuples hook builds them
        from gaitdata.lerobot import Dataset
        from gaitdata.tuples import extract

        try:
            return extract(Dataset.open(path), config.pop("tuples", None))
        except ConfigError as err:
            raise ConfigError(
                [f"{path}: is a dataset directory (frames), but `gait fit {name}` fits {kind} "
                 f"and none could be built from it; {_HOW[kind]}", *err.problems]
            ) from err
    if found is not None and found != kind:
        what = {
            "frames": "a dataset directory",
            "tuples": "a tuples file",
            "trials": "a trials file",
        }[found]
        raise ConfigError(
            f"{path}: is {what} ({found}), but `gait fit {name}` fits {kind}; {_HOW[kind]}"
        )
    frames_cfg = config.pop("frames", None)
    if kind == "tuples":
        from gaitdata.tuples import TupleSet

        if path.is_dir():
            raise ConfigError(
                f"{path}: is a directory; `gait fit {name}` fits transition tuples — "
                f"{_HOW['tuples']}"
            )
        return TupleSet.load(path)
    if kind == "trials":
        from gaitdata.trials import TrialSet

        return TrialSet.load(path)
    if kind == "frames":
        from gaitdata.frames import select
        from gaitdata.lerobot import Dataset

        if not path.is_dir():
            raise ConfigError(
                f"{path}: not a dataset directory; `gait fit {name}` fits frames — {_HOW['frames']}"
            )
        if not isinstance(frames_cfg, dict) or "x" not in frames_cfg or "y" not in frames_cfg:
            raise ConfigError(
                f"gait fit {name}: the config needs a [frames] table with x = [...] and y = [...] "
                "(the input and output features of the dataset)"
            )
        unknown = sorted(set(frames_cfg) - {"x", "y", "episodes"})
        if unknown:
            raise ConfigError(
                f"gait fit {name}: [frames] has unknown keys {unknown}; expected x, y, episodes"
            )
        return select(
            Dataset.open(path),
            x=list(frames_cfg["x"]),
            y=list(frames_cfg["y"]),
            episodes=frames_cfg.get("episodes"),
        )
    raise ConfigError(f"gait fit {name}: the learner declares an unknown data kind {kind!r}")


def _list(as_json: bool) -> int:
    from gaitdata import registry
    from gaitdata.commands.common import print_json
    from learners.base import DATA_KINDS, KIND, cli_learners

    found = registry.entries(KIND)
    rows: list[dict[str, Any]] = [
        {
            "name": n,
            "learner": c.__name__,
            "data_kind": c.data_kind,
            "description": c.description,
            "paper": c.paper,
            "distribution": found[n].distribution,
            "target": found[n].target,
        }
        for n, c in sorted(cli_learners().items())
    ]
    if as_json:
        print_json({"learners": rows, "data_kinds": DATA_KINDS})
        return 0
    width = max((len(r["name"]) for r in rows), default=4)
    for r in rows:
        print(
            f"{r['name']:<{width}}  [{r['data_kind']}]  {r['description']}"
            + (f"  (papers/{r['paper']})" if r["paper"] else "")
        )
    return 0


def run(args: argparse.Namespace) -> int:
    from gaitdata.errors import ConfigError

    if args.list:
        return _list(args.json)
    missing = [
        w
        for w, v in (("LEARNER", args.learner), ("DATA", args.data), ("--out", args.out))
        if v is None
    ]
    if missing:
        raise ConfigError(
            f"gait fit: missing {', '.join(missing)}; usage: gait fit LEARNER DATA "
            "--out DIR (gait fit --list shows the learners)"
        )
    from gaitdata.commands.common import print_json
    from learners.base import cli_learner
    from learners.phased import from_config

    cls = cli_learner(args.learner)
    config = _read_config(args.config)
    # a learner may derive its data itself from a table of its config (GMR: [lfd], the
    # demonstrations' time-normalised cycles); None: the generic loader of its data kind
    derive = getattr(cls, "load_cli_data", None)
    data = derive(args.data, config) if derive is not None else None
    if data is None:
        data = load_data(cls.data_kind, args.data, args.learner, config)
    model = from_config(cls, config, data)
    model.fit(data)
    out = model.save(args.out, plots=True)
    export = getattr(model, "export", None)
    if callable(export):  # a deployable export beside the artifact (bc: TorchScript policy.ts)
        export(out / "policy.ts")
    files = sorted(p.name for p in out.iterdir())
    if args.json:
        summary = model.summary()
        summary.update(
            {"out": str(out), "files": files, "data": str(args.data), "data_kind": cls.data_kind}
        )
        print_json(summary)
    else:
        for line in model.report_lines():
            print(line)
        print(f"wrote {out}/ ({', '.join(files)})")
    sys.stdout.flush()
    return 0
