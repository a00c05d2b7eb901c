"""Known answers for the statistics of validation (gaitdata.stats): rate-interval coverage on
simulated Bernoulli data, the SPRT's error rates at its design points, paired tests on identical
and on known data, and FQE / PDIS / DR on a small discrete MDP with a closed-form value."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.stats import binom

from gaitdata.errors import ConfigError, CoverageError
from gaitdata.stats import (
    SPRT,
    Transitions,
    bootstrap_interval,
    clopper_pearson,
    evaluate_policy,
    fqe,
    mcnemar_exact,
    paired_metric,
    paired_rate,
    wilcoxon_signed_rank,
    wilson,
)
from gaitdata.stats.ope import GaussianPolicy, TabularPolicy

# --------------------------------------------------------------------------- rate intervals


def test_clopper_pearson_27_of_30_solves_the_binomial_tails() -> None:
    iv = clopper_pearson(27, 30)
    # the example: 27 of 30 has a 95 % lower bound near 0.73
    assert 0.73 < iv.low < 0.74
    # the defining equations, checked with the binomial tails (independent of the beta quantiles)
    assert binom.sf(26, 30, iv.low) == pytest.approx(0.025, abs=1e-9)
    assert binom.cdf(27, 30, iv.high) == pytest.approx(0.025, abs=1e-9)
    assert clopper_pearson(0, 10).low == 0.0 and clopper_pearson(10, 10).high == 1.0


@pytest.mark.parametrize("n", [20, 60])
@pytest.mark.parametrize("p", [0.5, 0.8, 0.95])
def test_rate_interval_coverage_on_simulated_bernoulli(n: int, p: float) -> None:
    rng = np.random.default_rng(1234 + n)
    k = rng.binomial(n, p, size=4000)  # 4000 simulated validation runs of n episodes
    cp = {kk: clopper_pearson(int(kk), n) for kk in np.unique(k)}
    wl = {kk: wilson(int(kk), n) for kk in np.unique(k)}
    cov_cp = np.mean([cp[kk].low <= p <= cp[kk].high for kk in k])
    cov_w = np.mean([wl[kk].low <= p <= wl[kk].high for kk in k])
    # Clopper-Pearson is exact: coverage at least nominal (MC standard error ~0.0035)
    assert cov_cp >= 0.95 - 0.012
    # Wilson: close to nominal, allowed below it by its known oscillation
    assert abs(cov_w - 0.95) <= 0.045


@given(st.integers(1, 200), st.data())
def test_intervals_contain_the_estimate_and_nest(n: int, data: st.DataObject) -> None:
    k = data.draw(st.integers(0, n))
    a, b = clopper_pearson(k, n, 0.9), clopper_pearson(k, n, 0.99)
    assert b.low <= a.low <= k / n <= a.high <= b.high
    w = wilson(k, n)
    assert 0 <= w.low <= k / n <= w.high <= 1


def test_bootstrap_interval_covers_a_normal_mean_at_about_nominal() -> None:
    rng = np.random.default_rng(7)
    hits = [
        (lambda iv: iv.low <= 1.0 <= iv.high)(
            bootstrap_interval(rng.normal(1.0, 2.0, 40), n_boot=400, seed=i)
        )
        for i in range(300)
    ]
    # the percentile bootstrap under-covers slightly at n = 40 (≈ 0.93–0.94)
    assert 0.90 <= np.mean(hits) <= 0.98
    same = bootstrap_interval([3.0, 1.0, 2.0], seed=5)
    assert same == bootstrap_interval([3.0, 1.0, 2.0], seed=5)  # seeded


# --------------------------------------------------------------------------- SPRT


def test_sprt_error_rates_at_its_design_points() -> None:
    s = SPRT(0.8, 0.1, alpha=0.05, beta=0.05, max_n=300)
    at_h0 = s.simulate(0.8, batch_size=10, n_runs=4000, seed=11)
    at_h1 = s.simulate(0.9, batch_size=10, n_runs=4000, seed=12)
    assert at_h0["pass"] <= 0.05 + 0.01  # wrong pass when the rate is only P
    assert at_h1["fail"] <= 0.05 + 0.01  # wrong fail when the rate is P + δ
    far = s.simulate(0.6, n_runs=500, seed=13)
    assert far["fail"] == 1.0 and far["episodes_mean"] < at_h0["episodes_mean"]


def test_sprt_run_in_batches_matches_its_simulation() -> None:
    s = SPRT(0.8, 0.1, alpha=0.05, beta=0.05, max_n=300)
    rng = np.random.default_rng(5)
    decisions = []
    for _ in range(400):
        dec = s.run(lambda start, size: list(rng.random(size) < 0.8), batch_size=10)
        decisions.append(dec.decision)
        assert dec.n % 10 == 0 or dec.n == 300
        assert dec.interval.low <= dec.k / dec.n <= dec.interval.high
    assert decisions.count("pass") / 400 <= 0.05 + 0.03
    # Wald's boundaries: one look after 30 straight passes is enough (LLR 30·log(9/8) > log 19)
    d = s.run(lambda start, size: [True] * size, batch_size=10)
    assert d.decision == "pass" and d.n == 30
    assert s.run(lambda start, size: [False] * size, batch_size=10).decision == "fail"
    undecided = SPRT(0.8, 0.1, max_n=5).run(lambda start, size: [True] * size, batch_size=10)
    assert undecided.decision == "undecided" and undecided.n == 5
    with pytest.raises(ConfigError):
        SPRT(0.95, 0.1)


# --------------------------------------------------------------------------- paired tests


def test_paired_tests_known_answers() -> None:
    assert mcnemar_exact(0, 6) == pytest.approx(2 * 0.5**6)
    assert mcnemar_exact(3, 3) == 1.0 and mcnemar_exact(0, 0) == 1.0
    assert wilcoxon_signed_rank([1, 2, 3, 4, 5]) == pytest.approx(2 / 32)
    assert wilcoxon_signed_rank([0.0, 0.0]) == 1.0


def test_paired_comparison_of_a_copy_reports_no_difference() -> None:
    rng = np.random.default_rng(3)
    ok = rng.random(30) < 0.8
    r = paired_rate(ok, ok.copy(), margin=0.05)
    assert r.difference.estimate == r.difference.low == r.difference.high == 0.0
    assert r.p_value == 1.0 and r.not_worse
    m = paired_metric(rng.normal(size=30), None or np.zeros(30) + 0.0, seed=1)
    assert m.n == 30
    x = rng.normal(size=30)
    same = paired_metric(x, x.copy())
    assert same.difference.estimate == 0.0 and same.p_value == 1.0


def test_non_inferiority_fails_a_clearly_worse_candidate() -> None:
    base = np.ones(40)
    cand = np.r_[np.ones(28), np.zeros(12)]
    r = paired_rate(base, cand, margin=0.05)
    assert not r.not_worse and r.difference.high < 0 and r.p_value < 0.001


# --------------------------------------------------------------------------- FQE / IS / DR

P_NEXT = np.array([[1, 2], [2, 0], [0, 1]])  # deterministic next state per (s, a)
COST = np.array([[1.0, 2.0], [0.5, 3.0], [2.0, 0.1]])
PI = np.array([[0.3, 0.7], [0.5, 0.5], [0.9, 0.1]])
GAMMA = 0.9


def _mdp_data(episodes: int, horizon: int, seed: int,
              mu: np.ndarray | None = None) -> Transitions:
    mu = np.full((3, 2), 0.5) if mu is None else mu
    rng = np.random.default_rng(seed)
    obs, act, cost, ep = [], [], [], []
    for e in range(episodes):
        s = int(rng.integers(3))
        for _ in range(horizon):
            a = int(rng.random() < mu[s, 1])
            obs.append(s)
            act.append(a)
            cost.append(COST[s, a])
            ep.append(e)
            s = int(P_NEXT[s, a])
    return Transitions(np.array(obs, float), np.array(act, float), np.array(cost), np.array(ep))


def _closed_form(starts: np.ndarray, horizon: int | None, gamma: float = GAMMA) -> float:
    p_pi = np.zeros((3, 3))
    for s in range(3):
        for a in range(2):
            p_pi[s, P_NEXT[s, a]] += PI[s, a]
    c_pi = (PI * COST).sum(axis=1)
    if horizon is None:
        v = np.linalg.solve(np.eye(3) - gamma * p_pi, c_pi)
    else:
        v, m = np.zeros(3), np.eye(3)
        for t in range(horizon):
            v += gamma**t * m @ c_pi
            m = m @ p_pi
    return float(v[starts.astype(int)].mean())


def test_fqe_equals_the_closed_form_value_of_a_small_discrete_mdp() -> None:
    data = _mdp_data(60, 40, seed=0)
    starts = data.obs[data.starts, 0]
    truth = _closed_form(starts, None)  # V = (I − γ P_π)⁻¹ c_π at the logged initial states
    got = fqe(data, TabularPolicy(PI), gamma=GAMMA, features="onehot", n_states=3, n_actions=2,
              ridge=1e-15)
    assert got == pytest.approx(truth, rel=1e-9)


def test_pdis_and_dr_cover_the_finite_horizon_value() -> None:
    # γ = 0.8, H = 50: γ^H ≈ 1e-5, the horizon value equals the stationary one FQE estimates
    g = 0.8
    data = _mdp_data(300, 50, seed=1)
    truth = _closed_form(data.obs[data.starts, 0], 50, g)
    r = evaluate_policy(data, TabularPolicy(PI), gamma=g, features="onehot",
                        behaviour=TabularPolicy(np.full((3, 2), 0.5)), n_boot=200, seed=2)
    assert r.dr is not None and r.pdis is not None
    assert r.dr.low <= truth <= r.dr.high
    assert r.pdis.low <= truth <= r.pdis.high
    assert r.dr.high - r.dr.low < r.pdis.high - r.pdis.low  # DR has the smaller variance
    assert r.overlap == 1.0 and 0 < (r.ess_fraction or 0) <= 1
    assert r.fqe.low <= truth <= r.fqe.high
    assert r.wdr is not None and r.wdr.low <= truth <= r.wdr.high
    est = evaluate_policy(data, TabularPolicy(PI), gamma=g, features="onehot", n_boot=50)
    assert est.behaviour.startswith("estimated") and est.dr is not None
    assert est.dr.low <= truth <= est.dr.high


def test_uncovered_actions_raise_a_coverage_error() -> None:
    never_a1 = np.array([[1.0, 0.0]] * 3)
    data = _mdp_data(40, 10, seed=3, mu=never_a1)
    with pytest.raises(CoverageError, match="support overlap"):
        evaluate_policy(data, TabularPolicy(PI), gamma=GAMMA, features="onehot",
                        behaviour=TabularPolicy(never_a1), n_boot=10)


def test_fqe_linear_gaussian_known_value() -> None:
    # s' = 0.5 s + a + noise-free, cost = s² + a², target a = −0.25 s (+ N(0, 0.1²)):
    # s' = 0.25 s + 0.1 ε, J from s0 is quadratic in s0: V(s) = p s² + q with
    # p = (1 + 1/16) / (1 − γ/16), q = γ (p·0.01 + 0.01) / (1 − γ)
    rng = np.random.default_rng(4)
    g = 0.8
    obs, act, cost, ep = [], [], [], []
    for e in range(200):
        s = rng.normal()
        for _ in range(25):
            a = rng.normal(0.0, 0.6)
            obs.append([s])
            act.append([a])
            cost.append(s * s + a * a)
            ep.append(e)
            s = 0.5 * s + a
    data = Transitions(np.array(obs), np.array(act), np.array(cost), np.array(ep))
    target = GaussianPolicy(lambda x: -0.25 * x, 0.1)
    p = (1 + 1 / 16) / (1 - g / 16)
    q = g * (p * 0.01 + 0.01) / (1 - g)
    s0 = data.obs[data.starts, 0]
    truth = float(np.mean(p * s0**2 + q))
    r = evaluate_policy(data, target, gamma=g, behaviour=GaussianPolicy(lambda x: 0 * x, 0.6),
                        n_boot=100, seed=0, n_samples=64)
    assert r.fqe.estimate == pytest.approx(truth, rel=0.02)
    assert r.fqe.low <= truth <= r.fqe.high
