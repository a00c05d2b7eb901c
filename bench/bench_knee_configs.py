"""The knee's three configurations closed loop, side by side, with 95 % intervals on every count.

Configurations (``replay.systems.knee_fsm.demo.POLICIES``): ``paper`` — the paper's own, eq. (15)
Bellman-residual evaluation, γ 0.8, Rx diag(10, 1), Ru I, 100 iterations, zero initial policy;
``lstdq`` — the same with LSTD-Q evaluation (a named variant); ``model`` — Q̂ from the identified
increment model, Rx diag(10, 10) (the demo's default, a named variant beyond the paper).

Per configuration:

1. ``run_demo`` with the demo's defaults (training seed 0: 4 sessions, people 0–3, 70 updates of
   7 cycles; validation: the paper's protocol, 3 episodes on person 0, seed 1) — the demo's report,
   with initial and final errors as 20-cycle acclimation averages;
2. the target check: ``validate`` from the whole safe range (spread 1.0, 10 + 30 updates) on
   ``--episodes`` (default 100) people no training session walked, ids 200…299 (the design was
   chosen on 0–3 and 100–129), at seeds fixed before the first run and used by nothing else:
   :data:`TARGET_SEEDS`. Pass count, Clopper–Pearson 95 % interval; the target is a lower
   bound ≥ 0.8.

    nice -n 10 env PYTHONPATH=. .venv/bin/python bench/bench_knee_configs.py --out /tmp/knee-configs
        [--configs paper,lstdq,model] [--episodes 100] [--seeds 20261223] [--json OUT.json]
    PYTHONPATH=. .venv/bin/python bench/bench_knee_configs.py --tables A.json B.json  # merged

Not run by the test suite (minutes per configuration on a shared core).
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

from gaitdata.stats import clopper_pearson
from replay.simulated import validate
from replay.systems.knee_fsm.demo import run_demo
from replay.systems.knee_fsm.problem import PHASES

TARGET_SEEDS = (20261223, 31415926)
"""Seeds of the target check, fixed on 2026-12-23 before the first run of this bench; no test,
no sweep and no design choice used them."""

UNSEEN_FIRST_ID = 200
"""First id of the target cohort (ids 200…200+episodes−1: no training session walked them, and the
design sweeps used 100–129)."""

TARGET_LOWER_BOUND = 0.8


def one_config(
    name: str, out: Path, episodes: int, seeds: tuple[int, ...], reuse: bool = False
) -> dict[str, Any]:
    """The demo (paper protocol) and the target cohort for configuration ``name``; ``reuse``: take
    the demo's policy and report from ``out/name`` when an earlier run left them there."""
    t0 = time.perf_counter()
    saved = out / name / "report" / "report.json"
    if reuse and saved.is_file():
        rj = json.loads(saved.read_text())
        policy_dir = out / name / "policy"
        passed = [bool(ep["passed"]) for ep in rj["episodes"]]
        d = rj["config"]["demo"]
    else:
        res = run_demo(out / name, policy=name, log=lambda _: None)
        policy_dir = res.paths["policy"]
        passed = [bool(v) for v in res.report.episode_passed()]
        d = res.report.config["demo"]
    demo_s = time.perf_counter() - t0
    row: dict[str, Any] = {
        "config": name,
        "demo_s": demo_s,
        "demo_passed": int(sum(passed)),
        "demo_episodes": len(passed),
        "acclimation": d["acclimation_peak_error_vs_paper"]["phases"],
        "update_errors": d["peak_error_vs_paper"],
        "target": [],
    }
    subjects = list(range(UNSEEN_FIRST_ID, UNSEEN_FIRST_ID + episodes))
    for seed in seeds:
        t1 = time.perf_counter()
        rep = validate(
            policy_dir,
            "knee-fsm",
            episodes=episodes,
            updates=10,
            hold_updates=30,
            seed=seed,
            spread=1.0,
            subjects=subjects,
        )
        k = int(sum(rep.episode_passed()))
        failed: dict[str, int] = {}
        by_dim: dict[str, set[int]] = {}
        for g in rep.gates:
            if g.failed_episodes():
                failed[g.name] = len(g.failed_episodes())
            for v in g.violations:
                by_dim.setdefault(f"{g.name}:{v.what}", set()).add(int(v.episode))
        row["target"].append(
            {
                "seed": seed,
                "passed": k,
                "episodes": episodes,
                "interval": clopper_pearson(k, episodes).to_dict(),
                "episodes_failing_per_gate": failed,
                "episodes_failing_per_dimension": {k: len(v) for k, v in sorted(by_dim.items())},
                "elapsed_s": time.perf_counter() - t1,
            }
        )
        took = time.perf_counter() - t1
        print(f"  {name} seed {seed}: {k}/{episodes} ({took:.0f} s)", flush=True)
    k_all = sum(t["passed"] for t in row["target"])
    n_all = sum(t["episodes"] for t in row["target"])
    row["target_pooled"] = {
        "passed": k_all,
        "episodes": n_all,
        "interval": clopper_pearson(k_all, n_all).to_dict(),
    }
    return row


