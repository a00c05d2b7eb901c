"""Benchmark: learners.BayesianOptimizer against scikit-optimize ``gp_minimize(acq_func="PI")``.

Both run the paper's protocol — 6 initial + 15 acquisition-driven trials (21 in all) on the
box [0.1, 1.0] — on the same random noisy objectives (:func:`learners.objectives.bump_objective`;
seeds from 10,000 up, which no test uses) with the same noise draws. Reported side by side:
mean (and median) regret f(x_rec) − f_min of the recommendation after 21 trials, the fraction of
runs with regret > 0.1 ("stuck" on a decoy minimum), and wall time per run.

- ours: ``BayesianOptimizer(acquisition="pi", xi=0, incumbent="observed")``, ``recommend()``
  (the GP posterior mean's minimum) and ``recommend(kind="observed")``;
- skopt: ``gp_minimize(..., acq_func="PI", n_calls=21, n_initial_points=6, random_state=seed)``
  (its defaults otherwise: Matérn 5/2 + white noise, ξ = 0.01); ``res.x`` (its best observation)
  and ``expected_minimum(res)`` (its model's minimum, not timed).

``--incumbents`` also runs our PI with both incumbent rules and ξ ∈ {0, 0.05} (docs/design-notes),
and with the GP length-scale lower bound at scikit-optimize's 0.01 instead of our 0.05.
BLAS is pinned to one thread for the whole process (both sides), as on the project's CI.

    .venv/bin/python bench/bench_bo.py [--seeds 60] [--noise 0.1] [--incumbents]
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import time
import warnings
from typing import Any

import numpy as np

from learners import BayesianOptimizer
from learners.objectives import BumpObjective, bump_objective

BOUNDS = (0.1, 1.0)
STUCK = 0.1


def run_ours(obj: BumpObjective, seed: int, **cfg: Any) -> tuple[float, float, float]:
    rng = np.random.default_rng([seed, 1])
    t = time.perf_counter()
    opt = BayesianOptimizer(bounds=[BOUNDS], n_initial=6, acquisition="pi", seed=seed, **cfg)
    for _ in range(21):
        x = opt.ask()
        opt.tell(x, obj.sample(float(x[0]), rng))
    rec = opt.recommend()
    wall = time.perf_counter() - t
    return obj.regret(float(rec[0])), obj.regret(float(opt.recommend(kind="observed")[0])), wall


def run_skopt(obj: BumpObjective, seed: int) -> tuple[float, float, float]:
    from skopt import gp_minimize
    from skopt.utils import expected_minimum

    rng = np.random.default_rng([seed, 1])
    t = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = gp_minimize(lambda x: obj.sample(float(x[0]), rng), [BOUNDS], acq_func="PI",
                          n_calls=21, n_initial_points=6, random_state=seed)
    wall = time.perf_counter() - t
    x_model, _ = expected_minimum(res, random_state=seed)
    return obj.regret(float(res.x[0])), obj.regret(float(x_model[0])), wall


def _row(name: str, regrets: list[float], walls: list[float] | None) -> str:
    r = np.asarray(regrets)
    w = f"{np.mean(walls):8.3f}" if walls else "       -"
    return (f"{name:<44} {r.mean():8.4f} {np.median(r):8.4f} {np.mean(r > STUCK):7.0%} {w}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=60)
    ap.add_argument("--first-seed", type=int, default=10_000)
    ap.add_argument("--noise", type=float, default=0.1)
    ap.add_argument("--incumbents", action="store_true")
    ap.add_argument("--no-skopt", action="store_true")
    a = ap.parse_args()
    seeds = range(a.first_seed, a.first_seed + a.seeds)
    objs = {s: bump_objective(s, low=BOUNDS[0], high=BOUNDS[1], noise=a.noise) for s in seeds}
    # warm up imports on both sides (not timed)
    run_ours(objs[a.first_seed], 0)
    if not a.no_skopt:
        run_skopt(objs[a.first_seed], 0)
    res: dict[str, tuple[list[float], list[float] | None]] = {}

    def add(name: str, regret: float, wall: float | None) -> None:
        r, w = res.setdefault(name, ([], [] if wall is not None else None))
        r.append(regret)
        if w is not None and wall is not None:
            w.append(wall)

    for s in seeds:
        rm, ro, w = run_ours(objs[s], s)
        add("ours PI recommend() (GP mean minimum)", rm, w)
        add("ours PI recommend(kind='observed')", ro, None)
        if not a.no_skopt:
            so, sm, ws = run_skopt(objs[s], s)
            add("skopt PI res.x (best observation)", so, ws)
            add("skopt PI expected_minimum (model)", sm, None)
        if a.incumbents:
            for inc in ("observed", "posterior_mean"):
                for xi in (0.0, 0.05):
                    r, _, w = run_ours(objs[s], s, incumbent=inc, xi=xi)
                    add(f"ours PI incumbent={inc}, xi={xi:g}", r, w)
            r, _, w = run_ours(objs[s], s, min_length_scale=0.01)
            add("ours PI min_length_scale=0.01 (skopt's)", r, w)
    print(f"{a.seeds} objectives (seeds {a.first_seed}..{a.first_seed + a.seeds - 1}), noise "
          f"sd {a.noise:g}, 6 + 15 trials on [{BOUNDS[0]}, {BOUNDS[1]}]")
    print(f"{'optimiser / recommendation':<44} {'mean':>8} {'median':>8} {'stuck':>7} "
          f"{'s/run':>8}")
    for name, (r, w) in res.items():
        print(_row(name, r, w))
    if not a.no_skopt:
        ours_w = np.mean(res["ours PI recommend() (GP mean minimum)"][1] or [np.nan])
        sk_w = np.mean(res["skopt PI res.x (best observation)"][1] or [np.nan])
        ours_r = np.mean(res["ours PI recommend() (GP mean minimum)"][0])
        sk_r = np.mean(res["skopt PI res.x (best observation)"][0])
        sk_m = np.mean(res["skopt PI expected_minimum (model)"][0])
        print(f"regret ratio ours/skopt: {ours_r / sk_r:.2f} (vs res.x), "
              f"{ours_r / sk_m:.2f} (vs expected_minimum); wall-time ratio ours/skopt: "
              f"{ours_w / sk_w:.3f} (target <= 0.2)")


if __name__ == "__main__":
    main()
