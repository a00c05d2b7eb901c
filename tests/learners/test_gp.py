"""GaussianProcess: the posterior is the paper's eq. 14–15, the likelihood fit finds the optimum."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import learners
from gaitdata.errors import DatasetFormatError
from learners.gp import _lml_and_grad


def _data(seed: int, n: int = 15) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = rng.uniform(0.1, 1.0, (n, 1))
    return x, np.cos(9.0 * x[:, 0]) + 0.4 * x[:, 0] + 0.1 * rng.normal(size=n)


def test_posterior_is_eq_14_and_15_with_the_fitted_kernel() -> None:
    x, y = _data(0)
    gp = learners.GaussianProcess(bounds=[(0.1, 1.0)]).fit((x, y))
    h = gp.hyperparameters()
    sf2, ls, sn2 = h["signal_std"] ** 2, h["length_scale"][0], h["noise_std"] ** 2

    def k(a: np.ndarray, b: np.ndarray) -> np.ndarray:  # eq. 12 without the noise term
        return sf2 * np.exp(-((a[:, None] - b[None, :]) ** 2) / (2 * ls**2))

    xs = np.linspace(0.1, 1.0, 9)
    big_k = k(x[:, 0], x[:, 0]) + sn2 * np.eye(len(y))  # eq. 16 + noise
    k_star = k(xs, x[:, 0])  # eq. 17
    mean = y.mean() + k_star @ np.linalg.solve(big_k, y - y.mean())  # eq. 14 (centred J)
    var = sf2 - np.einsum("ij,ji->i", k_star, np.linalg.solve(big_k, k_star.T))  # eq. 15
    mu, sd = gp.predict(xs.reshape(-1, 1), return_std=True)
    np.testing.assert_allclose(mu[:, 0], mean, rtol=0, atol=1e-9)
    np.testing.assert_allclose(sd[:, 0] ** 2, var, rtol=1e-7, atol=1e-12)
    assert 0.02 < h["noise_std"] < 0.3  # the data's noise is 0.1


@pytest.mark.parametrize(("kernel", "seed"), [("rbf", 1), ("matern52", 2)])
def test_multistart_likelihood_is_at_least_sklearns_with_restarts(kernel: str, seed: int) -> None:
    x, y = _data(seed, n=12)
    ours = learners.GaussianProcess(kernel=kernel, bounds=[(0.1, 1.0)]).fit((x, y))
    ref = learners.GaussianProcess(kernel=kernel, optimizer="lbfgs", n_restarts=6,
                                   bounds=[(0.1, 1.0)]).fit((x, y))
    assert ours.log_marginal_likelihood_ >= ref.log_marginal_likelihood_ - 1e-6


@pytest.mark.parametrize("kernel", ["rbf", "matern52"])
def test_likelihood_and_gradient_match_sklearn(kernel: str) -> None:
    x, y = _data(4)
    gp = learners.GaussianProcess(kernel=kernel, bounds=[(0.1, 1.0)]).fit((x, y))
    xs = gp._scale(x)
    yn = (y - y.mean()) / y.std()
    for theta in (gp.theta_, gp.theta_ + np.array([0.5, -0.3, 1.0])):
        v, g = _lml_and_grad(theta, (xs - xs.T) ** 2, yn, kernel)
        ref_v, ref_g = gp._gpr_.log_marginal_likelihood(theta, eval_gradient=True)
        assert v == pytest.approx(ref_v, abs=1e-9)
        np.testing.assert_allclose(g, ref_g, rtol=1e-6, atol=1e-9)


def test_predict_shapes_and_bad_input() -> None:
    gp = learners.GaussianProcess().fit(_data(5))
    m, s = gp.predict(np.array([0.5]), return_std=True)
    assert m.shape == (1,) and s.shape == (1,) and s[0] > 0
    assert gp.predict(np.linspace(0.2, 0.8, 4)).shape == (4, 1)
    with pytest.raises(DatasetFormatError, match="non-finite values in the outcome"):
        learners.GaussianProcess().fit((np.array([[0.1], [0.2]]), np.array([1.0, np.nan])))
    with pytest.raises(DatasetFormatError, match="need at least 2 trials"):
        learners.GaussianProcess().fit((np.array([[0.1]]), np.array([1.0])))


def test_gait_fit_gp_on_a_trial_file(run_gait, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    from gaitdata.trials import TrialSet

    x, y = _data(6, n=12)
    path = TrialSet(params=x, outcomes=y, param_names=["stiffness_lambda"], outcome_names=["j"],
                    param_units=["1"], outcome_units=["J"]).save(tmp_path / "trials.csv")
    code, out, _ = run_gait("fit", "gp", path, "--out", tmp_path / "gp", "--json")
    assert code == 0
    doc = json.loads(out)
    assert doc["learner"] == "GaussianProcess" and doc["n_trials"] == 12
    assert "posterior.png" in doc["files"]
    model = learners.load(tmp_path / "gp")
    direct = learners.GaussianProcess().fit(TrialSet.load(path))
    np.testing.assert_array_equal(model.predict(x), direct.predict(x))
