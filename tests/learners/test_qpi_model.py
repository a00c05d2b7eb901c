"""``QuadraticPolicyIteration(evaluation="model")``: Q̂ from an identified linear model.

Known answers: on noise-free tuples of x' = Ax + Bu the identified model is exact and Hewer's
iteration reaches the discounted Riccati kernel (the same S* the tuple-based evaluations reach);
on an increment system x' = x + Bu with measurement noise and a behaviour policy that feeds the
noisy x back, the increment model recovers B within its standard errors where the plain
regression of x' − x on u alone is biased.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gaitdata.errors import ConfigError, DatasetFormatError
from learners import QuadraticPolicyIteration, load


def rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


@pytest.mark.parametrize("seed", range(6))
def test_noise_free_linear_model_is_the_riccati_kernel(
    linear_problem: Callable[..., Any], seed: int
) -> None:
    lp = linear_problem(seed)
    m = QuadraticPolicyIteration(
        gamma=lp.gamma, Rx=np.diag(lp.Rx), Ru=lp.Ru, normalize=False, evaluation="model",
        tol=1e-13,
    ).fit((lp.x, lp.u, lp.x_next))
    assert rel(m.S_, lp.riccati_kernel()) < 1e-9
    np.testing.assert_allclose(m.model_A_, lp.A, atol=1e-10)
    np.testing.assert_allclose(m.model_B_, lp.B, atol=1e-10)
    assert m.converged_ and m.n_iter_ < 20 and m.psd_active_ == 0
    assert m.history_.shape == (m.n_iter_ - 1,)
    # the same kernel as the paper's tuple-based evaluation on the same noise-free tuples
    lstd = QuadraticPolicyIteration(
        gamma=lp.gamma, Rx=np.diag(lp.Rx), Ru=lp.Ru, normalize=False, tol=1e-13
    ).fit((lp.x, lp.u, lp.x_next))
    assert rel(m.S_, lstd.S_) < 1e-6


def _increment_session(
    seed: int, n: int, noise: float, gain: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Errors e(s) = s (setting offset) measured with noise, u = −gain·x + exploration."""
    rng = np.random.default_rng(seed)
    b = np.array([[0.8, -0.1, 0.3], [0.05, 0.02, -0.04]])  # the second state's levers are weak
    e = rng.uniform(-1.0, 1.0, 2)
    xs, us, xns = [], [], []
    x = e + noise * rng.normal(size=2)
    for _ in range(n):
        u = rng.uniform(-1.0, 1.0, 3)
        u[2] -= gain * x[0]
        e = e + b @ u
        e = np.clip(e, -3.0, 3.0)
        xn = e + noise * rng.normal(size=2)
        xs.append(x)
        us.append(u)
        xns.append(xn)
        x = xn
    return np.array(xs), np.array(us), np.array(xns), b


def test_increment_model_recovers_weak_levers_under_measurement_noise() -> None:
    x, u, xn, b = _increment_session(3, 2000, noise=0.05, gain=0.5)
    m = QuadraticPolicyIteration(
        evaluation="model", model="increment", normalize=False, tol=1e-13
    ).fit((x, u, xn))
    np.testing.assert_array_equal(m.model_A_, np.eye(2))
    z = np.abs(m.model_B_ - b) / m.model_B_se_
    assert np.all(z < 4.5), z  # within its standard errors (6 entries)
    assert np.all(np.abs(b) / m.model_B_se_ > 3.0)  # and every lever, the weak ones too, resolved
    # the regression on u alone is biased by the feedback of the noisy x through u[2]: measured
    # at a larger noise, where the bias (∝ σ²) outgrows the standard error (∝ σ)
    x, u, xn, b = _increment_session(3, 4000, noise=0.3, gain=1.0)
    loud = QuadraticPolicyIteration(evaluation="model", model="increment", normalize=False).fit(
        (x, u, xn)
    )
    se = loud.model_B_se_[0, 2]
    naive = np.linalg.lstsq(u, xn - x, rcond=None)[0].T
    assert abs(naive[0, 2] - b[0, 2]) > 6 * se > 1.5 * abs(loud.model_B_[0, 2] - b[0, 2])
    # the identified model in physical units, with its precision, in summary() and the report
    s = m.summary()["identified_model"]
    assert s["form"] == "increment" and np.allclose(s["B"], m.model_B_)
    assert np.all(np.asarray(s["B_over_se"]) > 3.0) and len(s["noise_sd"]) == 2
    assert "evaluation=model (increment: x' = x + Bu)" in m.report_lines("SWF")[0]


