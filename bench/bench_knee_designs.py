"""Policy designs for the knee, one change at a time, each through the 30 + 30-episode sweep.

Tuples straight from the simulator (no bag:
:class:`replay.systems.knee_fsm.protocol.BehaviourPolicy` sessions as the
demo records them, ``--per-subject`` sessions of ``--updates`` updates × 7 cycles per person of
``--subjects``), one fit per design, then ``bench_knee_sweep.sweep`` (the training subject 0 and
unseen ids 100…129, ``--spread 1.0``, 10 + 30 updates) at each seed. Every design keeps the
paper's Table I bounds and the safe-range projection (and, but for ``model``, its Rx = diag(10, 1));
what differs:

- ``paper``: γ = 0.8, Ru = I (the paper's Sec. IV-B);
- ``augment``: the paper's cost on a per-phase state augmented with the impedance in force,
  ``[ΔP, ΔD, (I − I_nominal) / safe-range width]`` (5 states; Rx on the 3 added ones 1e-3, so
  the cost is still the paper's), Q̂ a quadratic in (augmented state, action) — a prototype here,
  not a learner of the package;
- ``gamma0.95``: γ = 0.95;
- ``ru0.1``: Ru = diag(0.1, 0.1, 1) in every phase (stiffness and damping steps a tenth as
  costly);
- ``swf-ru0.1``: that only in swing flexion (``PhasedPolicy(phase_params=…)``);
- ``swing-ru0.1-gamma0.95``: SWF and SWE Ru = diag(0.1, 0.1, 1), γ = 0.95;
- ``duration``: γ = 0.95 and SWF Ru = diag(0.1, 0.1, 1)
  (:data:`replay.systems.knee_fsm.demo.DURATION_POLICY`);
- ``model-paper-cost``: Q̂ from an identified increment model ``x' = x + B u`` per phase
  (``evaluation="model"``, :mod:`learners._lqmodel`), the paper's cost and γ;
- ``model``: the same with Rx = diag(10, 10) (:data:`replay.systems.knee_fsm.demo.MODEL_POLICY`);
- ``model-ce``: ``model`` without the parameter-error term (certainty equivalence,
  ``uncertainty=0``).

    PYTHONPATH=. .venv/bin/python bench/bench_knee_designs.py paper duration [--seeds 4242,5151]
        [--subjects 0,1,2,3] [--per-subject 1] [--updates 70] [--data-seed 0] [--json OUT]

Not run by the test suite (1–5 minutes per design on a shared core).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
from numpy.typing import NDArray

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_knee_sweep import sweep

from gaitdata.tuples import TupleSet
from learners import PhasedPolicy, QuadraticPolicyIteration
from replay.systems.knee_fsm.demo import DURATION_POLICY, MODEL_POLICY
from replay.systems.knee_fsm.physics import KneeFSMBatch
from replay.systems.knee_fsm.problem import (
    IMPEDANCE_PARAMS,
    NOMINAL_IMPEDANCE,
    PHASES,
    SAFE_RANGE,
    STATE_NAMES,
    action_bounds,
)
from replay.systems.knee_fsm.protocol import BehaviourPolicy, explore_sessions

Array = NDArray[np.float64]
SPAN = SAFE_RANGE[:, 1] - SAFE_RANGE[:, 0]
CHEAP = [0.1, 0.1, 1.0]

DESIGNS: dict[str, dict[str, Any]] = {
    "paper": {"gamma": 0.8},
    "augment": {"gamma": 0.8, "augment": True},
    "gamma0.95": {"gamma": 0.95},
    "ru0.1": {"gamma": 0.8, "Ru": CHEAP},
    "ru0.1-gamma0.95": {"gamma": 0.95, "Ru": CHEAP},
    "swf-ru0.1": {"gamma": 0.8, "phase_params": {"SWF": {"Ru": CHEAP}}},
    "swing-ru0.1-gamma0.95": {
        "gamma": 0.95,
        "phase_params": {"SWF": {"Ru": CHEAP}, "SWE": {"Ru": CHEAP}},
    },
    "duration": dict(DURATION_POLICY),
    "model-paper-cost": {"gamma": 0.8, "evaluation": "model", "model": "increment"},
    "model": dict(MODEL_POLICY),
    "model-ce": {**MODEL_POLICY, "uncertainty": 0.0},
}


def collect(
    subjects: list[int], per_subject: int, updates: int, seed: int, cycles: int = 7
) -> tuple[Array, Array, Array, Array]:
    """Exploratory sessions: x (N, 8), u (N, 12), x' (N, 8) and the impedance in force (N, 12)."""
    ids = [s for s in subjects for _ in range(per_subject)]
    n = len(ids)
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(99,)))
    imp = rng.uniform(SAFE_RANGE[:, 0], SAFE_RANGE[:, 1], size=(n, 12))
    sim = KneeFSMBatch(n, seed=seed, subjects=ids)
    pols = [BehaviourPolicy(seed=int(rng.integers(0, 2**31 - 1))) for _ in range(n)]
    return explore_sessions(sim, imp, pols, updates, cycles)


