"""The exact box QP (all 3^m active sets) and the policy it gives, against brute force."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from learners import BoxQP, QuadraticPolicyIteration
from learners._quad import project_psd, psd_lstsq, quad_features, smat, svec


def _random_qp(seed: int, m: int, dx: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    r = rng.normal(size=(m, m))
    h = r @ r.T + 0.05 * np.eye(m)
    g = rng.normal(size=(m, dx)) * 2.0
    lo = -rng.uniform(0.05, 1.0, m)
    hi = rng.uniform(0.05, 1.0, m)
    return h, g, lo, hi


def _brute_force(h: np.ndarray, g: np.ndarray, lo: np.ndarray, hi: np.ndarray, x: np.ndarray,
                 rng: np.random.Generator) -> tuple[np.ndarray, float]:
    """Best of a grid, many random points and all vertices of the box, then a projected-gradient
    polish from the best (a brute-force reference that does not use active sets)."""
    m = h.shape[0]
    grids = np.meshgrid(*[np.linspace(lo[i], hi[i], 21) for i in range(m)], indexing="ij")
    pts = np.column_stack([gr.ravel() for gr in grids])
    pts = np.vstack([pts, rng.uniform(lo, hi, (5_000, m))])
    lin = g @ x
    obj = np.einsum("ni,ij,nj->n", pts, h, pts) + 2.0 * pts @ lin
    u = pts[np.argmin(obj)]
    step = 0.5 / np.linalg.eigvalsh(h)[-1]
    for _ in range(3_000):
        u = np.clip(u - step * (2 * h @ u + 2 * lin), lo, hi)
    return u, float(u @ h @ u + 2 * u @ lin)


@pytest.mark.parametrize("m", [1, 2, 3])
@pytest.mark.parametrize("seed", range(4))
def test_box_qp_equals_brute_force(seed: int, m: int) -> None:
    h, g, lo, hi = _random_qp(seed, m, 2)
    rng = np.random.default_rng(100 + seed)
    xs = rng.normal(size=(6, 2)) * 2.0
    got = BoxQP(h, g, lo, hi).solve(xs)
    for x, u in zip(xs, got, strict=True):
        ref, ref_obj = _brute_force(h, g, lo, hi, x, rng)
        obj = float(u @ h @ u + 2 * u @ (g @ x))
        assert obj <= ref_obj + 1e-10
        np.testing.assert_allclose(u, ref, atol=1e-6)
        assert np.all(u >= lo) and np.all(u <= hi)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), m=st.integers(1, 4))
def test_box_qp_satisfies_kkt(seed: int, m: int) -> None:
    """Property: the returned u is feasible and satisfies the KKT conditions of the box QP."""
    h, g, lo, hi = _random_qp(seed, m, 3)
    x = np.random.default_rng(seed).normal(size=(20, 3)) * 3.0
    u = BoxQP(h, g, lo, hi).solve(x)
    grad = 2 * (u @ h + x @ g.T)  # ∇ of uᵀHu + 2uᵀGx
    tol = 1e-8 * (1 + np.abs(grad).max())
    at_lo = np.isclose(u, lo, atol=1e-12)
    at_hi = np.isclose(u, hi, atol=1e-12)
    free = ~(at_lo | at_hi)
    assert np.all(np.abs(grad[free]) <= tol)
    assert np.all(grad[at_lo] >= -tol) and np.all(grad[at_hi] <= tol)


def test_unbounded_box_qp_is_the_linear_minimiser() -> None:
    h, g, _, _ = _random_qp(3, 3, 2)
    inf = np.full(3, np.inf)
    qp = BoxQP(h, g, -inf, inf)
    assert qp.n_patterns == 1
    x = np.random.default_rng(0).normal(size=(5, 2))
    np.testing.assert_allclose(qp.solve(x), -x @ np.linalg.solve(h, g).T, rtol=1e-12)
    half = BoxQP(h, g, np.array([-np.inf, -1.0, -np.inf]), np.array([np.inf, 1.0, 0.5]))
    assert half.n_patterns == 3 * 2  # coordinates 0 free only; 1 free/low/high; 2 free/high


def test_fitted_bounded_policy_is_the_minimiser_of_its_q_over_the_box(
    linear_problem: Callable[..., Any],
) -> None:
    """Done-when: with bounds, predict(x) equals a brute-force minimiser of Q̂(x, ·) over the box."""
    lp = linear_problem(2, noise=0.01)
    bounds = np.array([[-0.3, 0.2], [-0.1, 0.4], [-0.25, 0.25]])
    model = QuadraticPolicyIteration(action_bounds=bounds, normalize=False).fit(
        (lp.x, lp.u, lp.x_next))
    rng = np.random.default_rng(7)
    xs = rng.uniform(-1, 1, (8, 2))
    us = model.predict(xs)
    assert np.any(np.isclose(us, bounds[:, 0]) | np.isclose(us, bounds[:, 1]))  # bounds matter
    grids = np.meshgrid(*[np.linspace(b[0], b[1], 31) for b in bounds], indexing="ij")
    pts = np.vstack([np.column_stack([gr.ravel() for gr in grids]),
                     rng.uniform(bounds[:, 0], bounds[:, 1], (20_000, 3))])
    for x, u in zip(xs, us, strict=True):
        q_pts = model.q_value(np.broadcast_to(x, (pts.shape[0], 2)), pts)
        q_u = float(model.q_value(x[None], u[None])[0])
        assert q_u <= q_pts.min() + 1e-12
        # and nothing in the box is meaningfully better: the grid's best is within its resolution
        assert q_pts.min() - q_u < 1e-2 * (1 + abs(q_u))


def test_knee_policy_respects_table_i_in_physical_units(knee_tuples: Callable[..., Any]) -> None:
    from learners import PhasedPolicy
    from replay.systems.knee_fsm.problem import PHASES, action_bounds

    ts = knee_tuples(0)
    pol = PhasedPolicy().fit(ts)
    for p in PHASES:
        sub = pol.policies_[p]
        assert isinstance(sub, QuadraticPolicyIteration)
        np.testing.assert_array_equal(sub.bounds_, action_bounds(p))
    big = np.random.default_rng(0).uniform(-0.5, 0.5, (200, 8))
    u = pol.predict(big)
    lo = np.concatenate([action_bounds(p)[:, 0] for p in PHASES])
    hi = np.concatenate([action_bounds(p)[:, 1] for p in PHASES])
    assert np.all(u >= lo) and np.all(u <= hi)
    assert np.any(u == lo) and np.any(u == hi)  # large errors saturate at exactly Table I


def test_svec_identities() -> None:
    rng = np.random.default_rng(0)
    s = rng.normal(size=(5, 5))
    s = s + s.T
    mu = rng.normal(size=(7, 5))
    np.testing.assert_allclose(quad_features(mu) @ svec(s), np.einsum("ni,ij,nj->n", mu, s, mu))
    np.testing.assert_allclose(smat(svec(s), 5), s)
    assert np.isclose(np.linalg.norm(svec(s)), np.linalg.norm(s))
    p = project_psd(s)
    assert np.linalg.eigvalsh(p)[0] >= -1e-12


@pytest.mark.parametrize("seed", range(3))
def test_psd_lstsq_active_constraint_is_optimal(seed: int) -> None:
    """With an indefinite unconstrained fit, the result is PSD and no PSD perturbation is better."""
    rng = np.random.default_rng(seed)
    p = 4
    mu = rng.uniform(-1, 1, (120, p))
    truth = rng.normal(size=(p, p))
    truth = truth + truth.T
    a = quad_features(mu)
    b = a @ svec(truth) + 0.05 * rng.normal(size=120)
    r = psd_lstsq(a, b, p)
    assert r.constrained and np.linalg.eigvalsh(r.S)[0] >= -1e-12
    f = float(np.sum((a @ svec(r.S) - b) ** 2))
    for _ in range(200):
        d = rng.normal(size=(p, p)) * 1e-3
        cand = project_psd(r.S + d + d.T)
        assert float(np.sum((a @ svec(cand) - b) ** 2)) >= f - 1e-9 * f


def test_psd_lstsq_reports_a_capped_solve() -> None:
    rng = np.random.default_rng(0)
    p = 4
    a = quad_features(rng.uniform(-1, 1, (60, p)))
    truth = np.diag([1.0, -1.0, 2.0, -2.0])
    b = a @ svec(truth)
    capped = psd_lstsq(a, b, p, max_iter=2)
    assert capped.constrained and not capped.converged and capped.iterations == 2
    full = psd_lstsq(a, b, p)
    assert full.converged and full.iterations < 3_000
    def f(s: np.ndarray) -> float:
        return float(np.sum((a @ svec(s) - b) ** 2))

    assert np.linalg.eigvalsh(full.S)[0] >= -1e-12
    assert f(full.S) <= f(capped.S) and f(full.S) <= f(np.diag([1.0, 0.0, 2.0, 0.0]))
