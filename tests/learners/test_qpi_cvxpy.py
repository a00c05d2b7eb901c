"""solver="cvxpy" (the paper's SDP + QP, DPP-parametrised) agrees with solver="exact"."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from learners import QuadraticPolicyIteration
from learners._cvx import CvxEvaluation
from learners._quad import psd_lstsq, quad_features, svec


@pytest.mark.parametrize("evaluation", ["residual", "lstd"])
def test_cvxpy_and_exact_agree_on_noisy_bounded_data(
    linear_problem: Callable[..., Any], evaluation: str
) -> None:
    lp = linear_problem(5, noise=0.05)
    cfg: dict[str, Any] = dict(
        action_bounds=[[-0.3, 0.3], [-0.2, 0.5], [-0.1, 0.1]], evaluation=evaluation, max_iter=4,
        tol=0.0,
    )
    ex = QuadraticPolicyIteration(**cfg).fit((lp.x, lp.u, lp.x_next))
    cv = QuadraticPolicyIteration(solver="cvxpy", **cfg).fit((lp.x, lp.u, lp.x_next))
    assert ex.n_iter_ == cv.n_iter_ == 4
    err = np.linalg.norm(ex.S_ - cv.S_) / np.linalg.norm(ex.S_)
    assert err < 1e-6, err
    np.testing.assert_allclose(cv.history_, ex.history_, rtol=1e-4, atol=1e-9)
    np.testing.assert_allclose(cv.predict(lp.x), ex.predict(lp.x), atol=1e-7)


def test_cvxpy_noise_free_reaches_riccati(linear_problem: Callable[..., Any]) -> None:
    lp = linear_problem(1)
    cv = QuadraticPolicyIteration(solver="cvxpy", evaluation="residual", normalize=False,
                                  max_iter=8, tol=1e-9).fit((lp.x, lp.u, lp.x_next))
    s = lp.riccati_kernel()
    assert np.linalg.norm(cv.S_ - s) / np.linalg.norm(s) < 1e-6


def test_active_psd_constraint_same_optimum() -> None:
    """When the unconstrained fit is indefinite, both solve the same SDP to the same optimum."""
    rng = np.random.default_rng(2)
    p = 5
    mu = rng.uniform(-1, 1, (140, p))
    mun = rng.uniform(-1.5, 1.5, (140, p))
    truth = rng.normal(size=(p, p))
    truth = truth + truth.T
    a = (quad_features(mu) - 0.8 * quad_features(mun)) / np.sqrt(140)
    b = a @ svec(truth) + 0.01 * rng.normal(size=140)
    ex = psd_lstsq(a, b, p)
    cv = CvxEvaluation(140, p).solve(a, b)
    assert ex.constrained
    f_ex = float(np.sum((a @ svec(ex.S) - b) ** 2))
    f_cv = float(np.sum((a @ svec(cv) - b) ** 2))
    assert abs(f_ex - f_cv) <= 1e-8 * max(1.0, f_cv)
    assert np.linalg.norm(ex.S - cv) / np.linalg.norm(cv) < 1e-4
