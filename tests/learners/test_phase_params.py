"""PhasedPolicy ``phase_params``: per-phase overrides of the base learner's configuration."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from knee_tuples import knee_tuples

import learners
from gaitdata.errors import ConfigError
from learners.phased import from_config

RU_SWF = (0.1, 0.1, 1.0)


def test_the_override_reaches_only_its_phase_and_equals_a_separate_fit() -> None:
    ts = knee_tuples()
    pol = learners.PhasedPolicy(
        base=learners.QuadraticPolicyIteration(gamma=0.9), phase_params={"SWF": {"Ru": RU_SWF}}
    ).fit(ts)
    swf = pol.policies_["SWF"]
    assert isinstance(swf, learners.QuadraticPolicyIteration)
    np.testing.assert_array_equal(swf.Ru, RU_SWF)
    assert swf.gamma == 0.9  # the rest of the base configuration is kept
    for p in ("STF", "STE", "SWE"):
        assert pol.policies_[p].get_params()["Ru"] is None
    # known answer: the SWF policy is the one fitted alone with that configuration
    from replay.systems.knee_fsm.problem import action_bounds

    alone = learners.QuadraticPolicyIteration(
        gamma=0.9, Ru=RU_SWF, action_bounds=action_bounds("SWF")
    ).fit(ts.select("SWF"))
    x = np.random.default_rng(1).uniform(-0.1, 0.1, (9, 2))
    np.testing.assert_array_equal(swf.predict(x), alone.predict(x))
    plain = learners.PhasedPolicy(base=learners.QuadraticPolicyIteration(gamma=0.9)).fit(ts)
    assert not np.allclose(plain.policies_["SWF"].predict(x), alone.predict(x))


def test_phase_params_are_in_the_artifact_config_and_survive_save_load(tmp_path: Path) -> None:
    pol = learners.PhasedPolicy(phase_params={"SWF": {"Ru": list(RU_SWF)}}).fit(knee_tuples())
    out = pol.save(tmp_path / "p")
    doc = json.loads((Path(out) / "policy.json").read_text())
    assert doc["config"]["phase_params"] == {"SWF": {"Ru": list(RU_SWF)}}
    back = learners.load(out)
    assert isinstance(back, learners.PhasedPolicy)
    np.testing.assert_array_equal(back.policies_["SWF"].get_params()["Ru"], RU_SWF)
    x = np.random.default_rng(2).uniform(-0.1, 0.1, (6, 8))
    np.testing.assert_array_equal(back.predict(x), pol.predict(x))


def test_gait_fit_config_table_builds_the_same_policy() -> None:
    ts = knee_tuples()
    pol = from_config(
        learners.QuadraticPolicyIteration,
        {"gamma": 0.95, "safe_range": "knee", "phase_params": {"SWF": {"Ru": list(RU_SWF)}}},
        ts,
    )
    assert isinstance(pol, learners.PhasedPolicy)
    assert pol.phase_params == {"SWF": {"Ru": list(RU_SWF)}}
    assert pol.uses_settings


def test_bad_phase_params_are_refused_with_what_to_do() -> None:
    with pytest.raises(ConfigError, match=r"phase_params\['SWF'\] has 'rho'; expected parameters"):
        learners.PhasedPolicy(phase_params={"SWF": {"rho": 1.0}})
    with pytest.raises(ConfigError, match="per-phase action bounds go in action_bounds"):
        learners.PhasedPolicy(phase_params={"SWF": {"action_bounds": [[0, 1]] * 3}})
    with pytest.raises(ConfigError, match="QuadraticPolicyIteration: gamma must be"):
        learners.PhasedPolicy(phase_params={"SWF": {"gamma": 2.0}})
    with pytest.raises(ConfigError, match=r"phase_params for phase\(s\) XYZ that the tuples"):
        learners.PhasedPolicy(phase_params={"XYZ": {"gamma": 0.5}}).fit(knee_tuples())
    with pytest.raises(ConfigError, match="phase_params need tuples with phase labels"):
        ts = knee_tuples().select("STF")
        ts.phase = np.full(len(ts), "")
        from_config(learners.QuadraticPolicyIteration, {"phase_params": {"STF": {}}}, ts)
