"""The learner contract, run against every learner in :data:`CASES`.

A new learner adds one :class:`Case` (a constructor, a tiny fitted-data factory, states to predict
on, bad configurations with the message they must produce); every test below then runs for it.
``test_every_registered_learner_has_a_case`` fails until it does.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from knee_tuples import knee_tuples

import learners
from gaitdata.errors import ConfigError, GaitDataError, NotFittedError, PolicyFormatError
from replay.systems.knee_fsm.problem import ACTION_NAMES, PHASES, action_bounds


def _arrays(seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1, 1, (30, 2))
    u = rng.uniform(-1, 1, (30, 3))
    return x, u, x @ np.array([[0.5, 0.1], [0.0, 0.4]]).T + u @ rng.normal(size=(3, 2)) * 0.5


def _strides(seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Stride tuples (x = S, u = d rad, cost, x' = S') of a toy subject whose error grows with d."""
    rng = np.random.default_rng(seed)
    n = 40
    x = rng.normal(0.0, 0.03, (n, 3))
    u = rng.uniform(0.01, 0.33, (n, 1))
    xn = np.column_stack([rng.normal(0, 0.02, n), -0.02 - 0.1 * u[:, 0], 0.02 + 0.05 * u[:, 0]])
    cost = 1e4 * xn[:, 0] ** 2 + 3282 * 1.5 * (xn[:, 1] ** 2 + xn[:, 2] ** 2)
    return x, u, cost, xn


@dataclass
class Case:
    make: Callable[[], learners.Learner]
    data: Callable[[], Any]
    states: Callable[[], np.ndarray]
    out_dim: int
    bad_configs: list[tuple[dict[str, Any], str]] = field(default_factory=list)


_QPI_BAD: list[tuple[dict[str, Any], str]] = [
    ({"gamma": 1.5}, "QuadraticPolicyIteration: gamma must be in (0, 1), got 1.5"),
    ({"gamma": 0.0}, "QuadraticPolicyIteration: gamma must be in (0, 1), got 0.0"),
    ({"max_iter": 0}, "QuadraticPolicyIteration: max_iter must be an integer in [1, inf), got 0"),
    ({"tol": -1.0}, "QuadraticPolicyIteration: tol must be in [0, inf), got -1.0"),
    ({"solver": "mosek"}, "QuadraticPolicyIteration: solver must be one of 'exact', 'cvxpy', got 'mosek'"),  # noqa: E501
    ({"evaluation": "td"}, "QuadraticPolicyIteration: evaluation must be one of 'lstd', 'residual'"),  # noqa: E501
    ({"Rx": [1.0, -1.0]}, "QuadraticPolicyIteration: Rx must be a positive vector (the diagonal)"),
    ({"Rx": [[1.0, 2.0], [2.0, 1.0]]}, "symmetric positive-definite matrix, got [[1.0, 2.0], [2.0, 1.0]]"),  # noqa: E501
    ({"action_bounds": [[1.0, -1.0]]}, "QuadraticPolicyIteration: action_bounds must be None or an array"),  # noqa: E501
    ({"normalize": "yes"}, "QuadraticPolicyIteration: normalize must be True or False, got 'yes'"),
]


