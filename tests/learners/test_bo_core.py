"""``learners.bo`` core, fast: the acquisitions against a hand computation on a known posterior,
the initial design, the search of the acquisition's maximum (grid + parabola in 1-D, Sobol +
L-BFGS-B in 2-D), the tie-break, the recommendation, the GP it fits (posterior against eq. 14–15
computed here) and the posterior panel.

Most tests swap the fitted GP for a *known posterior* (a subclass whose ``model()`` returns an
object with fixed mean and standard deviation functions), so every number the optimiser computes
has an independent closed form and no fit is paid for; the mutation group ``bo`` runs this file.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import qmc

import learners.bo as bo_module
from gaitdata.errors import ConfigError, DatasetFormatError
from learners import BayesianOptimizer, GaussianProcess
from learners.bo import initial_design, posterior_panel

Fn = Callable[[np.ndarray], np.ndarray]


class Posterior:
    """A known posterior: mean ``mu(x)`` and std ``sd(x)`` for x (m, d); records every call."""

    def __init__(self, mu: Fn, sd: Fn) -> None:
        self.mu, self.sd = mu, sd
        self.calls: list[np.ndarray] = []
        self.threads: list[int] = []

    def predict(self, x: Any, return_std: bool = False) -> Any:
        a = np.asarray(x, dtype=np.float64)
        self.calls.append(a.copy())
        m = np.asarray(self.mu(a), dtype=np.float64).reshape(-1, 1)
        if not return_std:
            return m
        return m, np.asarray(self.sd(a), dtype=np.float64).reshape(-1, 1)


class Known(BayesianOptimizer):
    """The optimiser with its GP replaced by a known posterior."""

    def __init__(self, post: Posterior, **config: Any) -> None:
        super().__init__(**config)
        self.post = post

    def model(self) -> Any:
        return self.post


def phi_cdf(z: float) -> float:
    return 0.5 * (1.0 + math.erf(z / math.sqrt(2.0)))


def phi_pdf(z: float) -> float:
    return math.exp(-0.5 * z * z) / math.sqrt(2.0 * math.pi)


def told(opt: BayesianOptimizer, xs: list[list[float]], ys: list[float]) -> BayesianOptimizer:
    for x, y in zip(xs, ys, strict=True):
        opt.tell(x, y)
    return opt


# -- configuration ----------------------------------------------------------------------------

def test_defaults_and_every_setting_passes_through() -> None:
    opt = BayesianOptimizer(bounds=[(0.1, 1.0)])
    p = opt.get_params()
    assert {k: v for k, v in p.items() if k != "bounds"} == {
        "maximize": False, "n_initial": 6, "acquisition": "pi", "xi": 0.0,
        "incumbent": "observed", "kappa": 1.96, "kernel": "rbf", "n_restarts": 0,
        "min_length_scale": 0.05, "seed": 0}
    np.testing.assert_array_equal(p["bounds"], [[0.1, 1.0]])
    given_ = {"n_initial": 3, "acquisition": "ei", "xi": 0.25, "incumbent": "posterior_mean",
              "kappa": 0.7, "kernel": "matern52", "n_restarts": 2, "min_length_scale": 0.2,
              "seed": 11, "maximize": True}
    q = BayesianOptimizer(bounds=[(0.0, 2.0), (-1.0, 1.0)], **given_).get_params()  # type: ignore[arg-type]
    assert {k: q[k] for k in given_} == given_


@pytest.mark.parametrize(("name", "ok", "bad"), [
    ("n_initial", [1, 10_000], [0, 10_001]),
    ("xi", [0.0, 1e6], [-1e-9, math.inf]),
    ("kappa", [0.0, 1e6], [-1e-9, math.inf]),
    ("n_restarts", [0, 1000], [-1, 1001]),
    ("min_length_scale", [1e-4, 1.0], [0.99e-4, 1.0 + 1e-9]),
    ("seed", [0, 2**32 - 1], [-1, 2**32]),
    ("acquisition", ["pi", "ei", "lcb"], ["ucb", "PI"]),
    ("incumbent", ["observed", "posterior_mean"], ["best", ""]),
    ("kernel", ["rbf", "matern52"], ["matern", "RBF"]),
])
def test_each_setting_edge(name: str, ok: list[Any], bad: list[Any]) -> None:
    for v in ok:
        assert BayesianOptimizer(bounds=[(0.0, 1.0)], **{name: v}).get_params()[name] == v
    for v in bad:
        with pytest.raises(ConfigError, match=name):
            BayesianOptimizer(bounds=[(0.0, 1.0)], **{name: v})


# -- initial design ---------------------------------------------------------------------------

@pytest.mark.parametrize(("n", "m"), [(1, 1), (2, 1), (3, 2), (5, 3), (8, 3), (9, 4)])
def test_initial_design_is_the_first_n_of_2_to_the_m_scrambled_sobol_points(n: int, m: int) -> None:
    bounds = np.array([[0.5, 2.5], [-3.0, 1.0]])
    u = qmc.Sobol(d=2, scramble=True, seed=7).random_base2(m)[:n]
    want = np.column_stack([0.5 + 2.0 * u[:, 0], -3.0 + 4.0 * u[:, 1]])
    got = initial_design(bounds, n, 7)
    assert got.shape == (n, 2)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-15)


def test_ask_walks_the_design_of_max_n_initial_2_then_maximises_the_acquisition() -> None:
    b = np.array([[0.0, 1.0]])
    post = Posterior(lambda x: (x[:, 0] - 0.3) ** 2, lambda x: 0.0 * x[:, 0])
    one = Known(post, bounds=[(0.0, 1.0)], n_initial=1, acquisition="lcb", seed=4)
    design2 = initial_design(b, 2, 4)
    np.testing.assert_array_equal(one.ask(), design2[0])  # a GP needs two: a design of 2
    one.tell(one.ask(), 1.0)
    np.testing.assert_array_equal(one.ask(), design2[1])
    one.tell(one.ask(), 2.0)
    assert post.calls == []  # the design asks no model
    np.testing.assert_allclose(one.ask(), [0.3], atol=1e-12)  # then the acquisition's maximum
    three = Known(post, bounds=[(0.0, 1.0)], n_initial=3, acquisition="lcb", seed=4)
    design3 = initial_design(b, 3, 4)
    for k in range(3):
        np.testing.assert_array_equal(three.ask(), design3[k])
        three.tell(three.ask(), float(k))


# -- acquisitions against the hand computation --------------------------------------------------

XS = [[0.05], [0.4], [0.9]]
YS = [2.0, 0.5, 1.5]


def _mu(x: np.ndarray) -> np.ndarray:
    return 1.0 + 0.8 * np.sin(3.0 * x[:, 0])


def _sd(x: np.ndarray) -> np.ndarray:
    return 0.1 + 0.3 * x[:, 0]


@pytest.mark.parametrize("maximize", [False, True])
@pytest.mark.parametrize("incumbent", ["observed", "posterior_mean"])
@pytest.mark.parametrize("acq", ["pi", "ei", "lcb"])
def test_acquisition_equals_the_hand_computation(acq: str, incumbent: str, maximize: bool) -> None:
    opt = told(Known(Posterior(_mu, _sd), bounds=[(0.0, 1.0)], acquisition=acq, xi=0.07,
                     kappa=1.3, incumbent=incumbent, maximize=maximize), XS, YS)
    pts = [0.0, 0.13, 0.5, 0.77, 1.0]
    loss = [-y for y in YS] if maximize else YS
    if incumbent == "observed":
        best = min(loss)
    else:
        best = min(1.0 + 0.8 * math.sin(3.0 * x[0]) for x in XS)
    want = []
    for p in pts:
        mu, sd = 1.0 + 0.8 * math.sin(3.0 * p), 0.1 + 0.3 * p
        imp = best - mu - 0.07
        z = imp / sd
        want.append({"pi": phi_cdf(z), "ei": imp * phi_cdf(z) + sd * phi_pdf(z),
                     "lcb": -(mu - 1.3 * sd)}[acq])
    got = opt.acquisition_values(np.array(pts).reshape(-1, 1))
    assert got.shape == (5,)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize(("acq", "want"), [
    ("pi", phi_cdf(1.0)), ("ei", 1e-12 * phi_cdf(1.0) + 1e-12 * phi_pdf(1.0))])
def test_a_zero_std_is_floored_at_1e_12(acq: str, want: float) -> None:
    # incumbent 0, mean -1e-12, std 0: the improvement is 1e-12 = the floor, so z = 1
    opt = told(Known(Posterior(lambda x: -1e-12 + 0.0 * x[:, 0], lambda x: 0.0 * x[:, 0]),
                     bounds=[(0.0, 1.0)], acquisition=acq), [[0.2], [0.6]], [0.0, 3.0])
    got = opt.acquisition_values(np.array([[0.5]]))
    np.testing.assert_allclose(got, [want], rtol=1e-12)


def test_posterior_loss_is_the_model_mean() -> None:
    opt = Known(Posterior(_mu, _sd), bounds=[(0.0, 1.0)])
    x = np.array([[0.0], [0.25], [1.0]])
    np.testing.assert_array_equal(opt.posterior_loss(x), _mu(x))


# -- the maximum of the acquisition ------------------------------------------------------------

def test_one_parameter_candidates_are_the_2001_point_grid_and_the_parabola_is_exact() -> None:
    post = Posterior(lambda x: 3.0 * (x[:, 0] - 0.61234) ** 2, lambda x: 0.0 * x[:, 0])
    opt = told(Known(post, bounds=[(0.2, 1.4)], acquisition="lcb", n_initial=2),
               [[0.3], [1.2]], [1.0, 2.0])
    x = opt.ask()
    np.testing.assert_array_equal(post.calls[0], np.linspace(0.2, 1.4, 2001).reshape(-1, 1))
    assert x.shape == (1,)
    # the grid's best point is 0.6124 (step 6e-4); the parabola through it and its neighbours
    # is the objective itself, so its vertex is the true maximiser
    np.testing.assert_allclose(x, [0.61234], atol=1e-10)


@pytest.mark.parametrize(("c", "want"), [(-0.5, 0.2), (3.0, 1.4)])
def test_one_parameter_maximum_at_a_bound_stays_on_it(c: float, want: float) -> None:
    post = Posterior(lambda x: (x[:, 0] - c) ** 2, lambda x: 0.0 * x[:, 0])
    opt = told(Known(post, bounds=[(0.2, 1.4)], acquisition="lcb", n_initial=2),
               [[0.3], [1.2]], [1.0, 2.0])
    np.testing.assert_array_equal(opt.ask(), [want])


def test_two_parameters_sobol_candidates_then_l_bfgs_b_refines() -> None:
    bounds = np.array([[0.0, 1.0], [-2.0, 2.0]])
    # (the acquisition -mu is positive near its maximum: a refinement compared with the wrong
    # sign would never be taken)
    post = Posterior(lambda x: (x[:, 0] - 0.3141) ** 2 + 0.1 * (x[:, 1] - 0.777) ** 2 - 5.0,
                     lambda x: 0.0 * x[:, 0])
    opt = told(Known(post, bounds=bounds, acquisition="lcb", n_initial=2, seed=5),
               [[0.9, -1.5], [0.1, 1.5]], [1.0, 2.0])
    x = opt.ask()
    cand = initial_design(bounds, 2048, 6)  # seed + 1
    np.testing.assert_array_equal(post.calls[0], cand)
    assert all(c.shape == (1, 2) for c in post.calls[1:])  # L-BFGS-B: one point per call
    best_sobol = cand[np.argmin((cand[:, 0] - 0.3141) ** 2 + 0.1 * (cand[:, 1] - 0.777) ** 2)]
    err = np.abs(x - [0.3141, 0.777])
    assert np.all(err < 1e-4)
    assert np.max(err) < 0.1 * np.max(np.abs(best_sobol - [0.3141, 0.777]))
    # an optimum outside the box, coupled: the unconstrained one is (0.5, 3); on the bound
    # x1 = 2 the best x0 is 0.5 - 0.3 = 0.2 (a refinement ignoring the box, then clipped,
    # would give 0.5)
    post2 = Posterior(lambda x: (x[:, 0] - 0.5 - 0.3 * (x[:, 1] - 3.0)) ** 2
                      + (x[:, 1] - 3.0) ** 2, lambda x: 0.0 * x[:, 0])
    opt2 = told(Known(post2, bounds=bounds, acquisition="lcb", n_initial=2, seed=5),
                [[0.9, -1.5], [0.1, 1.5]], [1.0, 2.0])
    x2 = opt2.ask()
    assert x2[1] == 2.0 and abs(x2[0] - 0.2) < 1e-4


def test_the_blas_is_pinned_to_one_thread_while_asking() -> None:
    from threadpoolctl import threadpool_info

    seen: list[list[int]] = []

    def mu(x: np.ndarray) -> np.ndarray:
        if not seen:
            seen.append([int(i["num_threads"]) for i in threadpool_info()])
        return (x[:, 0] - 0.5) ** 2

    opt = told(Known(Posterior(mu, lambda x: 0.0 * x[:, 0]), bounds=[(0.0, 1.0)],
                     acquisition="lcb", n_initial=2), [[0.1], [0.9]], [1.0, 2.0])
    opt.ask()
    assert seen and all(n == 1 for n in seen[0])


def test_the_thread_controller_is_made_once(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(bo_module, "_CONTROLLER", [])  # a cold process
    opt = told(Known(Posterior(lambda x: (x[:, 0] - 0.5) ** 2, lambda x: 0.0 * x[:, 0]),
                     bounds=[(0.0, 1.0)], acquisition="lcb", n_initial=2),
               [[0.1], [0.9]], [1.0, 2.0])
    np.testing.assert_allclose(opt.ask(), [0.5], atol=1e-12)
    assert len(bo_module._CONTROLLER) == 1
    first = bo_module._CONTROLLER[0]
    opt.ask()
    assert len(bo_module._CONTROLLER) == 1 and bo_module._CONTROLLER[0] is first


# -- the tie-break ----------------------------------------------------------------------------

def test_a_flat_acquisition_sends_the_next_trial_farthest_from_every_trial() -> None:
    flat = Posterior(lambda x: 0.0 * x[:, 0] + 1.0, lambda x: 0.0 * x[:, 0] + 0.5)
    opt = told(Known(flat, bounds=[(0.0, 1.0)], acquisition="lcb", n_initial=2),
               [[0.2], [1.0]], [1.0, 2.0])
    np.testing.assert_allclose(opt.ask(), [0.6], atol=1e-9)  # gap 0.4 against 0.2 at x = 0


def test_tie_break_values_known_answer() -> None:
    """Ties within 1e-12·max(1, |top|) of the top (inclusive) get 1e-9·max(1, |top|)·gap, the gap
    the distance to the nearest trial in box widths; one top: the acquisition unchanged."""
    bounds = [(1.0, 2.0), (10.0, 20.0)]  # widths 1 and 10
    x = np.array([[1.5, 10.0], [1.0, 15.0], [2.0, 20.0], [1.2, 12.0], [1.9, 19.0]])
    obs = [[1.0, 10.0], [2.0, 10.0]]
    # gaps in box widths to the nearest trial: (0.5, 0) -> 0.5; (0, 0.5) -> 0.5; (0, 1) -> 1;
    # (0.2, 0.2) -> sqrt(0.08); (0.1, 0.9) -> sqrt(0.82)
    gap = np.array([0.5, 0.5, 1.0, np.sqrt(0.08), np.sqrt(0.82)])

    def known(top: float, deltas: list[float]) -> tuple[np.ndarray, np.ndarray]:
        vals = np.array([top - d for d in deltas])
        table = {tuple(p): v for p, v in zip(x.tolist(), vals, strict=True)}
        post = Posterior(lambda q: np.array([-table[tuple(p)] for p in q.tolist()]),
                         lambda q: 0.0 * q[:, 0])
        opt = told(Known(post, bounds=bounds, acquisition="lcb", kappa=0.0), obs, [1.0, 2.0])
        return vals, opt._acquisition_tie_broken(x)

    for top, scale in ((1.0, 1.0), (0.01, 1.0), (100.0, 100.0), (-100.0, 100.0)):
        tol = 1e-12 * scale
        vals, got = known(top, [0.0, 0.4 * tol, 0.9 * tol, 1.6 * tol, 3.0 * tol])
        np.testing.assert_array_equal(got, vals + 1e-9 * scale * np.array([1, 1, 1, 0, 0]) * gap)
    # exactly at the tolerance is a tie; two ties are ties
    vals = np.array([1.0, 1.0 - 1e-12 * 1.0, 0.5, 0.4, 0.3])
    vals, got = known(1.0, list(1.0 - vals))
    assert vals[1] == 1.0 - 1e-12
    np.testing.assert_array_equal(got, vals + 1e-9 * np.array([1, 1, 0, 0, 0]) * gap)
    vals, got = known(1.0, [0.0, 1e-6, 2e-6, 3e-6, 4e-6])  # one top: unchanged
    np.testing.assert_array_equal(got, vals)


def test_two_parameters_without_a_gradient_keep_the_best_candidate() -> None:
    """A piecewise-constant acquisition (the score of the nearest candidate): L-BFGS-B cannot
    move from its starts, so the answer is the best of the 2048 Sobol candidates itself."""
    bounds = np.array([[0.0, 1.0], [0.0, 1.0]])
    cand = initial_design(bounds, 2048, 1)
    score = np.random.default_rng(3).permutation(2048).astype(float)

    def mu(q: np.ndarray) -> np.ndarray:
        near = np.argmin(((q[:, None, :] - cand[None, :, :]) ** 2).sum(-1), axis=1)
        return np.asarray(-score[near])

    opt = told(Known(Posterior(mu, lambda q: 0.0 * q[:, 0]), bounds=bounds, acquisition="lcb",
                     kappa=0.0, n_initial=2, seed=0), [[0.5, 0.5], [0.6, 0.6]], [1.0, 2.0])
    np.testing.assert_array_equal(opt.ask(), cand[int(np.argmax(score))])


# -- recommendation ---------------------------------------------------------------------------

def test_recommend_is_the_posterior_mean_minimum_once_two_trials_exist() -> None:
    post = Posterior(lambda x: (x[:, 0] - 0.4321) ** 2, lambda x: 0.0 * x[:, 0] + 1.0)
    opt = Known(post, bounds=[(0.0, 1.0)], acquisition="pi")
    opt.tell([0.9], 5.0)
    np.testing.assert_array_equal(opt.recommend(), [0.9])  # one trial: the observed one
    assert post.calls == []
    opt.tell([0.1], 3.0)
    np.testing.assert_allclose(opt.recommend(), [0.4321], atol=1e-10)
    np.testing.assert_array_equal(opt.recommend(kind="observed"), [0.1])
    # the minimum shared by two neighbouring grid points: the parabola's vertex is half way
    g = np.linspace(0.0, 1.0, 2001)
    flat = Posterior(lambda x: np.where((x[:, 0] >= g[700]) & (x[:, 0] <= g[701]), 0.0, 1.0),
                     lambda x: 0.0 * x[:, 0])
    two = told(Known(flat, bounds=[(0.0, 1.0)]), [[0.9], [0.1]], [5.0, 3.0])
    np.testing.assert_allclose(two.recommend(), [g[700] + 0.5 * (g[1] - g[0])], atol=1e-15)
    # a vertex between the first two / last two grid points is refined too
    for v in (g[1] + 0.2 * g[1], g[1999] - 0.2 * g[1]):
        near = Posterior(lambda x, v=v: (x[:, 0] - v) ** 2, lambda x: 0.0 * x[:, 0])
        opt_v = told(Known(near, bounds=[(0.0, 1.0)]), [[0.9], [0.1]], [5.0, 3.0])
        np.testing.assert_allclose(opt_v.recommend(), [v], atol=1e-12)
    mx = told(Known(post, bounds=[(0.0, 1.0)], maximize=True), [[0.9], [0.1]], [5.0, 3.0])
    np.testing.assert_array_equal(mx.recommend(kind="observed"), [0.9])
    np.testing.assert_allclose(mx.recommend(), [0.4321], atol=1e-10)  # the model is of the loss


# -- the GP it fits ---------------------------------------------------------------------------

def _by_hand(gp: GaussianProcess, x_train: np.ndarray, y: np.ndarray, bounds: np.ndarray,
             x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 14–15 with the fitted hyper-parameters: RBF on the box-scaled inputs, y standardised."""
    sf2, ell, sn2 = np.exp(gp.theta_)
    s = (x_train - bounds[:, 0]) / (bounds[:, 1] - bounds[:, 0])
    q = (x - bounds[:, 0]) / (bounds[:, 1] - bounds[:, 0])

    def k(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.asarray(sf2 * np.exp(-0.5 * np.sum((a[:, None] - b[None]) ** 2, -1) / ell**2))

    ym, ys = y.mean(), y.std()
    kxx = k(s, s) + (sn2 + 1e-10) * np.eye(len(s))
    ks = k(q, s)
    mean = ym + ys * ks @ np.linalg.solve(kxx, (y - ym) / ys)
    var = sf2 - np.sum(ks * np.linalg.solve(kxx, ks.T).T, axis=1)
    return mean, ys * np.sqrt(np.maximum(var, 0.0))


@pytest.mark.parametrize("maximize", [False, True])
def test_the_model_is_the_configured_gp_of_the_loss(maximize: bool) -> None:
    bounds = np.array([[0.0, 2.0]])
    xs = [[0.1], [0.5], [0.9], [1.3], [1.9]]
    ys = [1.0, 0.2, -0.3, 0.4, 1.5]
    opt = told(BayesianOptimizer(bounds=bounds, n_initial=2, seed=3, min_length_scale=0.1,
                                 maximize=maximize), xs, ys)
    gp = opt.model()
    assert opt.model() is gp  # cached until the next tell
    assert (gp.kernel, gp.n_restarts, gp.min_length_scale) == ("rbf", 0, 0.1)
    assert gp.seed == (3 * 1_000_003 + 5) % 2**32
    np.testing.assert_array_equal(gp.bounds, bounds)
    loss = -np.array(ys) if maximize else np.array(ys)
    np.testing.assert_array_equal(gp.y_train_, loss)
    grid = np.linspace(0.0, 2.0, 9).reshape(-1, 1)
    mean, sd = gp.predict(grid, return_std=True)
    want_mean, want_sd = _by_hand(gp, np.array(xs), loss, bounds, grid)
    np.testing.assert_allclose(mean[:, 0], want_mean, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(sd[:, 0], want_sd, rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose(opt.posterior_loss(grid), want_mean, rtol=1e-6, atol=1e-9)
    opt.tell([1.0], 0.0)
    gp2 = opt.model()
    assert gp2 is not gp and gp2.X_train_.shape == (6, 1)
    assert gp2.seed == (3 * 1_000_003 + 6) % 2**32


def test_the_model_passes_kernel_and_restarts() -> None:
    opt = told(BayesianOptimizer(bounds=[(0.0, 1.0)], kernel="matern52", n_restarts=1, seed=2),
               [[0.1], [0.4], [0.8]], [1.0, 0.0, 2.0])
    gp = opt.model()
    assert (gp.kernel, gp.n_restarts, gp.seed) == ("matern52", 1, (2 * 1_000_003 + 3) % 2**32)
    ref = GaussianProcess(kernel="matern52", n_restarts=1, bounds=[(0.0, 1.0)],
                          min_length_scale=0.05, seed=gp.seed).fit((opt.X, opt.y))
    grid = np.linspace(0.0, 1.0, 7).reshape(-1, 1)
    np.testing.assert_allclose(gp.predict(grid), ref.predict(grid), rtol=1e-12)
    for seed in (2**32 - 1, 2**31):  # wraps into [0, 2^32)
        top = told(BayesianOptimizer(bounds=[(0.0, 1.0)], seed=seed), [[0.1], [0.9]], [1.0, 2.0])
        assert top.model().seed == (seed * 1_000_003 + 2) % 2**32
    with pytest.raises(DatasetFormatError, match="no trials to fit"):  # nothing cached yet
        BayesianOptimizer(bounds=[(0.0, 1.0)]).model()


# -- the posterior panel ----------------------------------------------------------------------

@pytest.mark.parametrize("maximize", [False, True])
def test_posterior_panel_fields(maximize: bool) -> None:
    post = Posterior(lambda x: (x[:, 0] - 0.25) ** 2, lambda x: 0.1 + 0.0 * x[:, 0])
    opt = told(Known(post, bounds=[(0.0, 1.0)], n_initial=3, acquisition="lcb", kappa=0.0,
                     maximize=maximize), [[0.1], [0.9]], [1.0, 2.0])
    early = posterior_panel(opt, title="t", n_grid=11)
    assert early.acquisition is None  # still in the design: no acquisition to show
    np.testing.assert_array_equal(early.next_x, initial_design(np.array([[0.0, 1.0]]), 3, 0)[2, 0])
    opt.tell([0.5], 0.0)
    panel = posterior_panel(opt, title="knee", true_opt=0.3, n_grid=11)
    grid = np.linspace(0.0, 1.0, 11)
    sign = -1.0 if maximize else 1.0
    assert panel.title == "knee" and panel.true_opt == 0.3
    np.testing.assert_array_equal(panel.grid, grid)
    np.testing.assert_allclose(panel.mean, sign * (grid - 0.25) ** 2)
    np.testing.assert_allclose(panel.std, np.full(11, 0.1))
    np.testing.assert_array_equal(panel.x_obs, [0.1, 0.9, 0.5])
    np.testing.assert_array_equal(panel.y_obs, [1.0, 2.0, 0.0])
    assert panel.acquisition is not None
    np.testing.assert_allclose(panel.acquisition, -((grid - 0.25) ** 2))
    assert panel.acquisition_name == "acquisition (lcb)"
    assert panel.next_x == pytest.approx(0.25, abs=1e-10)
    assert panel.recommended == pytest.approx(0.25, abs=1e-10)
    # the default grid has 400 points; with n_initial 1 the design is 2 trials, then the
    # acquisition is shown
    one = told(Known(post, bounds=[(0.0, 1.0)], n_initial=1, acquisition="lcb"),
               [[0.1], [0.9]], [1.0, 2.0])
    panel = posterior_panel(one, title="k")
    assert panel.grid.shape == (400,) and panel.acquisition is not None


def test_posterior_panel_refuses_two_parameters_or_one_trial() -> None:
    post = Posterior(_mu, _sd)
    two = told(Known(post, bounds=[(0.0, 1.0), (0.0, 1.0)]), [[0.1, 0.1], [0.5, 0.5]], [1.0, 2.0])
    with pytest.raises(ConfigError, match=r"2 parameter\(s\) and 2 trial\(s\)"):
        posterior_panel(two, title="x")
    one = told(Known(post, bounds=[(0.0, 1.0)]), [[0.1]], [1.0])
    with pytest.raises(ConfigError, match=r"needs one parameter and at least two trials, got 1 "
                                          r"parameter\(s\) and 1 trial\(s\)"):
        posterior_panel(one, title="x")
    assert post.calls == []


# -- a property -------------------------------------------------------------------------------

@settings(max_examples=25, deadline=None, derandomize=True)
@given(c=st.floats(0.0, 1.0), curv=st.floats(0.1, 10.0), lo=st.floats(-2.0, 0.0),
       width=st.floats(0.5, 3.0))
def test_one_parameter_ask_finds_any_parabola_vertex(c: float, curv: float, lo: float,
                                                      width: float) -> None:
    v = lo + c * width
    post = Posterior(lambda x: curv * (x[:, 0] - v) ** 2, lambda x: 0.0 * x[:, 0])
    opt = told(Known(post, bounds=[(lo, lo + width)], acquisition="lcb", n_initial=2),
               [[lo], [lo + width]], [1.0, 2.0])
    x = opt.ask()[0]
    step = width / 2000
    assert lo <= x <= lo + width
    if lo + step < v < lo + width - step:  # inside: the parabola through three points is exact
        assert abs(x - v) < 1e-9 * max(1.0, width)
    else:  # the best point is an end of the grid: not refined, within half a step
        assert abs(x - v) <= 0.5 * step * (1 + 1e-9)
