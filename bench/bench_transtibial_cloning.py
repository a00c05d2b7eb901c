"""Why behaviour cloning's error is below the paper's: the same clone under changed demonstrations.

Issue 27 asks for a *measured* reason. On one row (``--rows``, default ``original/full`` and
``prosthesis/full``) the demo's clone (``gait demo il-vs-rl``: MLP 256 × 256, the demo's BC
settings, demonstrations = seeds 0–7 × 3,000 steps) is refitted under named variants, each
evaluated like the demo (evaluation seeds 10000–10002, 10,000 steps; mean-cycle angle / torque
MAE against the clean expert on the same seeds):

- ``demo``          — DART σ = 10 N·m on the applied torque, clean labels, one DAgger round;
- ``no-dagger``     — the same demonstrations, no DAgger round;
- ``clean``         — noise-free demonstrations, no DAgger (plain behaviour cloning);
- ``noisy-expert``  — a stochastic expert: a Gaussian policy around the expert (σ = 10 N·m)
                      whose *sampled* torque is both applied and recorded as the label, no DAgger
                      (as when the demonstrations are a stochastic policy's or a person's actions);
- ``expert-floor``  — no clone: the expert's mean cycle on seeds 10003–10005 against 10000–10002
                      (the metric's floor from cycle-to-cycle and seed-to-seed variation);
- ``noisy-floor``   — no clone: the stochastic expert itself walking seeds 10000–10002 against
                      the clean expert (what the metric gives a demonstrator that varies).

Also per variant: the clone's closed-loop torque error against the expert's label in the states
it visits (N·m). Writes ``--json`` (default ``bench/results/transtibial_cloning.json``).

    nice -n 10 env PYTHONPATH=. .venv/bin/python bench/bench_transtibial_cloning.py

Not run by the test suite (a few minutes per variant on a loaded core).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

from gaitdata.util import atomic_write

EVAL_SEEDS = (10_000, 10_001, 10_002)
FLOOR_SEEDS = (10_003, 10_004, 10_005)
DEMO_SEEDS = tuple(range(8))
DEMO_STEPS = 3000
MAX_STEPS = 10_000
SIGMA_NM = 10.0
VARIANTS = ("demo", "no-dagger", "clean", "noisy-expert", "expert-floor", "noisy-floor")
OUT = Path(__file__).resolve().parent / "results" / "transtibial_cloning.json"


def _stochastic_expert(condition: str, seeds: Sequence[int], steps: int,
                       stop_at_fall: bool = True) -> list[Any]:
    """Roll-outs of the Gaussian expert (label = applied = expert + N(0, σ²)), full obs."""
    from replay.systems.transtibial.physics import Walker, WalkerConfig
    from replay.systems.transtibial.protocol import Episode

    out = []
    for seed in seeds:
        w = Walker(WalkerConfig(condition=condition))
        current = w.reset(np.random.default_rng(seed))
        noise = np.random.default_rng([seed, 2])
        obs, act = np.zeros((steps, 17)), np.zeros(steps)
        fsm = np.zeros(steps, dtype=np.int64)
        n, fell = steps, False
        for t in range(steps):
            obs[t] = current
            a = w.expert_ankle_torque() + SIGMA_NM * float(noise.standard_normal())
            info = w.step(a)
            act[t], fsm[t] = info.applied_ankle_nm, info.fsm_state
            if info.fallen and stop_at_fall:
                n, fell = t + 1, True
                break
            current = w.observation()
        out.append(Episode(seed=seed, condition=condition, obs=obs[:n], applied_nm=act[:n],
                           expert_nm=act[:n], fsm=fsm[:n], fell=fell, steps_before_fall=n,
                           distance_m=float(w.data.qpos[0])))
    return out


def _column(bc: Any) -> Any:
    """``obs -> bc.predict(obs)[:, 0]``, the ankle-torque column."""
    return lambda obs: bc.predict(obs)[:, 0]


def run_row(condition: str, oset: str, variants: Sequence[str], log: Any = print) -> dict[str, Any]:
    import learners
    from gaitdata.frames import Frames
    from replay.systems.transtibial.demo import ComparisonConfig
    from replay.systems.transtibial.model import OBSERVATION_NAMES, observation_indices
    from replay.systems.transtibial.protocol import compare, rollout
    from replay.systems.transtibial.record import record_episode

    bc_cfg = {**ComparisonConfig().bc, "seed": 0}
    idx = list(observation_indices(oset))
    names = [OBSERVATION_NAMES[i] for i in idx]
    expert = rollout(None, condition=condition, seeds=EVAL_SEEDS, max_steps=MAX_STEPS)
    out: dict[str, Any] = {}

    def frames_of(eps: Sequence[Any]) -> Any:
        return Frames(X=np.concatenate([e.obs[:, idx] for e in eps]),
                      Y=np.concatenate([e.expert_nm for e in eps]).reshape(-1, 1),
                      x_names=names, y_names=["ankle_r_torque_nm"],
                      episode=np.concatenate([np.full(len(e.obs), k)
                                              for k, e in enumerate(eps)]))

    for v in variants:
        t0 = time.perf_counter()
        if v == "expert-floor":
            other = rollout(None, condition=condition, seeds=FLOOR_SEEDS, max_steps=MAX_STEPS)
            out[v] = {**compare(other, expert), "label_error_nm": None,
                      "steps": [e.steps_before_fall for e in other]}
        elif v == "noisy-floor":
            noisy = _stochastic_expert(condition, EVAL_SEEDS, MAX_STEPS)
            out[v] = {**compare(noisy, expert), "label_error_nm": None,
                      "steps": [e.steps_before_fall for e in noisy]}
        else:
            if v == "noisy-expert":
                demos = _stochastic_expert(condition, DEMO_SEEDS, DEMO_STEPS)
            else:
                sigma = 0.0 if v == "clean" else SIGMA_NM
                demos = [record_episode(condition, s, DEMO_STEPS, action_noise_nm=sigma)
                         for s in DEMO_SEEDS]
            frames = frames_of(demos)
            bc = learners.BehaviourCloning(**bc_cfg).fit(frames)
            if v == "demo":
                runs = rollout(_column(bc), condition=condition,
                               seeds=DEMO_SEEDS, max_steps=DEMO_STEPS, observation_set=oset)
                frames = frames_of([*demos, *runs])
                bc = learners.BehaviourCloning(**bc_cfg).fit(frames)
            il = rollout(_column(bc), condition=condition, seeds=EVAL_SEEDS,
                         max_steps=MAX_STEPS, observation_set=oset)
            err = float(np.mean(np.concatenate([np.abs(e.applied_nm - e.expert_nm) for e in il])))
            out[v] = {**compare(il, expert), "label_error_nm": err,
                      "steps": [e.steps_before_fall for e in il],
                      "demo_falls": sum(e.fell for e in demos), "frames": len(frames.X)}
        out[v]["wall_s"] = round(time.perf_counter() - t0, 1)
        log(f"{condition}/{oset} {v}: {out[v]}")
    return out


def _write(path: Path, text: str) -> None:
    atomic_write(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rows", default="original/full,prosthesis/full")
    p.add_argument("--variants", default=",".join(VARIANTS))
    p.add_argument("--json", type=Path, default=OUT)
    args = p.parse_args(argv)
    import torch

    torch.set_num_threads(1)
    variants = [v for v in args.variants.split(",") if v]
    bad = [v for v in variants if v not in VARIANTS]
    if bad:
        print(f"bench_transtibial_cloning: unknown variants {bad}; expected {VARIANTS}",
              file=sys.stderr)
        return 2
    doc: dict[str, Any] = json.loads(args.json.read_text()) if args.json.exists() else {}
    for row in [r for r in args.rows.split(",") if r]:
        condition, oset = row.split("/")
        doc.setdefault(row, {}).update(run_row(condition, oset, variants,
                                               log=lambda m: print(m, flush=True)))
        text = json.dumps(doc, indent=2, sort_keys=True, allow_nan=False)
        _write(args.json, text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