def test_increment_model_policy_is_the_lqr_of_the_identified_model() -> None:
    x, u, xn, _ = _increment_session(4, 400, noise=0.02, gain=0.3)
    m = QuadraticPolicyIteration(
        evaluation="model", model="increment", Rx=(10.0, 10.0), normalize=False, tol=1e-13,
        uncertainty=0.0,
    ).fit((x, u, xn))
    import scipy.linalg as sla

    a, bb = np.eye(2), m.model_B_
    p = sla.solve_discrete_are(np.sqrt(0.8) * a, np.sqrt(0.8) * bb, np.diag([10.0, 10.0]),
                               np.eye(3))
    k = np.linalg.solve(np.eye(3) + 0.8 * bb.T @ p @ bb, 0.8 * bb.T @ p @ a)
    np.testing.assert_allclose(m.K_, k, rtol=1e-7, atol=1e-10)
    # the closed loop of the identified model contracts every error mode
    assert np.max(np.abs(np.linalg.eigvals(a - bb @ m.K_))) < 1.0


def test_model_artifact_round_trip(tmp_path: Path) -> None:
    x, u, xn, _ = _increment_session(5, 300, noise=0.02, gain=0.3)
    m = QuadraticPolicyIteration(evaluation="model", model="increment",
                                 action_bounds=[[-1, 1]] * 3).fit((x, u, xn))
    path = m.save(tmp_path / "pol")
    back = load(path)
    assert isinstance(back, QuadraticPolicyIteration)
    np.testing.assert_array_equal(back.S_, m.S_)
    np.testing.assert_array_equal(back.model_B_, m.model_B_)
    np.testing.assert_array_equal(back.model_B_se_, m.model_B_se_)
    np.testing.assert_array_equal(back.predict(x[:20]), m.predict(x[:20]))
    assert back.summary()["identified_model"] == m.summary()["identified_model"]
    # a tuple-based fit has no model and its artifact none either
    lstd = QuadraticPolicyIteration(max_iter=3).fit((x, u, xn))
    assert lstd.model_B_ is None and "identified_model" not in lstd.summary()
    assert load(lstd.save(tmp_path / "lstd")).model_B_ is None


def test_model_evaluation_refuses_what_it_cannot_do(linear_problem: Callable[..., Any]) -> None:
    lp = linear_problem(0)
    with pytest.raises(ConfigError, match="solves no SDP, so solver='cvxpy'"):
        QuadraticPolicyIteration(evaluation="model", solver="cvxpy").fit(
            (lp.x, lp.u, lp.x_next)
        )
    with pytest.raises(DatasetFormatError, match="needs at least 7 tuples"):
        QuadraticPolicyIteration(evaluation="model").fit((lp.x[:6], lp.u[:6], lp.x_next[:6]))
    u = lp.u.copy()
    u[:, 2] = u[:, 0]  # an action never explored on its own
    with pytest.raises(DatasetFormatError, match="linearly dependent"):
        QuadraticPolicyIteration(evaluation="model").fit((lp.x, u, lp.x_next))
    # an identified A that the zero policy cannot evaluate under discounting
    grow = lp.x @ (1.5 * np.eye(2)).T + lp.u @ lp.B.T
    with pytest.raises(DatasetFormatError, match="zero policy is not admissible"):
        QuadraticPolicyIteration(evaluation="model", normalize=False).fit((lp.x, lp.u, grow))
    with pytest.raises(ConfigError, match="model must be one of 'linear', 'increment'"):
        QuadraticPolicyIteration(model="affine")


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), perm_seed=st.integers(0, 10_000))
def test_model_fit_does_not_depend_on_tuple_order(seed: int, perm_seed: int) -> None:
    x, u, xn, _ = _increment_session(seed, 60, noise=0.05, gain=0.3)
    idx = np.random.default_rng(perm_seed).permutation(len(x))
    kw: dict[str, Any] = {"evaluation": "model", "model": "increment", "tol": 1e-13}
    a = QuadraticPolicyIteration(**kw).fit((x, u, xn))
    b = QuadraticPolicyIteration(**kw).fit((x[idx], u[idx], xn[idx]))
    np.testing.assert_allclose(a.S_, b.S_, rtol=1e-8, atol=1e-10)


