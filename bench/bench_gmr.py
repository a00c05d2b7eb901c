"""Benchmark: learners.GMR against the ``gmr`` package and scikit-learn, side by side, one run.

Data: 12,000 × 3 samples shaped like the hip-lift demonstrations (ξ = [Δx_p, ẋ_p,u, x_r]: a
noisy gait-cycle loop of the patient state and a swing-phase lift of the robot), 9 components.

- fit: ``GMR.fit`` vs scikit-learn ``GaussianMixture.fit`` (same options, raw data, default
  threads; and the exact EM ours runs: standardised data, one BLAS thread) vs
  ``gmr.GMM.from_samples`` (its default 100 EM iterations);
- predict: 5,000 queries, conditional mean (``gmr.GMM.predict``) and conditional mean +
  covariance (``gmr``: ``condition(...).to_mvn()`` per query, the package's only way) on the SAME
  mixture, with the largest difference.

    .venv/bin/python bench/bench_gmr.py [--samples 12000] [--queries 5000] [--repeat 3]

Targets (DESIGN.md): prediction with covariance ≥ 100× faster than gmr; fit no slower than sklearn.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any

import numpy as np


def data(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    phase = rng.uniform(0.0, 2.0 * np.pi, n)
    dx = 0.35 * np.sin(phase) + 0.01 * rng.normal(size=n)
    v = 1.1 * np.cos(phase) + 0.05 * rng.normal(size=n)
    lift = 0.04 * np.clip(np.sin(phase - 0.4), 0.0, None) + 0.002 * rng.normal(size=n)
    return np.column_stack([dx, v]), lift.reshape(-1, 1)


def best(fn: Callable[[], Any], repeat: int) -> tuple[float, Any]:
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--samples", type=int, default=12_000)
    ap.add_argument("--queries", type=int, default=5_000)
    ap.add_argument("--components", type=int, default=9)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()

    import gmr
    from sklearn.mixture import GaussianMixture

    from learners import GMR

    x, y = data(args.samples)
    xi = np.hstack([x, y])
    k = args.components
    print(f"data {xi.shape[0]} × {xi.shape[1]}, {k} components, {args.queries} queries")

    t_ours, ours = best(lambda: GMR(n_components=k, seed=0).fit(x, y), args.repeat)
    t_skl, skl = best(
        lambda: GaussianMixture(n_components=k, covariance_type="full", random_state=0).fit(xi),
        args.repeat,
    )
    from threadpoolctl import threadpool_limits

    z = (xi - xi.mean(axis=0)) / xi.std(axis=0)

    def skl_same() -> Any:
        with threadpool_limits(1):
            return GaussianMixture(n_components=k, covariance_type="full", random_state=0).fit(z)

    t_skl1, skl1 = best(skl_same, args.repeat)
    t_gmr, _ = best(
        lambda: gmr.GMM(n_components=k, random_state=0).from_samples(xi), 1
    )
    print("\nfit (best of runs)              seconds   EM iterations   ratio (anchor / ours)")
    print(f"  learners.GMR                  {t_ours:8.3f}   {ours.n_iter_:13d}")
    for name, t, it in (("sklearn GaussianMixture", t_skl, skl.n_iter_),
                        ("  same EM as ours (1 thread)", t_skl1, skl1.n_iter_),
                        ("gmr GMM.from_samples", t_gmr, 100)):
        print(f"  {name:<28}{t:8.3f}   {it:13d}   {t / t_ours:8.2f}×")

    rng = np.random.default_rng(1)
    xq = x[rng.choice(len(x), args.queries, replace=False)]
    oracle = gmr.GMM(k, priors=ours.priors_, means=ours.means_, covariances=ours.covariances_)

    t_mean, mean = best(lambda: ours.predict(xq), args.repeat)
    t_mean_o, mean_o = best(lambda: oracle.predict(np.array([0, 1]), xq), args.repeat)
    t_cov, (mean_c, cov) = best(lambda: ours.predict(xq, return_cov=True), args.repeat)

    def gmr_cov() -> tuple[np.ndarray, np.ndarray]:
        ms, cs = [], []
        for q in xq:
            mvn = oracle.condition([0, 1], q).to_mvn()
            ms.append(mvn.mean)
            cs.append(mvn.covariance)
        return np.array(ms), np.array(cs)

    t_cov_o, (mean_co, cov_o) = best(gmr_cov, 1)
    print(f"\npredict, {args.queries} queries          ours s     gmr s    ratio (gmr / ours)"
          "   max |diff|")
    d_mean = float(np.max(np.abs(mean - mean_o)))
    d_cov = float(max(np.max(np.abs(mean_c - mean_co)), np.max(np.abs(cov - cov_o))))
    for name, t, t_o, d in (("conditional mean", t_mean, t_mean_o, d_mean),
                            ("mean + covariance", t_cov, t_cov_o, d_cov)):
        print(f"  {name:<28}{t:8.4f}  {t_o:8.4f}   {t_o / t:10.1f}×   {d:.2e}")
    print("\ntargets: predict with covariance >= 100× gmr: "
          f"{'met' if t_cov_o / t_cov >= 100 else 'NOT met'}; fit no slower than sklearn: "
          f"{'met' if t_ours <= t_skl else 'NOT met'}")


if __name__ == "__main__":
    main()
