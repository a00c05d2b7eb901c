"""``gait export POLICY --target c|onnx --out DIR``: the validated policy as code for the device."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

HELP = "export a fitted policy to dependency-free C99 (or ONNX for the MLPs), checked and measured"
DESCRIPTION = """\
Write POLICY (a policy artifact from `gait fit` or a demo, or a `gait bo` session folder) as code
that runs without Python: --target c gives one .h and one .c (C99, <math.h> only, no heap, no
mutable global state; the problem's action bounds, rate limit and safe range compiled in as clamps;
non-finite inputs give a documented safe output and a flag), test_vectors.h with the Python
policy's outputs, NAME_test.c and a README.md; --target onnx an ONNX graph (opset 17) for the
behaviour-cloning MLP and the ADHDP actor. The export is compiled (cc -std=c99 -Wall -Wextra
-Werror -pedantic -O2) and its test vectors run (max relative error 1e-12 in double, 1e-5 in
float); the object's text + data size, the step function's stack and the per-call time beside
the Python predict's are printed and written to DIR/export.json.

  gait export policies/knee --target c --out export/knee
  gait export policies/knee --target c --real float --name knee_tuner --out export/knee-f32
  gait export policies/bc --target onnx --out export/bc-onnx
  gait replay export/knee --sim knee-fsm          # replays the compiled C

Supported: QuadraticPolicyIteration (per phase, with its safe-range projection), GMR (the
conditional mean; --covariance adds the covariance), BehaviourCloning, the ADHDP actor (with its
width mapping), a Bayesian-optimisation session's recommendation (a constant within its bounds).
"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("policy", metavar="POLICY", type=Path,
                   help="policy artifact folder (policy.json) or gait bo session folder")
    p.add_argument("--target", choices=("c", "onnx"), default="c", help="what to write (c)")
    p.add_argument("--out", type=Path, required=True, help="export folder to write")
    p.add_argument("--real", choices=("double", "float"), default="double",
                   help="floating-point type of the generated code (double)")
    p.add_argument("--name", default="gait_policy",
                   help="C prefix of the files and functions (gait_policy)")
    p.add_argument("--problem", default=None,
                   help="problem whose envelope is compiled in (default: the one whose action "
                   "names are the policy's; 'none' for no clamps)")
    p.add_argument("--covariance", action="store_true", help="GMR: also export the covariance")
    p.add_argument("--vectors", type=int, default=64, help="number of test vectors (64)")
    p.add_argument("--seed", type=int, default=0, help="seed of the test inputs (0)")
    p.add_argument("--no-measure", action="store_true",
                   help="skip the footprint and timing (faster)")
    p.add_argument("--json", action="store_true", help="print export.json instead of the lines")


def run(args: argparse.Namespace) -> int:
    from gaitdata.errors import ConfigError
    from learners.export import export_policy

    if not args.policy.exists():
        raise ConfigError(f"{args.policy}: no such policy; pass the folder `gait fit` wrote")
    if args.vectors < 1:
        raise ConfigError(f"--vectors must be at least 1, got {args.vectors}")
    res = export_policy(
        args.policy, args.out, target=args.target, real=args.real, name=args.name,
        problem=args.problem, covariance=args.covariance, n_vectors=args.vectors,
        seed=args.seed, measure=not args.no_measure,
    )
    if args.json:
        print(json.dumps(res.manifest, indent=2))
    else:
        for line in res.lines:
            print(line)
    return 0
