"""PPO for the prosthetic ankle over budgets × training seeds × rows (papers/il-vs-rl-…, Figs. 6–7).

The grid (issue 27): budgets 50k, 200k and 1M environment steps; training seeds :data:`SEEDS`
(fixed before the first run); rows = limb condition / observation set. All six rows at 200k; at
50k and 1M the full/original row and ``prosthesis/reduced`` — the row where the paper's RL fell
soonest (Sec. VI-B: 331 steps, the 22-state prosthesis agent; the only prosthesis RL count the
text gives). Variant ``enhanced`` (the paper's method: PPO + GAE + random minibatches + policy
reuse of the imitation policy, :mod:`replay.systems.transtibial.ppo`) is the grid; ``plain``
(no reuse, what ``gait demo il-vs-rl`` trains) can be run on the same cells by name.

Each cell: PPO trained ``budget`` steps on the cell's row with the cell's seed, then evaluated as
the demo does (:func:`~replay.systems.transtibial.protocol.rollout` on the evaluation seeds
10000–10002 for 10,000 steps; :func:`~replay.systems.transtibial.protocol.compare` against the
expert on the same seeds): steps before a fall per episode, falls k / n with a Wilson 95 %
interval, ankle-angle MAE (deg) and torque MAE (N·m) of the mean cycle. The policy reuse fits the
actor on the demo's demonstrations (seeds 0–7, 3,000 steps, DART σ = 10 N·m, the expert's clean
label). Cells of one row and seed selected together share one training run (the smaller budgets
are snapshots of the larger one's run, identical to separate runs: tested).

Resumable: every finished cell is appended to ``bench/results/transtibial_ppo.jsonl`` (the file
is rewritten atomically) and skipped on a rerun. Cells are named
``VARIANT/BUDGET/CONDITION/SET/sSEED`` (e.g. ``enhanced/50k/original/full/s0``); ``--cells`` takes
comma-separated shell patterns over these names.

    nice -n 10 env PYTHONPATH=. .venv/bin/python bench/bench_transtibial_ppo.py \
        --cells 'enhanced/50k/*'
    nice -n 10 env PYTHONPATH=. .venv/bin/python bench/bench_transtibial_ppo.py \
        --cells 'enhanced/200k/*'
    nice -n 10 env PYTHONPATH=. .venv/bin/python bench/bench_transtibial_ppo.py \
        --cells 'enhanced/1M/*'
    nice -n 10 env PYTHONPATH=. .venv/bin/python bench/bench_transtibial_ppo.py \
        --cells 'enhanced/0/*/s0'    # the reused imitation policy before any PPO step
    PYTHONPATH=. .venv/bin/python bench/bench_transtibial_ppo.py --list      # done / not yet run
    PYTHONPATH=. .venv/bin/python bench/bench_transtibial_ppo.py --table     # markdown table

Cost: ~600 env steps/s of PPO training on an idle core (a 1M cell ≈ 30 min idle, far more on a
loaded machine; a 1M run is not resumable mid-way). Not run by the test suite.
"""

from __future__ import annotations

import argparse
import datetime
import fnmatch
import json
import os
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

from gaitdata.stats import wilson
from gaitdata.util import atomic_write

SEEDS = (0, 1, 2)
"""Training seeds, fixed before the first run (seed 0 is the demo's)."""
EVAL_SEEDS = (10_000, 10_001, 10_002)
"""Evaluation seeds: the demo's."""
MAX_STEPS = 10_000
DEMO_SEEDS = tuple(range(8))
DEMO_STEPS = 3000
DEMO_NOISE_NM = 10.0
BUDGETS = {"50k": 50_000, "200k": 200_000, "1M": 1_000_000}
START = {"0": 0}
"""Budget 0, by name only (not in the grid): PPO's starting point, e.g. ``enhanced/0/…`` = the
reused imitation policy before any PPO step."""
ROWS = (("original", "full"), ("original", "reduced"), ("original", "minimal"),
        ("prosthesis", "full"), ("prosthesis", "reduced"), ("prosthesis", "minimal"))
KEY_ROWS = (("original", "full"), ("prosthesis", "reduced"))
"""Rows run at every budget; the others at 200k only."""
VARIANTS = ("enhanced", "plain")
RESULTS = Path(__file__).resolve().parent / "results" / "transtibial_ppo.jsonl"


def cell_name(variant: str, budget: str, condition: str, oset: str, seed: int) -> str:
    return f"{variant}/{budget}/{condition}/{oset}/s{seed}"


def grid(variant: str) -> list[str]:
    """The issue's grid for one variant, 50k cells first, then 200k, then 1M."""
    cells = []
    for budget in BUDGETS:
        rows = ROWS if budget == "200k" else KEY_ROWS
        cells += [cell_name(variant, budget, c, o, s) for c, o in rows for s in SEEDS]
    return cells