def table(rows: list[dict[str, Any]]) -> str:
    """The markdown tables committed to docs/systems/knee-fsm.md."""
    seeds = [t["seed"] for t in rows[0]["target"]]
    last = UNSEEN_FIRST_ID - 1 + rows[0]["target"][0]["episodes"]
    lines = [
        "| configuration | paper protocol, person 0, 3 episodes | "
        + " | ".join(f"unseen {UNSEEN_FIRST_ID}–{last}, seed {s}" for s in seeds)
        + " | pooled | target (95 % lower bound ≥ 0.8) |",
        "|---|---|" + "---|" * len(seeds) + "---|---|",
    ]
    for r in rows:
        dci = clopper_pearson(r["demo_passed"], r["demo_episodes"])
        demo = f"{r['demo_passed']}/{r['demo_episodes']} [{dci.low:.2f}, {dci.high:.2f}]"
        cells = [f"`{r['config']}`", demo]
        for t in r["target"]:
            iv = t["interval"]
            cells.append(f"{t['passed']}/{t['episodes']} [{iv['low']:.2f}, {iv['high']:.2f}]")
        p = r["target_pooled"]
        iv = p["interval"]
        cells.append(f"{p['passed']}/{p['episodes']} [{iv['low']:.2f}, {iv['high']:.2f}]")
        cells.append("met" if iv["low"] >= TARGET_LOWER_BOUND else "not met")
        lines.append("| " + " | ".join(cells) + " |")
    lines += [
        "",
        "| configuration | initial → final \\|peak error\\| (°), 20-cycle acclimation, mean ± SD: "
        + " / ".join(PHASES)
        + " |",
        "|---|---|",
    ]
    for r in rows:
        a = r["acclimation"]
        parts = [
            f"{a[p]['initial_deg'][0]:.1f} ± {a[p]['initial_deg'][1]:.1f} → "
            f"{a[p]['final_deg'][0]:.2f} ± {a[p]['final_deg'][1]:.2f}"
            for p in PHASES
        ]
        lines.append(f"| `{r['config']}` | " + " / ".join(parts) + " |")
    return "\n".join(lines)


def merge(runs: list[list[dict[str, Any]]]) -> list[dict[str, Any]]:
    """Rows of several runs (``--json`` files) of the same configurations at different target
    seeds: the demo columns from the first, the target seeds concatenated and pooled again."""
    rows = [dict(r) for r in runs[0]]
    for r in rows:
        same = [q for run in runs for q in run if q["config"] == r["config"]]
        r["target"] = [t for q in same for t in q["target"]]
        k = sum(t["passed"] for t in r["target"])
        n = sum(t["episodes"] for t in r["target"])
        iv = clopper_pearson(k, n).to_dict()
        r["target_pooled"] = {"passed": k, "episodes": n, "interval": iv}
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--out", type=Path, help="folder for the three demo runs")
    ap.add_argument(
        "--tables", type=Path, nargs="+", help="only print the tables of these --json files, merged"
    )
    ap.add_argument("--configs", default="paper,lstdq,model")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--seeds", default=",".join(map(str, TARGET_SEEDS[:1])))
    ap.add_argument("--json", type=Path)
    ap.add_argument("--reuse", action="store_true", help="reuse the demo runs found in --out")
    a = ap.parse_args(argv)
    if a.tables:
        print(table(merge([json.loads(p.read_text()) for p in a.tables])))
        return 0
    if a.out is None:
        ap.error("give --out DIR (or --tables JSON...)")
    import torch

    torch.set_num_threads(1)
    seeds = tuple(int(s) for s in a.seeds.split(","))
    a.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for name in a.configs.split(","):
        print(f"{name}:", flush=True)
        rows.append(one_config(name, a.out, a.episodes, seeds, a.reuse))
        if a.json:
            a.json.write_text(json.dumps(rows, indent=1, default=float))
    print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
