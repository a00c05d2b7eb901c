"""Quadratic policy iteration against the exact answer: the discounted Riccati Q-kernel.

On tuples from x' = Ax + Bu with cost xᵀRx x + uᵀRu u, the optimal Q-function is quadratic with
kernel S* (see ``LinearProblem.riccati_kernel``); policy iteration from the zero policy (admissible:
√γ·A is stable) must converge to it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from learners import QuadraticPolicyIteration


def rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


@pytest.mark.parametrize("evaluation", ["lstd", "residual"])
@pytest.mark.parametrize("seed", range(6))
def test_noise_free_converges_to_riccati_kernel(
    linear_problem: Callable[..., Any], seed: int, evaluation: str
) -> None:
    lp = linear_problem(seed)
    model = QuadraticPolicyIteration(
        gamma=lp.gamma, Rx=np.diag(lp.Rx), Ru=lp.Ru, normalize=False, evaluation=evaluation,
        tol=1e-13,
    ).fit((lp.x, lp.u, lp.x_next))
    err = rel(model.S_, lp.riccati_kernel())
    assert err < 1e-6, err
    assert model.converged_ and model.n_iter_ < 20
    assert model.history_.shape == (model.n_iter_ - 1,)
    assert model.psd_active_ == 0
    # the unconstrained policy is the LQR gain: u = −(Ru + γBᵀPB)⁻¹ γBᵀPA x
    s = lp.riccati_kernel()
    k_star = np.linalg.solve(s[2:, 2:], s[2:, :2])
    np.testing.assert_allclose(model.K_, k_star, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(model.predict(lp.x), -lp.x @ k_star.T, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize(("dx", "du"), [(1, 1), (3, 2), (4, 3)])
def test_other_dimensions(linear_problem: Callable[..., Any], dx: int, du: int) -> None:
    lp = linear_problem(11, dx=dx, du=du, n=200)
    model = QuadraticPolicyIteration(
        gamma=lp.gamma, Rx=np.diag(lp.Rx), normalize=False, tol=1e-13
    ).fit((lp.x, lp.u, lp.x_next))
    assert rel(model.S_, lp.riccati_kernel()) < 1e-6


def test_normalised_fit_is_the_riccati_kernel_of_the_scaled_system(
    linear_problem: Callable[..., Any],
) -> None:
    """With normalize=True, Rx/Ru weigh x̃ = x/x_scale, ũ = u/u_scale (the paper's convention): the
    fitted S is the Riccati kernel of Ã = Dx⁻¹ A Dx, B̃ = Dx⁻¹ B Du with the same Rx, Ru."""
    lp = linear_problem(3)
    x, u, xn = 0.05 * lp.x, 0.7 * lp.u, None
    xn = x @ lp.A.T + u @ lp.B.T
    model = QuadraticPolicyIteration(gamma=lp.gamma, tol=1e-13).fit((x, u, xn))
    dx, du = np.diag(model.x_scale_), np.diag(model.u_scale_)
    np.testing.assert_allclose(model.x_scale_, np.max(np.abs(np.vstack([x, xn])), axis=0))
    np.testing.assert_allclose(model.u_scale_, np.max(np.abs(u), axis=0))
    a_t = np.linalg.solve(dx, lp.A @ dx)
    b_t = np.linalg.solve(dx, lp.B @ du)
    s_star = lp.riccati_kernel(A=a_t, B=b_t, Rx=np.diag([10.0, 1.0]), Ru=np.eye(3))
    assert rel(model.S_, s_star) < 1e-6
    # q_value takes physical units and returns the normalised cost-to-go
    mu = np.hstack([x / model.x_scale_, u / model.u_scale_])
    np.testing.assert_allclose(model.q_value(x, u), np.einsum("ni,ij,nj->n", mu, s_star, mu),
                               rtol=1e-6)


def test_tuple_set_normaliser_is_used(linear_problem: Callable[..., Any]) -> None:
    from gaitdata.tuples import TupleSet

    lp = linear_problem(4)
    xs, us = np.array([2.0, 0.5]), np.array([1.0, 3.0, 0.25])
    ts = TupleSet(x=lp.x / xs, u=lp.u / us, x_next=lp.x_next / xs, state_names=["a_rad", "b"],
                  action_names=["k", "b", "c"], x_scale=xs, u_scale=us)
    model = QuadraticPolicyIteration(tol=1e-13).fit(ts)
    np.testing.assert_array_equal(model.x_scale_, xs)
    np.testing.assert_array_equal(model.u_scale_, us)
    a_t = np.linalg.solve(np.diag(xs), lp.A @ np.diag(xs))
    b_t = np.linalg.solve(np.diag(xs), lp.B @ np.diag(us))
    assert rel(model.S_, lp.riccati_kernel(A=a_t, B=b_t, Rx=np.diag([10.0, 1.0]))) < 1e-6
    # predict: physical in, physical out: ũ = −K x̃  ->  u = −Du K Dx⁻¹ x
    k = model.K_
    np.testing.assert_allclose(model.predict(lp.x[:5]), -(lp.x[:5] / xs) @ k.T * us, rtol=1e-9)


@pytest.mark.parametrize("noise", [0.01, 0.1])
def test_with_transition_noise_lstd_stays_close(
    linear_problem: Callable[..., Any], noise: float
) -> None:
    """Report the error under noise (DESIGN.md: LSTD-Q ~3e-3 at σ=0.01, ~3e-2 at σ=0.1)."""
    errs: dict[str, list[float]] = {"lstd": [], "residual": []}
    for seed in range(8):
        lp = linear_problem(100 + seed, noise=noise, n=400)
        for ev in errs:
            m = QuadraticPolicyIteration(
                gamma=lp.gamma, normalize=False, evaluation=ev, max_iter=20
            ).fit((lp.x, lp.u, lp.x_next))
            errs[ev].append(rel(m.S_, lp.riccati_kernel()))
    med = {k: float(np.median(v)) for k, v in errs.items()}
    print(f"noise {noise}: median relative error {med}, worst lstd {max(errs['lstd']):.3g}")
    assert med["lstd"] < noise  # measured: 3.8e-3 at σ=0.01, 4.1e-2 at σ=0.1
    assert max(errs["lstd"]) < 3 * noise


def test_max_iter_and_tol_zero_run_all_iterations(linear_problem: Callable[..., Any]) -> None:
    lp = linear_problem(0)
    m = QuadraticPolicyIteration(max_iter=7, tol=0.0, normalize=False).fit((lp.x, lp.u, lp.x_next))
    assert m.n_iter_ == 7 and m.history_.shape == (6,) and not m.converged_
    assert np.all(np.diff(np.log(m.history_[:4] + 1e-300)) < 0)  # Fig. 2: decreasing ‖ΔS‖F
