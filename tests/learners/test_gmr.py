"""GMR against the ``gmr`` package (the oracle) and its own invariants."""

from __future__ import annotations

from pathlib import Path

import gmr
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import learners
from gaitdata.errors import ConfigError, DatasetFormatError
from learners.gmr import GMR
from learners.mixture import Mixture


def _random_mixture(rng: np.random.Generator, k: int, d: int) -> Mixture:
    priors = rng.dirichlet(np.ones(k))
    means = rng.normal(scale=2.0, size=(k, d))
    a = rng.normal(size=(k, d, d))
    covs = a @ np.swapaxes(a, 1, 2) + 0.1 * np.eye(d)
    return Mixture(priors, means, covs)


def _oracle(mix: Mixture, inputs: list[int], x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    g = gmr.GMM(mix.n_components, priors=mix.priors, means=mix.means, covariances=mix.covariances)
    mean = g.predict(np.asarray(inputs), x)
    cov = np.array([g.condition(inputs, xi).to_mvn().covariance for xi in x])
    return mean, cov


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31), k=st.integers(1, 6), d=st.integers(2, 5), data=st.data())
def test_conditioning_equals_the_gmr_package(
    seed: int, k: int, d: int, data: st.DataObject
) -> None:
    rng = np.random.default_rng(seed)
    mix = _random_mixture(rng, k, d)
    n_in = data.draw(st.integers(1, d - 1))
    inputs = sorted(rng.choice(d, size=n_in, replace=False).tolist())
    x = rng.normal(scale=2.0, size=(7, n_in))
    mean_o, cov_o = _oracle(mix, inputs, x)
    cond = mix.condition(inputs, x)
    np.testing.assert_allclose(cond.mean(), mean_o, rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(cond.covariance(), cov_o, rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(cond.priors.sum(axis=1), 1.0, rtol=1e-12)


def _lissajous(n: int = 3000, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    t = rng.uniform(0.0, 2.0 * np.pi, n)
    x = np.column_stack([0.3 * np.sin(t), 1.2 * np.cos(t)]) + 0.01 * rng.normal(size=(n, 2))
    y = (0.04 * np.clip(np.sin(t - 0.5), 0.0, None) + 0.002 * rng.normal(size=n)).reshape(-1, 1)
    return x, y


def test_fitted_model_predictions_equal_the_oracle() -> None:
    x, y = _lissajous()
    g = GMR(n_components=9, seed=0).fit(x, y)
    assert g.priors_.shape == (9,) and g.means_.shape == (9, 3)
    assert g.covariances_.shape == (9, 3, 3)
    xq = x[:200]
    mean, cov = g.predict(xq, return_cov=True)
    assert mean.shape == (200, 1) and cov.shape == (200, 1, 1)
    np.testing.assert_array_equal(g.predict(xq), mean)
    mean_o, cov_o = _oracle(g.mixture_, [0, 1], xq)
    np.testing.assert_allclose(mean, mean_o, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(cov, cov_o, rtol=1e-8, atol=1e-12)
    # the regression recovers the lift profile
    assert float(np.sqrt(np.mean((mean - y[:200]) ** 2))) < 0.006
    # one query: shapes without the query axis
    m1, c1 = g.predict(xq[0], return_cov=True)
    assert m1.shape == (1,) and c1.shape == (1, 1)
    np.testing.assert_allclose(m1, mean[0], rtol=0, atol=1e-15)


def test_condition_on_another_split_equals_the_oracle() -> None:
    x, y = _lissajous(1500, seed=3)
    g = GMR(n_components=5, seed=1).fit(x, y)
    q = np.array([[0.01], [0.03]])
    cond = g.condition([2], q)  # robot position -> patient state
    mean_o, cov_o = _oracle(g.mixture_, [2], q)
    np.testing.assert_allclose(cond.mean(), mean_o, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(cond.covariance(), cov_o, rtol=1e-8, atol=1e-12)
    assert cond.covariance().shape == (2, 2, 2)


def test_single_gaussian_is_linear_regression_with_residual_covariance() -> None:
    rng = np.random.default_rng(4)
    x = rng.normal(size=(4000, 2))
    y = x @ np.array([[1.5], [-0.5]]) + 0.3 + 0.1 * rng.normal(size=(4000, 1))
    g = GMR(n_components=1, seed=0).fit(x, y)
    mean, cov = g.predict(np.array([[0.0, 0.0], [1.0, 1.0]]), return_cov=True)
    np.testing.assert_allclose(mean[:, 0], [0.3, 1.3], atol=0.02)
    np.testing.assert_allclose(cov[:, 0, 0], 0.01, rtol=0.1)


def test_save_load_gives_identical_predictions_and_condition(tmp_path: Path) -> None:
    x, y = _lissajous(800)
    g = GMR(n_components=4, seed=2).fit(x, y)
    back = learners.load(g.save(tmp_path / "gmr"))
    assert isinstance(back, GMR)
    assert (tmp_path / "gmr" / "weights.safetensors").is_file()
    for a, b in zip(back.predict(x[:50], return_cov=True), g.predict(x[:50], return_cov=True),
                    strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(back.condition([1], x[:5, 1:]).mean(),
                                  g.condition([1], x[:5, 1:]).mean())
    assert back.x_names_ == g.x_names_ and back.n_outputs_ == 1


def test_standardisation_does_not_change_an_exact_fit_but_regularises_by_scale() -> None:
    x, y = _lissajous(1000)
    a = GMR(n_components=3, seed=0, standardize=True).fit(x, y)
    b = GMR(n_components=3, seed=0, standardize=False).fit(x, y)
    # both are mixtures in physical units over the same data
    assert np.isclose(a.priors_.sum(), 1.0) and np.isclose(b.priors_.sum(), 1.0)
    assert np.allclose(a.means_.mean(axis=0), b.means_.mean(axis=0), atol=0.3)


def test_bad_inputs_say_what_to_do() -> None:
    g = GMR(n_components=3)
    with pytest.raises(DatasetFormatError, match="X has 5 rows but Y has 4"):
        g.fit(np.zeros((5, 2)), np.zeros((4, 1)))
    with pytest.raises(DatasetFormatError, match="2 samples for 3 components"):
        g.fit(np.zeros((2, 2)), np.zeros((2, 1)))
    with pytest.raises(DatasetFormatError, match="non-finite"):
        g.fit(np.full((5, 2), np.nan), np.zeros((5, 1)))
    x, y = _lissajous(300)
    g.fit(x, y)
    with pytest.raises(ConfigError, match=r"predict expects x of shape \(2,\) or \(m, 2\)"):
        g.predict(np.zeros((3, 3)))
    with pytest.raises(ConfigError, match="input_indices must be distinct"):
        g.condition([0, 1, 2], np.zeros(3))
    with pytest.raises(ConfigError, match="n_components must be an integer in"):
        GMR(n_components=0)
