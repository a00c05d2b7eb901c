"""Ask/tell optimisers: the fixed interface, PI/EI/LCB by formula, exact resume, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.special import ndtr
from scipy.stats import qmc

import learners
from gaitdata.errors import ConfigError, PolicyFormatError
from learners.objectives import bump_objective


def _f(x: np.ndarray) -> float:
    return float(np.sin(8.0 * x[0]) + 0.5 * x[0])


def _run(opt: learners.AskTellOptimizer, n: int, seed: int = 1) -> learners.AskTellOptimizer:
    rng = np.random.default_rng(seed)
    for _ in range(n):
        x = opt.ask()
        opt.tell(x, _f(x) + 0.05 * rng.normal())
    return opt


def test_the_issue_interface() -> None:
    opt = learners.BayesianOptimizer(bounds=[(0.1, 1.0)], n_initial=6, acquisition="pi", seed=0)
    x = opt.ask()
    assert isinstance(x, np.ndarray) and x.shape == (1,) and 0.1 <= x[0] <= 1.0
    opt.tell(x, 1.23)
    _run(opt, 9)
    rec = opt.recommend()
    assert rec.shape == (1,) and 0.1 <= rec[0] <= 1.0
    assert opt.recommend(kind="observed")[0] in opt.X[:, 0]
    assert abs(rec[0] - 0.589) < 0.05  # the minimum of sin(8x) + x/2 on [0.1, 1]


def test_initial_design_is_scrambled_sobol_and_ask_is_pure() -> None:
    opt = learners.BayesianOptimizer(bounds=[(0.1, 1.0)], n_initial=6, seed=3)
    sobol = 0.1 + 0.9 * qmc.Sobol(d=1, scramble=True, seed=3).random_base2(3)[:6, 0]
    asked = []
    for k in range(6):
        x = opt.ask()
        np.testing.assert_array_equal(opt.ask(), x)  # asking again without a tell: same point
        asked.append(x[0])
        opt.tell(x, float(k))
    np.testing.assert_array_equal(asked, sobol)
    assert len({int(a * 8 // 0.9) for a in np.asarray(asked) - 0.1}) == 6  # 6 of 8 strata


@pytest.mark.parametrize("acq", ["pi", "ei", "lcb"])
@pytest.mark.parametrize("incumbent", ["observed", "posterior_mean"])
def test_acquisitions_by_formula(acq: str, incumbent: str) -> None:
    opt = _run(learners.BayesianOptimizer(bounds=[(0.1, 1.0)], acquisition=acq, xi=0.02,
                                          incumbent=incumbent, kappa=1.5, seed=2), 8)
    grid = np.linspace(0.1, 1.0, 50).reshape(-1, 1)
    mu, sd = opt.model().predict(grid, return_std=True)
    mu, sd = mu[:, 0], sd[:, 0]
    best = opt.y.min() if incumbent == "observed" else opt.model().predict(opt.X)[:, 0].min()
    z = (best - mu - 0.02) / sd
    want = {"pi": ndtr(z), "ei": (best - mu - 0.02) * ndtr(z) + sd * np.exp(-z * z / 2)
            / np.sqrt(2 * np.pi), "lcb": -(mu - 1.5 * sd)}[acq]
    np.testing.assert_allclose(opt.acquisition_values(grid), want, rtol=1e-10, atol=1e-12)
    nxt = opt.ask()
    fine = np.linspace(0.1, 1.0, 2001).reshape(-1, 1)
    assert opt.acquisition_values(nxt.reshape(1, 1))[0] >= opt.acquisition_values(fine).max() - 1e-9


def test_maximize_mirrors_minimize() -> None:
    a = learners.BayesianOptimizer(bounds=[(0.1, 1.0)], seed=4)
    b = learners.BayesianOptimizer(bounds=[(0.1, 1.0)], seed=4, maximize=True)
    rng = np.random.default_rng(0)
    for _ in range(9):
        xa, xb = a.ask(), b.ask()
        np.testing.assert_allclose(xa, xb, atol=1e-12)
        y = _f(xa) + 0.05 * rng.normal()
        a.tell(xa, y)
        b.tell(xb, -y)
    np.testing.assert_allclose(a.recommend(), b.recommend(), atol=1e-9)


@pytest.mark.parametrize("name", ["bo", "greedy", "random"])
def test_state_saves_and_resumes_exactly(name: str, tmp_path: Path) -> None:
    cls = learners.OPTIMIZERS[name]
    opt = _run(cls(bounds=[(0.1, 1.0)], seed=5), 8)
    path = opt.save(tmp_path / "state.json")
    back = learners.load_optimizer(path)
    assert type(back) is cls and back.config_json() == opt.config_json()
    np.testing.assert_array_equal(back.X, opt.X)
    np.testing.assert_array_equal(back.y, opt.y)
    _run(opt, 4, seed=9)
    _run(back, 4, seed=9)
    np.testing.assert_array_equal(back.X, opt.X)  # bit-identical continuation
    np.testing.assert_array_equal(back.recommend(), opt.recommend())
    assert json.loads(path.read_text())["format"] == "gaitdata.optimizer"


@given(x=st.floats(-10, 10), y=st.one_of(st.floats(allow_nan=True), st.just(float("nan"))))
def test_bad_tells_raise_and_change_nothing(x: float, y: float) -> None:
    opt = learners.RandomSearch(bounds=[(0.1, 1.0)])
    opt.tell([0.5], 1.0)
    bad = not (0.1 <= x <= 1.0) or not np.isfinite(y)
    if bad:
        with pytest.raises(ConfigError):
            opt.tell([x], y)
        assert opt.n_trials == 1
    else:
        opt.tell([x], y)
        assert opt.n_trials == 2


def test_bad_input_messages(tmp_path: Path) -> None:
    opt = learners.BayesianOptimizer(bounds=[(0.1, 1.0)])
    with pytest.raises(ConfigError, match=r"x\[0\] = 1.5 is outside the bounds \[0.1, 1\]"):
        opt.tell(1.5, 0.0)
    with pytest.raises(ConfigError, match="y must be finite, got nan"):
        opt.tell(0.5, float("nan"))
    with pytest.raises(ConfigError, match="x must have 1 value"):
        opt.tell([0.5, 0.6], 0.0)
    with pytest.raises(ConfigError) as info:
        learners.BayesianOptimizer(bounds=[(1.0, 0.1)], acquisition="ucb", n_initial=0)
    assert len(info.value.problems) == 3
    assert "BayesianOptimizer: acquisition must be one of 'pi', 'ei', 'lcb', got 'ucb'" in (
        info.value.problems)
    with pytest.raises(ConfigError, match="tunes one parameter"):
        learners.GreedySearch(bounds=[(0, 1), (0, 1)])
    damaged = tmp_path / "s.json"
    damaged.write_text('{"format": "gaitdata.optimizer", "format_vers')
    with pytest.raises(PolicyFormatError, match="not valid JSON"):
        learners.load_optimizer(damaged)


def test_greedy_follows_eq_21() -> None:
    g = learners.GreedySearch(bounds=[(0.1, 1.0)], x0=0.5, maximize=True)
    seq = []
    for j in [1.0, 2.0, 1.5, 1.7, 1.0]:  # J: better, worse, better, worse
        x = g.ask()
        seq.append(round(float(x[0]), 10))
        g.tell(x, j)
    # 0.5 -> +0.1 (second trial) -> improved: keep going up -> worse: turn down -> improved
    # (down was better): keep going down -> worse: turn up
    assert seq == [0.5, 0.6, 0.7, 0.6, 0.5]
    assert round(float(g.ask()[0]), 10) == 0.6
    edge = learners.GreedySearch(bounds=[(0.1, 1.0)], x0=1.0)
    edge.tell(edge.ask(), 0.0)
    assert edge.ask()[0] == pytest.approx(0.9)  # reflected at the upper bound


def test_random_search_is_seeded_and_inside() -> None:
    a = _run(learners.RandomSearch(bounds=[(0.1, 1.0), (-2.0, 2.0)], seed=1), 0)
    xs = []
    for _ in range(30):
        x = a.ask()
        xs.append(x)
        a.tell(x, float(x.sum()))
    xs_arr = np.array(xs)
    assert np.all(xs_arr[:, 0] >= 0.1) and np.all(xs_arr[:, 0] <= 1.0)
    b = learners.RandomSearch(bounds=[(0.1, 1.0), (-2.0, 2.0)], seed=1)
    np.testing.assert_array_equal(b.ask(), xs_arr[0])


def test_two_parameters() -> None:
    opt = learners.BayesianOptimizer(bounds=[(0.0, 1.0), (0.0, 1.0)], n_initial=8, seed=0)
    for _ in range(14):
        x = opt.ask()
        opt.tell(x, float((x[0] - 0.3) ** 2 + (x[1] - 0.7) ** 2))
    assert np.linalg.norm(opt.recommend() - [0.3, 0.7]) < 0.1


def test_bo_beats_random_search_on_unseen_objectives() -> None:
    """A small, honest version of bench/bench_bo.py: 6 + 15 trials, seeds the bench never uses."""
    regrets = {"bo": [], "random": []}
    for seed in range(4):
        obj = bump_objective(seed, low=0.1, high=1.0)
        for name in regrets:
            opt = learners.OPTIMIZERS[name](bounds=[(0.1, 1.0)], seed=seed)
            rng = np.random.default_rng([seed, 1])
            for _ in range(21):
                x = opt.ask()
                opt.tell(x, obj.sample(float(x[0]), rng))
            regrets[name].append(obj.regret(float(opt.recommend()[0])))
    assert np.mean(regrets["bo"]) < np.mean(regrets["random"])
