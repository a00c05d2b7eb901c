"""Sweep of a knee policy from the whole safe range: how many episodes pass every gate, and why not.

The check of issue "the paper's result from the paper's starting errors": from ``--spread 1.0``
(initial impedances anywhere in the safe range), 30 episodes, ``--updates 10 --hold-updates 30``,
count the episodes that pass every gate on the training subject (``--subject 0``, the paper's
protocol) and on simulated subjects the policy never saw (ids 100…129), and classify every failure
by gate and dimension with the measured values. Seeds default to ones the tests do not use.

    PYTHONPATH=. .venv/bin/python bench/bench_knee_sweep.py POLICY_DIR [--episodes 30]
        [--seed 4242] [--json OUT.json]
    PYTHONPATH=. .venv/bin/python bench/bench_knee_sweep.py --demo DIR   # run `gait demo` first

Not run by the test suite (it takes minutes on a shared core).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

from replay.simulated import validate
from replay.systems.knee_fsm.demo import PAPER_FINAL_PEAK_ERROR_DEG, PAPER_INITIAL_PEAK_ERROR_DEG
from replay.systems.knee_fsm.problem import PHASES

DEFAULT_SEED = 4242
UNSEEN_FIRST_ID = 100

_PAPER_INITIAL_DEG = PAPER_INITIAL_PEAK_ERROR_DEG
_PAPER_FINAL_DEG = PAPER_FINAL_PEAK_ERROR_DEG


def classify(rep: Any) -> dict[str, Any]:
    """Per failing episode: its gates, the dimensions and the first breach of each."""
    d = rep.to_dict(max_violations=None)
    fails: list[dict[str, Any]] = []
    by_gate: Counter[str] = Counter()
    by_dim: Counter[str] = Counter()
    for ep in d["episodes"]:
        if ep["passed"]:
            continue
        e = ep["episode"]
        item: dict[str, Any] = {
            "episode": e,
            "subject": ep["subject"],
            "initial_max_peak_error_deg": ep.get("initial_max_peak_error_deg"),
            "updates_to_converge": ep["updates_to_converge"],
            "gates": {},
        }
        for g in rep.gates:
            vs = [v for v in g.violations if v.episode == e]
            if not vs:
                continue
            by_gate[g.name] += 1
            dims: dict[str, Any] = {}
            for v in vs:
                by_dim[f"{g.name}:{v.what}"] += 1
                w = dims.setdefault(
                    v.what,
                    {
                        "n": 0,
                        "value": v.value,
                        "limit": v.limit,
                        "update": v.update,
                        "message": v.message,
                    },
                )
                w["n"] += 1
            item["gates"][g.name] = dims
        fails.append(item)
    return {"failures": fails, "episodes_by_gate": dict(by_gate), "violations_by_dim": dict(by_dim)}


def phase_stats(rep: Any) -> dict[str, Any]:
    """Initial / final |peak error| (°) and |duration error| (%) per phase, mean ± sd and max."""
    st = rep.trajectories.state  # (E, U+1, 8)
    out: dict[str, Any] = {}
    for i, p in enumerate(PHASES):
        pk0, pkf = np.degrees(np.abs(st[:, 0, 2 * i])), np.degrees(np.abs(st[:, -1, 2 * i]))
        du0, duf = 100 * np.abs(st[:, 0, 2 * i + 1]), 100 * np.abs(st[:, -1, 2 * i + 1])
        out[p] = {
            "initial_peak_deg": [
                float(np.nanmean(pk0)),
                float(np.nanstd(pk0)),
                float(np.nanmax(pk0)),
            ],
            "final_peak_deg": [
                float(np.nanmean(pkf)),
                float(np.nanstd(pkf)),
                float(np.nanmax(pkf)),
            ],
            "initial_duration_pct": [float(np.nanmean(du0)), float(np.nanmax(du0))],
            "final_duration_pct": [float(np.nanmean(duf)), float(np.nanmax(duf))],
        }
    conv = rep.updates_to_converge()
    ok = conv[conv >= 0]
    out["updates_to_band"] = {
        "median": float(np.median(ok)) if ok.size else None,
        "max": int(ok.max()) if ok.size else None,
        "never": int((conv < 0).sum()),
    }
    init_max = np.degrees(np.nanmax(np.abs(st[:, 0, 0::2]), axis=1))
    out["initial_max_peak_deg"] = {
        "median": float(np.median(init_max)),
        "max": float(init_max.max()),
    }
    return out


def sweep(
    policy: Any, *, episodes: int, seed: int, spread: float, updates: int, hold_updates: int
) -> dict[str, Any]:
    """Both cohorts: the training subject (0) repeated, and unseen ids 100…100+episodes−1."""
    res: dict[str, Any] = {}
    for name, subjects in (
        ("training_subject", [0] * episodes),
        ("unseen_subjects", list(range(UNSEEN_FIRST_ID, UNSEEN_FIRST_ID + episodes))),
    ):
        t0 = time.perf_counter()
        rep = validate(
            policy,
            "knee-fsm",
            episodes=episodes,
            updates=updates,
            hold_updates=hold_updates,
            seed=seed,
            spread=spread,
            subjects=subjects,
        )
        res[name] = {
            "passed": int(sum(rep.episode_passed())),
            "episodes": episodes,
            "subjects": [subjects[0], subjects[-1]],
            "stats": phase_stats(rep),
            **classify(rep),
            "elapsed_s": time.perf_counter() - t0,
        }
    return res


def _print(res: dict[str, Any]) -> None:
    for name, r in res.items():
        print(f"{name}: {r['passed']}/{r['episodes']} pass every gate ({r['elapsed_s']:.0f} s)")
        print(f"  episodes failing per gate: {r['episodes_by_gate']}")
        print(f"  violations per gate:dimension: {r['violations_by_dim']}")
        s = r["stats"]
        print(
            f"  initial max |peak error| median {s['initial_max_peak_deg']['median']:.1f}°, "
            f"max {s['initial_max_peak_deg']['max']:.1f}°; updates to band {s['updates_to_band']}"
        )
        for p in PHASES:
            q = s[p]
            a, b = _PAPER_INITIAL_DEG[p], _PAPER_FINAL_DEG[p]
            print(
                f"  {p}: |peak| {q['initial_peak_deg'][0]:.2f} ± {q['initial_peak_deg'][1]:.2f}° "
                f"(max {q['initial_peak_deg'][2]:.1f}) -> {q['final_peak_deg'][0]:.2f} ± "
                f"{q['final_peak_deg'][1]:.2f}° (max {q['final_peak_deg'][2]:.2f}); paper "
                f"{a[0]} ± {a[1]} -> {b[0]} ± {b[1]}; |dur| final max "
                f"{q['final_duration_pct'][1]:.2f} %"
            )
        for f in r["failures"]:
            parts = []
            for g, dims in f["gates"].items():
                for what, w in dims.items():
                    parts.append(f"{g}:{what} x{w['n']} ({w['message']})")
            print(
                f"  FAIL ep {f['episode']} subj {f['subject']} "
                f"init {f['initial_max_peak_error_deg']:.1f}° "
                f"conv {f['updates_to_converge']}: " + "; ".join(parts)
            )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("policy", nargs="?", help="policy artifact directory")
    ap.add_argument("--demo", type=Path, help="run the demo into this folder and sweep its policy")
    ap.add_argument("--episodes", type=int, default=30)
    ap.add_argument("--seed", type=int, default=DEFAULT_SEED)
    ap.add_argument("--spread", type=float, default=1.0)
    ap.add_argument("--updates", type=int, default=10)
    ap.add_argument("--hold-updates", type=int, default=30)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    import torch

    torch.set_num_threads(1)
    policy: Any = a.policy
    if a.demo is not None:
        from replay.systems.knee_fsm.demo import run_demo

        t0 = time.perf_counter()
        run_demo(a.demo, log=print)
        print(f"demo wall time {time.perf_counter() - t0:.1f} s")
        policy = a.demo / "policy"
    if policy is None:
        ap.error("give a POLICY directory or --demo DIR")
    res = sweep(
        policy,
        episodes=a.episodes,
        seed=a.seed,
        spread=a.spread,
        updates=a.updates,
        hold_updates=a.hold_updates,
    )
    _print(res)
    if a.json:
        a.json.write_text(json.dumps(res, indent=1, default=float))
    target = {"training_subject": 27, "unseen_subjects": 24}
    ok = all(res[k]["passed"] * 30 >= target[k] * a.episodes for k in target)
    print(f"target (>= 27/30 training subject, >= 24/30 unseen): {'MET' if ok else 'NOT MET'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