def named_cells(variant: str) -> list[str]:
    """Cells that exist by name beyond the grid: budget 0 of every row and seed."""
    return [cell_name(variant, b, c, o, s) for b in START for c, o in ROWS for s in SEEDS]


def load_results(path: Path = RESULTS) -> list[dict[str, Any]]:
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines()
            if line.strip()]


def _append(record: dict[str, Any], path: Path = RESULTS) -> None:
    lines = [json.dumps(r, sort_keys=True) for r in load_results(path)]
    lines.append(json.dumps(record, sort_keys=True, allow_nan=False))
    atomic_write(path, lambda tmp: tmp.write_text("\n".join(lines) + "\n", encoding="utf-8"))


def _commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, check=True, cwd=RESULTS.parent).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def _demonstrations(condition: str, oset: str, cache: dict[str, Any]) -> Any:
    from replay.systems.transtibial.model import observation_indices
    from replay.systems.transtibial.ppo import Demonstrations
    from replay.systems.transtibial.record import record_episode

    if condition not in cache:
        cache[condition] = [record_episode(condition, s, DEMO_STEPS, action_noise_nm=DEMO_NOISE_NM)
                            for s in DEMO_SEEDS]
    idx = list(observation_indices(oset))
    eps = cache[condition]
    return Demonstrations(obs=np.concatenate([e.obs[:, idx] for e in eps]),
                          torque_nm=np.concatenate([e.expert_nm for e in eps]))


def run_chain(variant: str, condition: str, oset: str, seed: int, budgets: Sequence[str],
              refs: dict[str, Any], demos: dict[str, Any], log: Any = print) -> None:
    """Train once to the largest of ``budgets``; evaluate and record every budget on the way."""
    from replay.systems.transtibial.model import observation_indices
    from replay.systems.transtibial.ppo import PPOConfig, PPOPolicy, train_ppo
    from replay.systems.transtibial.protocol import compare, rollout

    if condition not in refs:
        refs[condition] = rollout(None, condition=condition, seeds=EVAL_SEEDS,
                                  max_steps=MAX_STEPS)
    every = {**START, **BUDGETS}
    if "0" in budgets and len(budgets) > 1:
        run_chain(variant, condition, oset, seed, ["0"], refs, demos, log)
        budgets = [b for b in budgets if b != "0"]
    steps = sorted(every[b] for b in budgets)
    names = {every[b]: b for b in budgets}
    cfg = PPOConfig(timesteps=steps[-1], variant=variant)
    t0 = time.perf_counter()
    clock = {"train_s": 0.0, "last": t0}

    def record(budget: int, policy: PPOPolicy) -> None:
        t1 = time.perf_counter()
        clock["train_s"] += t1 - clock["last"]
        eps = rollout(policy, condition=condition, seeds=EVAL_SEEDS, max_steps=MAX_STEPS,
                      observation_set=oset)
        m = compare(eps, refs[condition])
        t2 = time.perf_counter()
        falls = sum(e.fell for e in eps)
        ci = wilson(falls, len(eps))
        rec = {
            "cell": cell_name(variant, names[budget], condition, oset, seed),
            "variant": variant, "budget_steps": budget, "trained_steps": policy.timesteps,
            "condition": condition, "observation_set": oset,
            "obs_dim": len(observation_indices(oset)), "seed": seed,
            "eval_seeds": list(EVAL_SEEDS), "max_steps": MAX_STEPS,
            "steps_before_fall": [e.steps_before_fall for e in eps],
            "fell": [e.fell for e in eps], "falls": falls, "episodes": len(eps),
            "falls_wilson95": [round(ci.low, 4), round(ci.high, 4)],
            "mean_steps_before_fall": float(np.mean([e.steps_before_fall for e in eps])),
            "angle_mae_deg": m["angle_mae_deg"], "torque_mae_nm": m["torque_mae_nm"],
            "training_episodes": policy.training_episodes,
            "train_s": round(clock["train_s"], 1), "eval_s": round(t2 - t1, 1),
            "loadavg_1min": round(os.getloadavg()[0], 2), "commit": _commit(),
            "finished_utc": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        }
        _append(rec)
        log(f"{rec['cell']}: steps {rec['steps_before_fall']}, falls {falls}/{len(eps)} "
            f"[{ci.low:.2f}, {ci.high:.2f}], angle MAE {m['angle_mae_deg']}, torque MAE "
            f"{m['torque_mae_nm']}; train {rec['train_s']} s, eval {rec['eval_s']} s, "
            f"load {rec['loadavg_1min']}")
        clock["last"] = time.perf_counter()

    demo = _demonstrations(condition, oset, demos) if variant == "enhanced" else None
    final = train_ppo(condition, oset, cfg, seed=seed, demonstrations=demo,
                      snapshots=steps[:-1], on_snapshot=record)
    record(steps[-1], final)


