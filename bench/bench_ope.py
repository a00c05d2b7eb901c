"""Validation of off-policy evaluation (gaitdata.stats.ope) on the ankle-aan simulator; vs d3rlpy.

The system: the assist-as-needed ankle orthosis of papers/rl-aan-gait-training-adhdp.txt; a step
is a stride, the state S = [e_φ, e_p, e_rms] (eq. 5), the action the force-field width d (rad,
eq. 1), the cost r(S) of eq. 6 of the *next* stride (the problem's ``stride_cost``). Every simulated
person walks the ramp-up and a baseline in transparent mode, gets the eq. 4 target, then walks
``--horizon`` assisted strides, the first at d = 8°.

- Logged data: ``--replicates`` × ``--people`` simulated people (ids 0 …), the logging policy
  d ~ N(8°, 3²) per stride, state-independent, its log-density recorded (known logging policy).
- Policies of graded quality: Gaussian widths d ~ N(d_k, 1.5²), d_k = 4°, 6°, 8°, 10°, 12°.
- Ground truth: each policy in closed loop on the *same* people with the same simulator seed (so
  the same baseline walks and initial state), the discounted cost Σ_{t<H} γ^t r_{t+1} per person,
  averaged over the people of a replicate; its Monte-Carlo standard error is reported.
- Estimates: FQE (poly2 features), PDIS and DR (and the self-normalised variants WPDIS, WDR) with
  95 % percentile-bootstrap intervals over the
  episodes of each replicate (:func:`gaitdata.stats.evaluate_policy`, 200 resamples, seed 0).
- Measured: coverage of the true value by each estimator's interval over replicates × policies
  (with the Clopper–Pearson interval of the coverage), Spearman rank correlation of each
  estimator's values with the truth's over the policies (every people-group), and bias.
- FQE against d3rlpy's FQE (2.8.1, its defaults but gamma, 10 000 steps, lr 3e-4, standardised
  observations) on all logged data for the deterministic width 8°: both values, our bootstrap
  interval, and the fit wall times (ours: one fit; also with the 200 bootstrap refits).

Seeds fixed before the first run: simulator seed ``--seed`` (0), logging-policy draws
default_rng(1), target draws default_rng(2 + k), bootstrap seed 0, d3rlpy.seed(0).
d3rlpy goes into a side folder as in bench/bench_bc.py::

    pip install --no-deps --target .bench-deps d3rlpy==2.8.1 gym==0.26.2 gym-notices==0.1.0 \
        colorama==0.4.6 dataclasses-json==0.6.7 "marshmallow<4" structlog typing-inspect
    PYTHONPATH=$PWD:$PWD/.bench-deps nice -n 10 .venv/bin/python bench/bench_ope.py

    options: [--people 40] [--replicates 10] [--horizon 20] [--gamma 0.7] [--d3rlpy-steps 10000]
             [--no-d3rlpy] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import math
import time
from typing import Any

import numpy as np
import torch

from gaitdata.stats import SPRT, GaussianPolicy, Transitions, clopper_pearson, evaluate_policy
from gaitdata.stats.ope import fqe

DEG = math.pi / 180
D0 = 8 * DEG
D_MIN, D_MAX = 0.1 * DEG, 20 * DEG
SIGMA_B = 3 * DEG
SIGMA_T = 1.5 * DEG
WIDTHS_DEG = (4.0, 6.0, 8.0, 10.0, 12.0)


class _Controller:
    """Per walker: the width for the next stride drawn from N(mean, sd²) (clipped), recording the
    stride states and costs and the log-density of each drawn width."""

    def __init__(self, n: int, mean: float, sd: float, rng: np.random.Generator) -> None:
        self.mean, self.sd, self.rng = mean, sd, rng
        self.states: list[list[np.ndarray]] = [[] for _ in range(n)]
        self.costs: list[list[float]] = [[] for _ in range(n)]
        self.d: list[list[float]] = [[] for _ in range(n)]
        self.logp: list[list[float]] = [[] for _ in range(n)]

    def start(self, i: int) -> float:
        return D0

    def stride(self, i: int, state: np.ndarray, cost: float) -> float:
        self.states[i].append(np.asarray(state, dtype=np.float64).copy())
        self.costs[i].append(float(cost))
        if self.sd == 0:
            d = self.mean
            lp = 0.0
        else:
            d = float(self.rng.normal(self.mean, self.sd))
            z = (d - self.mean) / self.sd
            lp = -0.5 * z * z - math.log(self.sd * math.sqrt(2 * math.pi))
        d = min(max(d, D_MIN), D_MAX)
        self.d[i].append(d)
        self.logp[i].append(lp)
        return d


def walk(n_people: int, seed: int, mean: float, sd: float, horizon: int,
         rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Every person's first ``horizon`` assisted decisions: obs (E, H, 3) = S_t, act (E, H) the
    width chosen after S_t, cost (E, H) = r(S_{t+1}), logp (E, H)."""
    from replay.systems.ankle_aan.physics import AnkleAANBatch, AnkleSimConfig, natural_pattern

    sim = AnkleAANBatch(n_people, seed=seed, config=AnkleSimConfig(),
                        subjects=list(range(n_people)))
    sim.walk(8.0)
    base = sim.walk(8.0)
    first = base.n_samples // 2
    sim.set_target(np.stack([natural_pattern(base.phase_rad[i], base.theta_rad[i], first)
                             for i in range(n_people)]))
    ctl = _Controller(n_people, mean, sd, rng)
    sim.walk((horizon + 4) * sim.config.stride_s * 1.3, assist=True, controller=ctl)
    short = [i for i in range(n_people) if len(ctl.states[i]) < horizon + 1]
    if short:
        raise RuntimeError(f"people {short} walked fewer than {horizon + 1} strides")
    obs = np.array([ctl.states[i][:horizon] for i in range(n_people)])
    act = np.array([ctl.d[i][:horizon] for i in range(n_people)])
    cost = np.array([ctl.costs[i][1:horizon + 1] for i in range(n_people)])
    logp = np.array([ctl.logp[i][:horizon] for i in range(n_people)])
    return {"obs": obs, "act": act, "cost": cost, "logp": logp}