def test_parameter_error_makes_poorly_determined_levers_expensive() -> None:
    """uncertainty=1 adds γ·tr(PΣε)·C to the kernel: with few noisy tuples the gain shrinks, with
    many it approaches certainty equivalence (C ∝ 1/n)."""
    shrink = {}
    for n in (12, 2000):
        x, u, xn, _ = _increment_session(6, n, noise=0.1, gain=0.3)
        kw: dict[str, Any] = {"evaluation": "model", "model": "increment", "normalize": False,
                              "tol": 1e-13}
        ce = QuadraticPolicyIteration(uncertainty=0.0, **kw).fit((x, u, xn))
        cautious = QuadraticPolicyIteration(uncertainty=1.0, **kw).fit((x, u, xn))
        np.testing.assert_array_equal(cautious.model_B_, ce.model_B_)  # same model
        # the extra term is PSD: the cautious action kernel dominates the CE one
        extra = cautious.S_[2:, 2:] - ce.S_[2:, 2:]
        assert np.linalg.eigvalsh(extra)[0] > 0
        shrink[n] = float(np.linalg.norm(cautious.K_) / np.linalg.norm(ce.K_))
    # measured: 0.979 at n = 12, 0.99994 at n = 2000 (C ∝ 1/n: the shortfall ~ 1/n too)
    assert shrink[2000] > 0.999 and (1 - shrink[12]) > 30 * (1 - shrink[2000]) > 0, shrink
    # noise-free tuples have Σε = 0: the term vanishes whatever the weight
    x, u, xn, _ = _increment_session(7, 40, noise=0.0, gain=0.3)
    a = QuadraticPolicyIteration(evaluation="model", model="increment", uncertainty=5.0).fit(
        (x, u, xn)
    )
    b = QuadraticPolicyIteration(evaluation="model", model="increment", uncertainty=0.0).fit(
        (x, u, xn)
    )
    np.testing.assert_allclose(a.S_, b.S_, rtol=1e-6, atol=1e-9)


def test_a_cost_that_diverges_under_the_parameter_error_is_refused() -> None:
    """12 very noisy tuples of a linear system: the certainty-equivalent fit stands, but the
    zero policy's expected cost under the estimate's error diverges (γ·E‖A + δ‖² ≥ 1)."""
    rng = np.random.default_rng(10)
    x, u = rng.uniform(-1, 1, (12, 2)), rng.uniform(-1, 1, (12, 3))
    xn = 0.95 * x + u @ (0.3 * rng.normal(size=(3, 2))) + rng.normal(size=(12, 2))
    ce = QuadraticPolicyIteration(evaluation="model", normalize=False, uncertainty=0.0).fit(
        (x, u, xn)
    )
    assert ce.model_A_ is not None and np.max(np.abs(np.linalg.eigvals(ce.model_A_))) < 1.0
    with pytest.raises(DatasetFormatError, match="cost to go of policy 1 diverges"):
        QuadraticPolicyIteration(evaluation="model", normalize=False).fit((x, u, xn))