def _frames(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    t = rng.uniform(0.0, 2.0 * np.pi, 300)
    x = np.column_stack([np.sin(t), np.cos(t)]) + 0.02 * rng.normal(size=(300, 2))
    return x, np.column_stack([np.sin(2.0 * t), np.cos(t) ** 2]) + 0.02 * rng.normal(size=(300, 2))


def _trials(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = rng.uniform(0.1, 1.0, (25, 1))
    return x, np.sin(7.0 * x[:, 0]) + 0.05 * rng.normal(size=25)


def _bc_frames(seed: int = 0) -> Any:
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1, 1, (64, 3))
    y = np.column_stack([np.sin(2 * x[:, 0]) + x[:, 1], x[:, 2] ** 2])
    from gaitdata.frames import Frames

    return Frames(x, y, x_names=["a_rad", "b_rad", "c_m"], y_names=["torque_nm", "force_n"],
                  episode=np.repeat(np.arange(4), 16))


CASES: dict[str, Case] = {
    "ADHDP": Case(
        make=lambda: learners.ADHDP(x_scale=[0.05, 0.05, 0.05], epochs=2, seed=3),
        data=_strides,
        states=lambda: np.random.default_rng(7).normal(0.0, 0.03, (6, 3)),
        out_dim=1,
        bad_configs=[
            ({"gamma": 1.0}, "ADHDP: gamma must be in (0, 1), got 1.0"),
            ({"hidden_critic": 0}, "ADHDP: hidden_critic must be an integer in [1, 256], got 0"),
            ({"x_scale": [1.0, -1.0, 1.0]}, "ADHDP: x_scale must be None or a vector of positive scales"),  # noqa: E501
            ({"tiers": {"beta_up": -1.0}}, "ADHDP: tiers must be valid tier-law settings"),
            ({"tiers": {"zeta1": 3}}, "ADHDP: tiers must be None or a mapping with keys from"),
            ({"explore": -0.1}, "ADHDP: explore must be in [0, inf), got -0.1"),
            ({"d0": 1.0}, "ADHDP: d0 must be below rho"),
            ({"windup_margin": -0.1}, "ADHDP: windup_margin must be in [0, inf), got -0.1"),
            ({"windup_margin": 0.2}, "ADHDP: windup_margin 0.2 rad leaves no band"),
        ],
    ),
    "BehaviourCloning": Case(
        make=lambda: learners.BehaviourCloning(hidden_sizes=(16,), epochs=3, batch_size=16),
        data=_bc_frames,
        states=lambda: np.random.default_rng(7).uniform(-1, 1, (5, 3)),
        out_dim=2,
        bad_configs=[
            ({"epochs": 0}, "BehaviourCloning: epochs must be an integer in [1, 100000], got 0"),
            ({"activation": "swish"}, "BehaviourCloning: activation must be one of 'relu', "
                                      "'tanh', 'elu', 'gelu', got 'swish'"),
            ({"hidden_sizes": []}, "BehaviourCloning: hidden_sizes must be a non-empty list of "
                                   "layer widths in [1, 4096], got []"),
            ({"learning_rate": 0.0}, "BehaviourCloning: learning_rate must be in (0, 1), got 0.0"),
            ({"validation_split": 0.95}, "BehaviourCloning: validation_split must be in [0, 0.9]"),
        ],
    ),
    "GMR": Case(
        make=lambda: learners.GMR(n_components=4, seed=0),
        data=_frames,
        states=lambda: np.random.default_rng(7).uniform(-1, 1, (9, 2)),
        out_dim=2,
        bad_configs=[
            ({"n_components": 0}, "GMR: n_components must be an integer in [1, inf), got 0"),
            ({"reg_covar": -1.0}, "GMR: reg_covar must be in [0, inf), got -1.0"),
            ({"init_params": "x"}, "GMR: init_params must be one of 'kmeans', 'k-means++'"),
            ({"seed": -1}, "GMR: seed must be an integer in [0, 4294967295], got -1"),
        ],
    ),
    "GaussianProcess": Case(
        make=lambda: learners.GaussianProcess(bounds=[(0.1, 1.0)]),
        data=_trials,
        states=lambda: np.random.default_rng(7).uniform(0.1, 1.0, (7, 1)),
        out_dim=1,
        bad_configs=[
            ({"kernel": "linear"}, "GaussianProcess: kernel must be one of 'rbf', 'matern52', got 'linear'"),  # noqa: E501
            ({"n_restarts": -1}, "GaussianProcess: n_restarts must be an integer in [0, 1000], got -1"),  # noqa: E501
            ({"bounds": [[1.0, 0.1]]}, "GaussianProcess: bounds must be None or a list of (low, high) pairs with low < high"),  # noqa: E501
            ({"optimizer": "adam"}, "GaussianProcess: optimizer must be one of 'multistart', 'lbfgs'"),  # noqa: E501
        ],
    ),
    "QuadraticPolicyIteration": Case(
        make=lambda: learners.QuadraticPolicyIteration(action_bounds=[[-0.3, 0.3]] * 3),
        data=_arrays,
        states=lambda: np.random.default_rng(5).uniform(-1, 1, (7, 2)),
        out_dim=3,
        bad_configs=_QPI_BAD,
    ),
    "PhasedPolicy": Case(
        make=lambda: learners.PhasedPolicy(base=learners.QuadraticPolicyIteration()),
        data=knee_tuples,
        states=lambda: np.random.default_rng(6).uniform(-0.05, 0.05, (5, 8)),
        out_dim=12,
        bad_configs=[
            ({"base": "pi"}, "PhasedPolicy: base must be an unfitted learner"),
            ({"phases": "STF"}, "PhasedPolicy: phases must be None or a list of distinct phase names"),  # noqa: E501
            ({"action_bounds": {"STF": [[0.0]]}}, "PhasedPolicy: action_bounds must be None or a mapping"),  # noqa: E501
            ({"phase_params": {"SWF": 0.1}}, "PhasedPolicy: phase_params must be None or a mapping"),  # noqa: E501
        ],
    ),
}

ids = sorted(CASES)


@pytest.fixture(params=ids)
def case(request: pytest.FixtureRequest) -> Case:
    return CASES[request.param]


def test_every_registered_learner_has_a_case() -> None:
    assert sorted(learners.REGISTRY) == ids


def test_fit_returns_self_and_predicts_shapes_and_dtypes(case: Case) -> None:
    model = case.make()
    assert model.fit(case.data()) is model
    assert model.is_fitted
    x = case.states()
    batch = model.predict(x)
    assert batch.shape == (x.shape[0], case.out_dim) and batch.dtype == np.float64
    single = model.predict(x[0])
    assert single.shape == (case.out_dim,)
    np.testing.assert_array_equal(single, batch[0])
    np.testing.assert_array_equal(model.act(x), batch)
    assert np.all(np.isfinite(batch))


def test_fitted_attributes_have_trailing_underscore(case: Case) -> None:
    model = case.make()
    before = set(vars(model))
    model.fit(case.data())
    public_new = {k for k in set(vars(model)) - before if not k.startswith("_")}
    assert public_new and all(k.endswith("_") for k in public_new)


def test_save_load_round_trip_gives_identical_predictions(case: Case, tmp_path: Path) -> None:
    model = case.make().fit(case.data())
    out = model.save(tmp_path / "pol")
    doc = json.loads((out / "policy.json").read_text())
    for key in ("learner", "format_version", "config", "features", "units", "normaliser",
                "data_hash", "toolkit_version", "evaluation", "weights"):
        assert key in doc, key
    assert doc["learner"] == type(model).__name__
    assert not list(out.glob("*.pkl")) and not list(out.glob("*.pickle"))
    back = learners.load(out)
    assert type(back) is type(model)
    x = case.states()
    np.testing.assert_array_equal(back.predict(x), model.predict(x))
    assert back.get_params().keys() == model.get_params().keys()
    # saving again over an artifact replaces it
    model.save(out)
    np.testing.assert_array_equal(learners.load(out).predict(x), model.predict(x))


def test_same_data_and_seed_give_the_same_result(case: Case) -> None:
    a = case.make().fit(case.data())
    b = case.make().fit(case.data())
    x = case.states()
    np.testing.assert_array_equal(a.predict(x), b.predict(x))


@pytest.mark.parametrize("what", ["predict", "save"])
def test_before_fit_raises_not_fitted(case: Case, what: str, tmp_path: Path) -> None:
    model = case.make()
    with pytest.raises(NotFittedError, match=f"{type(model).__name__}: cannot {what} before fit"):
        if what == "predict":
            model.predict(case.states())
        else:
            model.save(tmp_path / "x")
    assert not (tmp_path / "x").exists()


def test_bad_config_raises_uniform_messages(case: Case) -> None:
    assert case.bad_configs, "every learner lists at least one bad configuration"
    cls = type(case.make())
    for kwargs, message in case.bad_configs:
        with pytest.raises(ConfigError) as info:
            cls(**kwargs)
        assert any(p.startswith(message) or message in p for p in info.value.problems), (
            kwargs, info.value.problems)


def test_all_config_problems_reported_at_once() -> None:
    with pytest.raises(ConfigError) as info:
        learners.QuadraticPolicyIteration(gamma=2.0, max_iter=-1, solver="x")
    assert len(info.value.problems) == 3


def test_config_is_keyword_only(case: Case) -> None:
    cls = type(case.make())
    with pytest.raises(TypeError):
        cls(0.5)  # type: ignore[call-arg]


def _artifact(case: Case, tmp_path: Path) -> Path:
    return case.make().fit(case.data()).save(tmp_path / "pol")


def test_other_format_version_is_refused(case: Case, tmp_path: Path) -> None:
    out = _artifact(case, tmp_path)
    doc = json.loads((out / "policy.json").read_text())
    doc["format_version"] = 99
    (out / "policy.json").write_text(json.dumps(doc))
    with pytest.raises(PolicyFormatError, match="policy format version 99, this gaitdata reads version 1"):  # noqa: E501
        learners.load(out)


def test_foreign_files_are_refused(case: Case, tmp_path: Path) -> None:
    out = _artifact(case, tmp_path)
    (out / "policy.json").write_text(json.dumps({"name": "someone else's model"}))
    with pytest.raises(PolicyFormatError, match="not a gaitdata policy"):
        learners.load(out)
    (out / "policy.json").write_text("{not json")
    with pytest.raises(PolicyFormatError, match="not valid JSON"):
        learners.load(out)
    with pytest.raises(PolicyFormatError, match="not a policy artifact"):
        learners.load(tmp_path / "missing")


def test_damaged_weights_are_refused(case: Case, tmp_path: Path) -> None:
    out = _artifact(case, tmp_path)
    w = next(out.glob("weights.*"))
    data = bytearray(w.read_bytes())
    data[-1] ^= 0xFF
    w.write_bytes(bytes(data))
    with pytest.raises(PolicyFormatError, match="sha256 does not match"):
        learners.load(out)


def test_unknown_learner_name_is_refused(case: Case, tmp_path: Path) -> None:
    out = _artifact(case, tmp_path)
    doc = json.loads((out / "policy.json").read_text())
    doc["learner"] = "NoSuchLearner"
    (out / "policy.json").write_text(json.dumps(doc))
    with pytest.raises(PolicyFormatError, match="unknown learner 'NoSuchLearner'"):
        learners.load(out)


def test_save_refuses_to_overwrite_a_foreign_directory(case: Case, tmp_path: Path) -> None:
    model = case.make().fit(case.data())
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "thesis.tex").write_text("precious")
    with pytest.raises(GaitDataError, match="not a policy artifact; refusing to overwrite"):
        model.save(foreign)
    assert (foreign / "thesis.tex").read_text() == "precious"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine"]  # no temp dirs left


def test_phased_knee_policy_matches_the_replay_contract() -> None:
    pol = learners.PhasedPolicy().fit(knee_tuples())
    assert pol.action_names_ == list(ACTION_NAMES)
    assert pol.state_names_[:2] == ["STF.peak_error_rad", "STF.duration_error"]
    x8 = np.random.default_rng(1).uniform(-0.2, 0.2, (50, 8))
    u12 = pol.predict(x8)
    lo = np.concatenate([action_bounds(p)[:, 0] for p in PHASES])
    hi = np.concatenate([action_bounds(p)[:, 1] for p in PHASES])
    assert np.all(u12 >= lo) and np.all(u12 <= hi)
    # each phase's block depends only on that phase's states
    x_other = x8.copy()
    x_other[:, 2:] = 0.0
    np.testing.assert_array_equal(pol.predict(x_other)[:, :3], u12[:, :3])
    with pytest.raises(ConfigError, match=r"predict expects x of shape \(8,\) or \(B, 8\)"):
        pol.predict(np.zeros(6))