def tuple_set(x: Array, u: Array, xn: Array) -> TupleSet:
    """Per-phase tuples (phase-labelled rows) from the phase-major arrays."""
    parts = [
        (x[:, 2 * k : 2 * k + 2], u[:, 3 * k : 3 * k + 3], xn[:, 2 * k : 2 * k + 2])
        for k in range(len(PHASES))
    ]
    return TupleSet(
        x=np.vstack([p[0] for p in parts]),
        u=np.vstack([p[1] for p in parts]),
        x_next=np.vstack([p[2] for p in parts]),
        state_names=list(STATE_NAMES),
        action_names=list(IMPEDANCE_PARAMS),
        phase=np.repeat(np.asarray(PHASES), len(x)),
    )


class AugmentedPolicy:
    """Prototype: per phase a QPI on ``[ΔP, ΔD, (I − I_nominal)/width]`` with the safe-range box."""

    uses_settings = True

    def __init__(self, x: Array, u: Array, xn: Array, s: Array, gamma: float) -> None:
        self.policies = []
        for k, p in enumerate(PHASES):
            sl = slice(3 * k, 3 * k + 3)
            a = (s[:, sl] - NOMINAL_IMPEDANCE[sl]) / SPAN[sl]
            an = (s[:, sl] + u[:, sl] - NOMINAL_IMPEDANCE[sl]) / SPAN[sl]
            q = QuadraticPolicyIteration(
                gamma=gamma, Rx=(10.0, 1.0, 1e-3, 1e-3, 1e-3), action_bounds=action_bounds(p)
            )
            xa = np.hstack([x[:, 2 * k : 2 * k + 2], a])
            xna = np.hstack([xn[:, 2 * k : 2 * k + 2], an])
            self.policies.append(q.fit((xa, u[:, sl], xna)))

    def predict(self, x: Array, settings: Array | None = None) -> Array:
        xx, s = np.atleast_2d(x), np.atleast_2d(np.asarray(settings))
        out = []
        for k, p in enumerate(PHASES):
            sl = slice(3 * k, 3 * k + 3)
            b = action_bounds(p)
            lo = np.clip(SAFE_RANGE[sl, 0] - s[:, sl], b[:, 0], b[:, 1])
            hi = np.clip(SAFE_RANGE[sl, 1] - s[:, sl], b[:, 0], b[:, 1])
            a = (s[:, sl] - NOMINAL_IMPEDANCE[sl]) / SPAN[sl]
            xa = np.hstack([xx[:, 2 * k : 2 * k + 2], a])
            out.append(self.policies[k].predict(xa, low=lo, high=np.maximum(hi, lo)))
        return np.hstack(out)


def fit(design: dict[str, Any], data: tuple[Array, Array, Array, Array]) -> Any:
    """The design's policy fitted on ``data`` (x, u, x', settings)."""
    x, u, xn, s = data
    if design.get("augment"):
        return AugmentedPolicy(x, u, xn, s, float(design["gamma"]))
    base: dict[str, Any] = {"gamma": float(design["gamma"])}
    keys = ("Ru", "Rx", "evaluation", "model", "uncertainty")
    base.update({k: design[k] for k in keys if k in design})
    safe = {p: SAFE_RANGE[3 * i : 3 * i + 3] for i, p in enumerate(PHASES)}
    return PhasedPolicy(
        base=QuadraticPolicyIteration(**base),
        safe_range=safe,
        phase_params=design.get("phase_params"),
    ).fit(tuple_set(x, u, xn))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("designs", nargs="+", choices=sorted(DESIGNS))
    ap.add_argument("--seeds", default="4242,5151")
    ap.add_argument("--subjects", default="0,1,2,3")
    ap.add_argument("--per-subject", type=int, default=1)
    ap.add_argument("--updates", type=int, default=70)
    ap.add_argument("--data-seed", type=int, default=0)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    import torch

    torch.set_num_threads(1)
    subjects = [int(v) for v in a.subjects.split(",")]
    seeds = [int(v) for v in a.seeds.split(",") if v]
    data = collect(subjects, a.per_subject, a.updates, a.data_seed)
    out: dict[str, Any] = {"args": {k: str(v) for k, v in vars(a).items()}, "designs": {}}
    for name in a.designs:
        t0 = time.perf_counter()
        pol = fit(DESIGNS[name], data)
        row: dict[str, Any] = {}
        for sd in seeds:
            res = sweep(pol, episodes=30, seed=sd, spread=1.0, updates=10, hold_updates=30)
            row[str(sd)] = {
                k: {"passed": v["passed"], "violations_by_dim": v["violations_by_dim"]}
                for k, v in res.items()
            }
            print(
                f"{name} seed {sd}: training subject {res['training_subject']['passed']}/30, "
                f"unseen {res['unseen_subjects']['passed']}/30; failing dims "
                f"{res['training_subject']['violations_by_dim']} / "
                f"{res['unseen_subjects']['violations_by_dim']}",
                flush=True,
            )
        row["elapsed_s"] = time.perf_counter() - t0
        out["designs"][name] = row
    if a.json:
        a.json.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
