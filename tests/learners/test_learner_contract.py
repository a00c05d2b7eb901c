"""The learner contract, run by :func:`learners.check_learner` over every learner of the registry
(:func:`learners.learner_classes`: the project's own entry points and any other installed
distribution's), each on its own ``example_data`` — a new learner needs no edit here.

Beside it: the refusals of damaged or foreign artifacts (on each learner's example artifact) and,
per built-in learner, the uniform messages of bad configurations.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from knee_tuples import knee_tuples

import learners
from gaitdata import registry
from gaitdata.errors import ConfigError, GaitDataError, PolicyFormatError
from learners.base import ExampleData, Learner, learner_classes, unregister
from learners.check import learner_checks
from replay.systems.knee_fsm.problem import ACTION_NAMES, PHASES, action_bounds

CLASSES = learner_classes()
NAMES = sorted(CLASSES)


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

# per built-in learner: bad configurations and the message each must produce
BAD_CONFIGS: dict[str, list[tuple[dict[str, Any], str]]] = {
    "ADHDP": [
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
    "BehaviourCloning": [
        ({"epochs": 0}, "BehaviourCloning: epochs must be an integer in [1, 100000], got 0"),
        ({"activation": "swish"}, "BehaviourCloning: activation must be one of 'relu', "
                                  "'tanh', 'elu', 'gelu', got 'swish'"),
        ({"hidden_sizes": []}, "BehaviourCloning: hidden_sizes must be a non-empty list of "
                               "layer widths in [1, 4096], got []"),
        ({"learning_rate": 0.0}, "BehaviourCloning: learning_rate must be in (0, 1), got 0.0"),
        ({"validation_split": 0.95}, "BehaviourCloning: validation_split must be in [0, 0.9]"),
    ],
    "GMR": [
        ({"n_components": 0}, "GMR: n_components must be an integer in [1, inf), got 0"),
        ({"reg_covar": -1.0}, "GMR: reg_covar must be in [0, inf), got -1.0"),
        ({"init_params": "x"}, "GMR: init_params must be one of 'kmeans', 'k-means++'"),
        ({"seed": -1}, "GMR: seed must be an integer in [0, 4294967295], got -1"),
    ],
    "GaussianProcess": [
        ({"kernel": "linear"}, "GaussianProcess: kernel must be one of 'rbf', 'matern52', got 'linear'"),  # noqa: E501
        ({"n_restarts": -1}, "GaussianProcess: n_restarts must be an integer in [0, 1000], got -1"),
        ({"bounds": [[1.0, 0.1]]}, "GaussianProcess: bounds must be None or a list of (low, high) pairs with low < high"),  # noqa: E501
        ({"optimizer": "adam"}, "GaussianProcess: optimizer must be one of 'multistart', 'lbfgs'"),
    ],
    "PhasedPolicy": [
        ({"base": "pi"}, "PhasedPolicy: base must be an unfitted learner"),
        ({"phases": "STF"}, "PhasedPolicy: phases must be None or a list of distinct phase names"),
        ({"action_bounds": {"STF": [[0.0]]}}, "PhasedPolicy: action_bounds must be None or a mapping"),  # noqa: E501
        ({"phase_params": {"SWF": 0.1}}, "PhasedPolicy: phase_params must be None or a mapping"),
    ],
    "QuadraticPolicyIteration": _QPI_BAD,
}


@pytest.mark.parametrize("check", learner_checks())
@pytest.mark.parametrize("name", NAMES)
def test_check_learner(name: str, check: str, tmp_path: Path) -> None:
    assert learners.check_learner(CLASSES[name], checks=[check], tmp_dir=tmp_path) == [check]


def test_check_learner_runs_every_check_and_takes_an_instance(tmp_path: Path) -> None:
    model = learners.QuadraticPolicyIteration(gamma=0.9, action_bounds=[[-0.2, 0.2]] * 3)
    assert learners.check_learner(model, tmp_dir=tmp_path) == learner_checks()


class Forgetful(learners.QuadraticPolicyIteration):
    """QPI whose loaded copy predicts zeros (a broken round trip)."""

    def predict(self, x: Any) -> np.ndarray:
        out = super().predict(x)
        return np.zeros_like(out) if self.__dict__.get("loaded_", False) else out

    @classmethod
    def _restore(cls, config: dict[str, Any], doc: Any, arrays: Any) -> Any:
        obj = super()._restore(config, doc, arrays)
        obj.loaded_ = True
        return obj


def test_check_learner_names_the_learner_and_the_failed_check(tmp_path: Path) -> None:
    learners.register(Forgetful)
    assert learners.cli_learner("pi") is learners.QuadraticPolicyIteration  # not shadowed
    try:
        with pytest.raises(AssertionError, match=r"check_learner\(Forgetful\): round_trip"):
            learners.check_learner(Forgetful, checks=["save_load"], tmp_dir=tmp_path)
    finally:
        unregister(Forgetful)
    assert "Forgetful" not in registry.names("learners")
    with pytest.raises(ConfigError, match="unknown check"):
        learners.check_learner(learners.GMR, checks=["nope"])


def test_every_builtin_learner_is_declared_and_has_example_data() -> None:
    declared = {n for n, e in registry.entries("learners").items() if e.distribution == "gaitdata"}
    assert {"pi", "phased", "gmr", "bc", "gp", "adhdp"} <= declared
    for name in declared:
        assert isinstance(CLASSES[name].example_data(0), ExampleData), name
    assert learners.REGISTRY["PhasedPolicy"] is learners.PhasedPolicy  # by artifact name
    assert sorted(learners.cli_learners()) == sorted(n for n in CLASSES if CLASSES[n].cli_name)


def _fitted(name: str) -> Learner:
    cls = CLASSES[name]
    ex = cls.example_data(0)
    return cls(**dict(ex.params)).fit(ex.data)


@pytest.mark.parametrize("name", NAMES)
def test_other_format_version_is_refused(name: str, tmp_path: Path) -> None:
    out = _fitted(name).save(tmp_path / "pol")
    doc = json.loads((out / "policy.json").read_text())
    doc["format_version"] = 99
    (out / "policy.json").write_text(json.dumps(doc))
    with pytest.raises(PolicyFormatError, match="policy format version 99, this gaitdata reads version 1"):  # noqa: E501
        learners.load(out)


@pytest.mark.parametrize("name", NAMES)
def test_foreign_files_are_refused(name: str, tmp_path: Path) -> None:
    out = _fitted(name).save(tmp_path / "pol")
    (out / "policy.json").write_text(json.dumps({"name": "someone else's model"}))
    with pytest.raises(PolicyFormatError, match="not a gaitdata policy"):
        learners.load(out)
    (out / "policy.json").write_text("{not json")
    with pytest.raises(PolicyFormatError, match="not valid JSON"):
        learners.load(out)
    with pytest.raises(PolicyFormatError, match="not a policy artifact"):
        learners.load(tmp_path / "missing")


@pytest.mark.parametrize("name", NAMES)
def test_damaged_weights_are_refused(name: str, tmp_path: Path) -> None:
    out = _fitted(name).save(tmp_path / "pol")
    w = next(out.glob("weights.*"))
    data = bytearray(w.read_bytes())
    data[-1] ^= 0xFF
    w.write_bytes(bytes(data))
    with pytest.raises(PolicyFormatError, match="sha256 does not match"):
        learners.load(out)


@pytest.mark.parametrize("name", NAMES)
def test_unknown_learner_name_is_refused(name: str, tmp_path: Path) -> None:
    out = _fitted(name).save(tmp_path / "pol")
    doc = json.loads((out / "policy.json").read_text())
    doc["learner"] = "NoSuchLearner"
    (out / "policy.json").write_text(json.dumps(doc))
    with pytest.raises(PolicyFormatError, match=r"unknown learner 'NoSuchLearner'.*GMR"):
        learners.load(out)


@pytest.mark.parametrize("name", NAMES)
def test_save_refuses_to_overwrite_a_foreign_directory(name: str, tmp_path: Path) -> None:
    model = _fitted(name)
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "thesis.tex").write_text("precious")
    with pytest.raises(GaitDataError, match="not a policy artifact; refusing to overwrite"):
        model.save(foreign)
    assert (foreign / "thesis.tex").read_text() == "precious"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine"]  # no temp dirs left


@pytest.mark.parametrize("name", sorted(BAD_CONFIGS))
def test_bad_config_raises_uniform_messages(name: str) -> None:
    cls = learners.REGISTRY[name]
    for kwargs, message in BAD_CONFIGS[name]:
        with pytest.raises(ConfigError) as info:
            cls(**kwargs)
        assert any(p.startswith(message) or message in p for p in info.value.problems), (
            kwargs, info.value.problems)


def test_all_config_problems_reported_at_once() -> None:
    with pytest.raises(ConfigError) as info:
        learners.QuadraticPolicyIteration(gamma=2.0, max_iter=-1, solver="x")
    assert len(info.value.problems) == 3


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
