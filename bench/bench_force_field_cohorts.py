"""Attribution of the force-field BO-vs-greedy result: what the subject model lets an optimiser
gain, and how β and the number of trials move it (docs/systems/force-field.md, "Why").

Runs on the default population (engagement an inverted U in λ), seed fixed before the first run
(``--seed``, default 0), the cohorts of ``gait demo force-field`` (the same ids):

- ``bounds``: every person trained at fixed λ through the 21 trials: λ = λ_c (their engagement
  peak: the best any optimiser could do for learning) and λ at the bound farthest from λ_c (the
  worst); the TE change of the two bounds the between-group effect this subject model can give;
- ``beta``: the demo's BO-vs-greedy study at β = 1000 J/m (TE ×10 in J) instead of 100;
- ``trials``: the study with 6 + 45 training trials instead of 6 + 15.

    nice -n 10 .venv/bin/python bench/bench_force_field_cohorts.py [--cohorts 5] [--subjects 10]
        [--only bounds,beta,trials] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import replace
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

from replay.systems.force_field.physics import LAMBDA_RANGE, ForceFieldBatch, ForceFieldConfig
from replay.systems.force_field.physics import Subjects as People
from replay.systems.force_field.protocol import ProtocolConfig
from replay.systems.force_field.study import change_ci, draw_cohorts, run_study


def bounds(seed: int, cohorts: int, n: int, n_training: int = 21) -> dict[str, Any]:
    """TE / EG change of every cohort person trained at λ_c and at the farthest bound."""
    ids = np.concatenate([np.concatenate([c["bo"], c["greedy"]])
                          for c in draw_cohorts(seed, cohorts, n)])
    cfg = ForceFieldConfig()
    people = People.sample(ids.size, seed, cfg, ids=ids)
    far = np.where(people.challenge - LAMBDA_RANGE[0] > LAMBDA_RANGE[1] - people.challenge,
                   LAMBDA_RANGE[0], LAMBDA_RANGE[1])
    out: dict[str, Any] = {}
    for name, lam in (("at_challenge", people.challenge), ("farthest_bound", far)):
        sim = ForceFieldBatch(people, seed=seed, config=cfg)
        sim.run_trial(None)  # familiarisation
        pre = [sim.run_trial(None) for _ in range(3)]
        eng = [sim.run_trial(lam).engagement for _ in range(n_training)]
        post = [sim.run_trial(None) for _ in range(3)]
        te0 = np.mean([r.te_m for r in pre], 0)
        te1 = np.mean([r.te_m for r in post], 0)
        eg0 = np.mean([r.eg_j for r in pre], 0)
        eg1 = np.mean([r.eg_j for r in post], 0)
        out[name] = {
            "n": int(ids.size),
            "te_change_pct": float(100 * (te1.mean() - te0.mean()) / te0.mean()),
            "te_change_ci95": list(change_ci(te0, te1, seed=seed)),
            "eg_change_pct": float(100 * (eg1.mean() - eg0.mean()) / eg0.mean()),
            "eg_change_ci95": list(change_ci(eg0, eg1, seed=seed + 1)),
            "engagement_mean": float(np.mean(eng)),
        }
    return out


def study(seed: int, cohorts: int, n: int, *, config: ForceFieldConfig,
          proto: ProtocolConfig) -> dict[str, Any]:
    """The demo's study on the default population only; group changes pooled and per cohort."""
    from replay.systems.force_field import study_report

    res = run_study(seed, n_cohorts=cohorts, n_per_group=n, config=config, proto=proto,
                    populations={"inverted_u": 1.0})
    doc = study_report.summary(res, meta={}, n_initial=proto.n_initial)
    pooled = doc["pooled"]
    return {
        "pooled": {g: {k: pooled["groups"][g][k] for k in (
            "te_change_pct", "te_change_ci95", "eg_change_pct", "eg_change_ci95",
            "regret_mean", "engagement_mean", "skill_gain_mean")} for g in ("bo", "greedy")},
        "p_te_post_pooled": pooled["between_groups"]["p_te_post"],
        "cohort_distribution": doc["cohort_distribution"],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cohorts", type=int, default=5)
    ap.add_argument("--subjects", type=int, default=10)
    ap.add_argument("--only", default="bounds,beta,trials")
    ap.add_argument("--json", default="")
    a = ap.parse_args()
    grid = ProtocolConfig(grid_points=10, grid_repeats=6)
    doc: dict[str, Any] = {"seed": a.seed, "cohorts": a.cohorts, "subjects": a.subjects}
    for part in a.only.split(","):
        t0 = time.perf_counter()
        if part == "bounds":
            doc[part] = bounds(a.seed, a.cohorts, a.subjects)
        elif part == "beta":
            doc[part] = study(a.seed, a.cohorts, a.subjects,
                              config=ForceFieldConfig(beta_j_per_m=1000.0), proto=grid)
        elif part == "trials":
            doc[part] = study(a.seed, a.cohorts, a.subjects, config=ForceFieldConfig(),
                              proto=replace(grid, n_optimised=45))
        else:
            raise SystemExit(f"unknown part {part!r}: expected bounds, beta, trials")
        print(f"{part}: {time.perf_counter() - t0:.0f} s")
        print(json.dumps(doc[part], indent=1))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(doc, f, indent=1)


if __name__ == "__main__":
    main()
