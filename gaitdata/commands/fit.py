"""``gait fit LEARNER DATA --out DIR [--config FILE.toml] [--json]``: fit a policy artifact."""

from __future__ import annotations

import argparse
import sys
import tomllib
from pathlib import Path
from typing import Any

HELP = "fit an offline policy (pi: policy iteration, bc: behaviour cloning) -> policy artifact"
DESCRIPTION = """\
Fit a learner on DATA and write a policy artifact directory (policy.json + weights) at --out.

  gait fit pi tuples.parquet --out policies/knee-pi [--config pi.toml] [--json]

pi   quadratic policy iteration (papers/offline-policy-iteration-knee-prosthesis.txt, Algorithm 1)
     on a tuple file written by `gait tuples`; with FSM phases in the tuples, one policy per phase
     (PhasedPolicy) saved as one artifact. Prints the ||S(i+1) - S(i)||_F history per phase and
     writes convergence.png (Fig. 2 style) into the artifact directory.

bc   behaviour cloning (papers/il-vs-rl-transtibial-prosthesis-mujoco.txt, Sec. III-E): a torch
     MLP fitted on the frames of a LeRobot dataset directory; the config names the inputs x and
     targets y (features, or "feature.dimname" for one dimension) beside the MLP's parameters
     (datasets/transtibial-sim/bc.toml). Writes weights.safetensors, training.png and the
     deployable TorchScript export policy.ts (torch.jit.load(path)(x_float32)).

The --config TOML holds the learner's parameters, e.g. for pi:

  gamma = 0.8
  Rx = [10.0, 1.0]          # diagonal, weights on the normalised state
  max_iter = 100
  tol = 1e-10
  solver = "exact"          # or "cvxpy"
  evaluation = "lstd"       # or "residual" (the paper's eq. 15)
  [action_bounds]           # per phase, physical (low, high) per action; default Table I
  SWF = [[-0.573, 0.573], [-0.0573, 0.0573], [-0.0349, 0.0349]]
"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("learner", metavar="LEARNER", help="learner name (pi, bc)")
    p.add_argument(
        "data", metavar="DATA", type=Path,
        help="training data (pi: a tuples parquet file; bc: a dataset directory)"
    )
    p.add_argument("--out", required=True, type=Path, help="policy artifact directory to write")
    p.add_argument("--config", type=Path, default=None, help="TOML file of learner parameters")
    p.add_argument("--json", action="store_true", help="print a JSON summary instead of text")


def _read_config(path: Path | None) -> dict[str, Any]:
    from gaitdata.errors import ConfigError

    if path is None:
        return {}
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except OSError as err:
        raise ConfigError(f"{path}: cannot read the config file ({err.strerror})") from err
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{path}: not valid TOML ({err})") from err


def _read_data(path: Path) -> Any:
    from gaitdata.errors import ConfigError
    from gaitdata.tuples import TupleSet

    if path.is_dir():
        raise ConfigError(
            f"{path}: is a directory; `gait fit pi` fits transition tuples — build them with "
            f"`gait tuples {path} --out tuples.parquet` and pass that file"
        )
    if not path.is_file():
        raise ConfigError(
            f"{path}: no such file; expected a tuples parquet file from `gait tuples`"
        )
    return TupleSet.load(path)


def _read_frames(path: Path, config: dict[str, Any], learner: str) -> Any:
    from gaitdata.errors import ConfigError
    from learners.bc import select_frames

    if not path.is_dir():
        raise ConfigError(
            f"{path}: `gait fit {learner}` fits frames of a LeRobot dataset; pass the dataset "
            "directory (e.g. from `gait ingest` or `gait demo il-vs-rl`)"
        )
    problems = [f"{learner} config: {k} must be a list of feature names (e.g. "
                f"[\"observation.state\"] or [\"observation.state.ankle_r_rad\"])"
                for k in ("x", "y")
                if not isinstance(config.get(k), list)
                or not all(isinstance(v, str) for v in config[k])]
    if problems:
        raise ConfigError(problems)
    episodes = config.get("episodes")
    return select_frames(path, config["x"], config["y"], episodes=episodes)


def run(args: argparse.Namespace) -> int:
    import learners
    from gaitdata.commands._common import print_json

    cls = learners.cli_learner(args.learner)
    config = _read_config(args.config)
    if getattr(cls, "data_kind", "tuples") == "frames":
        data = _read_frames(args.data, config, args.learner)
    else:
        data = _read_data(args.data)
    from_config = getattr(cls, "from_cli_config", None)
    model = from_config(config, data) if from_config is not None else cls(**config)
    model.fit(data)
    out = model.save(args.out, plots=True)
    export = getattr(model, "export", None)
    if callable(export):
        export(out / "policy.ts")
    files = sorted(p.name for p in out.iterdir())
    if args.json:
        summary = model.summary()
        summary.update({"out": str(out), "files": files, "data": str(args.data)})
        print_json(summary)
    else:
        for line in model.report_lines():
            print(line)
        print(f"wrote {out}/ ({', '.join(files)})")
    sys.stdout.flush()
    return 0
