"""Benchmark: quadratic policy iteration, solver="exact" vs solver="cvxpy", side by side.

The paper's problem size: 4 phases × (2 states, 3 actions, 140 tuples), 100 iterations of
Algorithm 1 each (``tol=0`` forces all 100), Table I bounds, γ = 0.8, Rx = diag(10, 1), Ru = I.
Tuples come from per-phase random linear systems with transition noise, in physical knee units.
Also reports the exact path's error against the discounted Riccati Q-kernel on noise-free data.

    .venv/bin/python bench/bench_pi.py [--iters 100] [--tuples 140] [--evaluation lstd]
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np
import scipy.linalg as sla

from gaitdata.tuples import TupleSet
from learners import PhasedPolicy, QuadraticPolicyIteration
from replay.systems.knee_fsm.problem import IMPEDANCE_PARAMS, PHASES, STATE_NAMES, action_bounds


def knee_tuples(n: int, seed: int, noise: float) -> TupleSet:
    rng = np.random.default_rng(seed)
    xs, us, xns, ph = [], [], [], []
    for phase in PHASES:
        b = action_bounds(phase)
        x = np.column_stack([rng.uniform(-0.1, 0.1, n), rng.uniform(-0.04, 0.04, n)])
        u = rng.uniform(b[:, 0], b[:, 1], (n, 3))
        a = rng.uniform(0.5, 0.8) * np.eye(2) + 0.05 * rng.normal(size=(2, 2))
        bm = np.array([[0.002, 0.0, 0.9], [0.0, 1.5, 0.05]]) * rng.uniform(0.5, 1.5, (2, 3))
        xns.append(x @ a.T + u @ bm.T + noise * rng.normal(size=x.shape))
        xs.append(x)
        us.append(u)
        ph += [phase] * n
    return TupleSet(x=np.vstack(xs), u=np.vstack(us), x_next=np.vstack(xns),
                    state_names=list(STATE_NAMES), action_names=list(IMPEDANCE_PARAMS),
                    phase=np.asarray(ph))


def riccati_error(n: int, seeds: int) -> float:
    worst = 0.0
    for seed in range(seeds):
        rng = np.random.default_rng(1000 + seed)
        a = rng.normal(size=(2, 2))
        a *= 0.9 / max(abs(np.linalg.eigvals(a))) / np.sqrt(0.8)
        b = rng.normal(size=(2, 3))
        x, u = rng.uniform(-1, 1, (n, 2)), rng.uniform(-1, 1, (n, 3))
        xn = x @ a.T + u @ b.T
        rx, ru = np.diag([10.0, 1.0]), np.eye(3)
        p = sla.solve_discrete_are(np.sqrt(0.8) * a, np.sqrt(0.8) * b, rx, ru)
        s = np.block([[rx + 0.8 * a.T @ p @ a, 0.8 * a.T @ p @ b],
                      [0.8 * b.T @ p @ a, ru + 0.8 * b.T @ p @ b]])
        m = QuadraticPolicyIteration(normalize=False, tol=1e-13).fit((x, u, xn))
        worst = max(worst, float(np.linalg.norm(m.S_ - s) / np.linalg.norm(s)))
    return worst


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--iters", type=int, default=100)
    ap.add_argument("--tuples", type=int, default=140)
    ap.add_argument("--evaluation", default="lstd", choices=["lstd", "residual"])
    ap.add_argument("--noise", type=float, default=2e-3)
    args = ap.parse_args()
    ts = knee_tuples(args.tuples, 0, args.noise)
    base: dict[str, Any] = dict(max_iter=args.iters, tol=0.0, evaluation=args.evaluation)
    times: dict[str, float] = {}
    fits: dict[str, PhasedPolicy] = {}
    for solver, repeats in (("exact", 3), ("cvxpy", 1)):  # exact: best of 3 after a warm-up
        if solver == "exact":
            PhasedPolicy(base=QuadraticPolicyIteration(max_iter=2)).fit(ts)
        best = np.inf
        for _ in range(repeats):
            t0 = time.perf_counter()
            model = PhasedPolicy(base=QuadraticPolicyIteration(solver=solver, **base))
            fits[solver] = model.fit(ts)
            best = min(best, time.perf_counter() - t0)
        times[solver] = best
    print(f"problem: {len(PHASES)} phases × {args.tuples} tuples, 2 states, 3 actions, "
          f"{args.iters} iterations, evaluation={args.evaluation}")
    for solver, t in times.items():
        per = t / (4 * args.iters) * 1e3
        print(f"  solver={solver:6s} {t:8.3f} s   ({per:.2f} ms per iteration per phase)")
    print(f"  ratio cvxpy / exact: {times['cvxpy'] / times['exact']:.1f}×")
    kernels = {k: {p: getattr(f.policies_[p], "S_") for p in PHASES} for k, f in fits.items()}  # noqa: B009
    worst_s = max(
        float(np.linalg.norm(kernels["exact"][p] - kernels["cvxpy"][p])
              / np.linalg.norm(kernels["exact"][p]))
        for p in PHASES
    )
    x8 = np.random.default_rng(1).uniform(-0.1, 0.1, (1000, 8))
    du = np.abs(fits["exact"].predict(x8) - fits["cvxpy"].predict(x8)).max()
    print(f"  agreement: max relative ‖S_exact − S_cvxpy‖F = {worst_s:.2e}, "
          f"max |Δu| = {du:.2e} (SI)")
    err = riccati_error(140, 10)
    print(f"  noise-free Riccati: worst relative error over 10 systems = {err:.2e}")


if __name__ == "__main__":
    main()