def transitions(w: dict[str, np.ndarray], people: np.ndarray) -> Transitions:
    e, h = len(people), w["obs"].shape[1]
    return Transitions(
        w["obs"][people].reshape(e * h, 3), w["act"][people].reshape(e * h, 1),
        w["cost"][people].reshape(-1), np.repeat(np.arange(e), h),
        behaviour_log_prob=w["logp"][people].reshape(-1),
    )


def discounted(cost: np.ndarray, gamma: float) -> np.ndarray:
    return np.asarray(cost @ (gamma ** np.arange(cost.shape[1])))


def spearman(a: list[float], b: list[float]) -> float:
    from scipy.stats import spearmanr

    return float(spearmanr(a, b).statistic)


def d3rlpy_fqe(t: Transitions, d_const: float, gamma: float, steps: int) -> dict[str, Any]:
    import d3rlpy
    from d3rlpy.logging import NoopAdapterFactory

    d3rlpy.seed(0)
    timeouts = np.zeros(len(t.obs))
    timeouts[np.flatnonzero(np.diff(t.episode))] = 1.0
    timeouts[-1] = 1.0
    data = d3rlpy.dataset.MDPDataset(t.obs.astype(np.float32), t.act.astype(np.float32),
                                     (-t.cost).astype(np.float32), np.zeros(len(t.obs)),
                                     timeouts=timeouts)
    algo = d3rlpy.algos.BCConfig().create(device="cpu")
    algo.build_with_dataset(data)
    assert algo.impl is not None

    def constant(x: torch.Tensor) -> torch.Tensor:
        return torch.full((x.shape[0], 1), float(d_const), dtype=torch.float32)

    algo.impl.predict_best_action = constant  # the evaluated policy: d = d_const everywhere
    fqe_algo = d3rlpy.ope.FQE(algo=algo, config=d3rlpy.ope.FQEConfig(
        gamma=gamma, learning_rate=3e-4,
        observation_scaler=d3rlpy.preprocessing.StandardObservationScaler(),
    ), device="cpu")
    fqe_algo.build_with_dataset(data)
    t0 = time.perf_counter()
    fqe_algo.fit(data, n_steps=steps, n_steps_per_epoch=steps, logger_adapter=NoopAdapterFactory(),
                 show_progress=False, save_interval=10**9)
    wall = time.perf_counter() - t0
    s0 = t.obs[t.starts].astype(np.float32)
    q = fqe_algo.predict_value(s0, np.full((len(s0), 1), d_const, dtype=np.float32))
    return {"value": float(-np.mean(q)), "wall_s": wall, "steps": steps}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--people", type=int, default=40)
    ap.add_argument("--replicates", type=int, default=10)
    ap.add_argument("--horizon", type=int, default=20)
    ap.add_argument("--gamma", type=float, default=0.7)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--d3rlpy-steps", type=int, default=10_000)
    ap.add_argument("--no-d3rlpy", action="store_true")
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    torch.set_num_threads(1)
    n = a.people * a.replicates
    g = a.gamma
    t0 = time.perf_counter()
    logged = walk(n, a.seed, D0, SIGMA_B, a.horizon, np.random.default_rng(1))
    truth = {}
    for k, wd in enumerate(WIDTHS_DEG):
        w = walk(n, a.seed, wd * DEG, SIGMA_T, a.horizon, np.random.default_rng(2 + k))
        truth[wd] = discounted(w["cost"], g)
    det = walk(n, a.seed, D0, 0.0, a.horizon, np.random.default_rng(9))
    truth_det = discounted(det["cost"], g)
    sim_s = time.perf_counter() - t0
    print(f"simulated {n} people x {len(WIDTHS_DEG) + 2} policies in {sim_s:.0f} s; "
          f"gamma^H = {g ** a.horizon:.1e}")
    rows: list[dict[str, Any]] = []
    for r in range(a.replicates):
        people = np.arange(r * a.people, (r + 1) * a.people)
        data = transitions(logged, people)
        for wd in WIDTHS_DEG:
            tv = truth[wd][people]
            target = GaussianPolicy(lambda x, m=wd * DEG: np.full((len(x), 1), m), SIGMA_T,
                                    D_MIN, D_MAX)
            res = evaluate_policy(data, target, gamma=g, behaviour=None, n_boot=200, seed=0,
                                  min_overlap=0.5)
            row: dict[str, Any] = {"replicate": r, "width_deg": wd, "truth": float(tv.mean()),
                                   "truth_se": float(tv.std(ddof=1) / math.sqrt(len(tv))),
                                   "overlap": res.overlap, "ess": res.ess_fraction}
            for key in ("fqe", "pdis", "dr", "wpdis", "wdr"):
                iv = getattr(res, key)
                row[key] = [iv.estimate, iv.low, iv.high]
            rows.append(row)
    summary: dict[str, Any] = {"people_per_replicate": a.people, "replicates": a.replicates,
                               "horizon": a.horizon, "gamma": g, "rows": rows}
    print("\n| estimator | coverage of the true value (95 % CP interval) | mean bias | "
          "mean interval width | Spearman with truth, all people | mean Spearman per replicate |")
    print("|---|---|---|---|---|---|")
    full = transitions(logged, np.arange(n))
    full_est: dict[str, list[float]] = {"fqe": [], "pdis": [], "dr": [], "wpdis": [], "wdr": []}
    for wd in WIDTHS_DEG:
        target = GaussianPolicy(lambda x, m=wd * DEG: np.full((len(x), 1), m), SIGMA_T,
                                D_MIN, D_MAX)
        res = evaluate_policy(full, target, gamma=g, behaviour=None, n_boot=50, seed=0,
                              min_overlap=0.5)
        for key in full_est:
            full_est[key].append(getattr(res, key).estimate)
    truths = [float(truth[wd].mean()) for wd in WIDTHS_DEG]
    for key in ("fqe", "pdis", "dr", "wpdis", "wdr"):
        hits = sum(row[key][1] <= row["truth"] <= row[key][2] for row in rows)
        cov = clopper_pearson(hits, len(rows))
        bias = np.mean([row[key][0] - row["truth"] for row in rows])
        width = np.mean([row[key][2] - row[key][1] for row in rows])
        per = [spearman([row[key][0] for row in rows if row["replicate"] == r],
                        [row["truth"] for row in rows if row["replicate"] == r])
               for r in range(a.replicates)]
        rho = spearman(full_est[key], truths)
        summary[key] = {"coverage": cov.to_dict(), "hits": hits, "n": len(rows),
                        "bias": float(bias), "width": float(width), "spearman_all": rho,
                        "spearman_per_replicate": per}
        print(f"| {key.upper()} | {hits}/{len(rows)} = {cov.estimate:.2f} [{cov.low:.2f}, "
              f"{cov.high:.2f}] | {bias:+.3g} | {width:.3g} | {rho:+.2f} | {np.mean(per):+.2f} |")
    print("\n| width | true value (all people, ± MC s.e.) | FQE | PDIS | DR | WPDIS | WDR |")
    print("|---|---|---|---|---|---|---|")
    for k, wd in enumerate(WIDTHS_DEG):
        tv = truth[wd]
        print(f"| {wd:g}° | {tv.mean():.4g} ± {tv.std(ddof=1) / math.sqrt(n):.2g} | "
              f"{full_est['fqe'][k]:.4g} | {full_est['pdis'][k]:.4g} | {full_est['dr'][k]:.4g} | "
              f"{full_est['wpdis'][k]:.4g} | {full_est['wdr'][k]:.4g} |")
    summary["all_people"] = {"truth": truths, **full_est}
    # --- our FQE vs d3rlpy's on the deterministic width 8°
    target = GaussianPolicy(lambda x: np.full((len(x), 1), D0), 0.0)
    t1 = time.perf_counter()
    ours_point = fqe(full, target, gamma=g)
    ours_s = time.perf_counter() - t1
    t1 = time.perf_counter()
    ours = evaluate_policy(full, target, gamma=g, behaviour=None, n_boot=200, seed=0)
    ours_boot_s = time.perf_counter() - t1
    tv = truth_det
    cmp: dict[str, Any] = {"truth": float(tv.mean()),
                           "truth_se": float(tv.std(ddof=1) / math.sqrt(n)),
                           "ours": ours.fqe.to_dict(), "ours_fit_s": ours_s,
                           "ours_with_bootstrap_s": ours_boot_s, "ours_point": ours_point}
    if not a.no_d3rlpy:
        cmp["d3rlpy"] = d3rlpy_fqe(full, D0, g, a.d3rlpy_steps)
    summary["d3rlpy_comparison"] = cmp
    print(f"\nFQE, deterministic width 8°, all {n} people: closed-loop truth {cmp['truth']:.4g} ± "
          f"{cmp['truth_se']:.2g}; ours {ours.fqe.text('.4g')} (one fit {ours_s * 1e3:.1f} ms, "
          f"with 200 bootstrap refits {ours_boot_s:.2f} s)")
    if "d3rlpy" in cmp:
        d = cmp["d3rlpy"]
        print(f"d3rlpy FQE {d['value']:.4g} ({d['steps']} steps, {d['wall_s']:.1f} s): "
              f"{d['wall_s'] / ours_s:.0f}x our single fit, {d['wall_s'] / ours_boot_s:.1f}x our "
              f"fit with 200 bootstrap refits; inside our interval: "
              f"{ours.fqe.low <= d['value'] <= ours.fqe.high}")
    # --- the sequential test's episodes to a decision (docs/validation.md)
    s = SPRT(0.8, 0.1, 0.05, 0.05, 200)
    summary["sprt"] = [s.simulate(p, batch_size=10, n_runs=4000, seed=21) for p in
                       (0.7, 0.8, 0.9, 0.95)]
    if a.json:
        with open(a.json, "w", encoding="utf-8") as f:
            json.dump(summary, f, indent=2)


if __name__ == "__main__":
    main()