def _table(results: list[dict[str, Any]]) -> str:
    """Markdown: one line per cell (budget × row × seed), then per budget × row over seeds."""
    order = {c: i for i, c in enumerate(named_cells("enhanced") + grid("enhanced")
                                         + named_cells("plain") + grid("plain"))}
    rs = sorted(results, key=lambda r: order.get(r["cell"], 10**6))
    out = ["| variant | budget | condition / set (dims) | seed "
           "| steps before a fall (3 eval seeds) | falls (Wilson 95 %) | angle MAE | torque MAE "
           "| train s (load) |",
           "|---|---|---|---|---|---|---|---|---|"]
    for r in rs:
        a, t = r["angle_mae_deg"], r["torque_mae_nm"]
        out.append(
            f"| {r['variant']} | {r['cell'].split('/')[1]} | {r['condition']} / "
            f"{r['observation_set']} ({r['obs_dim']}) | {r['seed']} | "
            f"{', '.join(str(s) for s in r['steps_before_fall'])} | {r['falls']}/{r['episodes']} "
            f"[{r['falls_wilson95'][0]:.2f}, {r['falls_wilson95'][1]:.2f}] | "
            f"{'—' if a is None else f'{a:.1f}°'} | {'—' if t is None else f'{t:.1f} N·m'} | "
            f"{r['train_s']:.0f} ({r['loadavg_1min']:.1f}) |")
    out += ["", "| variant | budget | condition / set | seeds | mean steps before a fall | "
            "falls / episodes (Wilson 95 %) | angle MAE mean (range) | torque MAE mean (range) |",
            "|---|---|---|---|---|---|---|---|"]
    groups: dict[tuple[str, str, str, str], list[dict[str, Any]]] = {}
    for r in rs:
        v, b, c, o, _ = r["cell"].split("/")
        groups.setdefault((v, b, c, o), []).append(r)
    for (v, b, c, o), g in groups.items():
        k, n = sum(r["falls"] for r in g), sum(r["episodes"] for r in g)
        ci = wilson(k, n)
        steps = np.mean([s for r in g for s in r["steps_before_fall"]])

        def rng(key: str, unit: str, rows: list[dict[str, Any]] = g) -> str:
            vals = [r[key] for r in rows if r[key] is not None]
            if not vals:
                return "—"
            return f"{np.mean(vals):.1f}{unit} ({min(vals):.1f}–{max(vals):.1f})"

        out.append(f"| {v} | {b} | {c} / {o} | {len(g)} | {steps:.0f} | {k}/{n} "
                   f"[{ci.low:.2f}, {ci.high:.2f}] | {rng('angle_mae_deg', '°')} | "
                   f"{rng('torque_mae_nm', ' N·m')} |")
    return "\n".join(out)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cells", default="enhanced/*",
                   help="comma-separated patterns over cell names (default: the enhanced grid)")
    p.add_argument("--list", action="store_true", help="list the grid: done / not yet run")
    p.add_argument("--table", action="store_true", help="print the results as markdown")
    args = p.parse_args(argv)
    import torch

    torch.set_num_threads(1)
    results = load_results()
    done = {r["cell"] for r in results}
    every = grid("enhanced") + grid("plain") + named_cells("enhanced") + named_cells("plain")
    pats = [s.strip() for s in args.cells.split(",") if s.strip()]
    chosen = [c for c in every if any(fnmatch.fnmatchcase(c, pat) for pat in pats)]
    if args.table:
        print(_table(results))
        return 0
    if args.list:
        for c in chosen:
            print(f"{'done' if c in done else 'not yet run'}\t{c}")
        return 0
    if not chosen:
        print(f"bench_transtibial_ppo: no cell matches {args.cells!r}; names look like "
              f"{every[0]}", file=sys.stderr)
        return 2
    todo = [c for c in chosen if c not in done]
    print(f"{len(chosen)} cells chosen, {len(chosen) - len(todo)} already done, "
          f"{len(todo)} to run", flush=True)
    chains: dict[tuple[str, str, str, int], list[str]] = {}
    for c in todo:
        v, b, cond, o, s_name = c.split("/")
        chains.setdefault((v, cond, o, int(s_name[1:])), []).append(b)
    refs: dict[str, Any] = {}
    demos: dict[str, Any] = {}
    for (v, cond, o, s), budgets in chains.items():
        run_chain(v, cond, o, s, budgets, refs, demos, log=lambda m: print(m, flush=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
