"""Closed-loop validation on the real knee-fsm simulator, with real policy artifacts.

The issue's Done-when: "a deliberately bad policy (e.g. one that always raises swing stiffness by
the maximum step, or one whose updates violate the bounds) fails `gait replay` with exit status 1
and names the gate". The bad policies here are real learners saved as real artifacts and loaded
by ``gait replay`` through ``learners.load``.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pytest
from numpy.typing import NDArray

import learners
from learners.base import Learner
from replay.gates import gate_names
from replay.simulated import artifact_sha256, validate
from replay.simulators import make
from replay.systems.knee_fsm.problem import ACTION_NAMES, TABLE_I_BOUNDS

SWF_K = ACTION_NAMES.index("SWF.stiffness_nm_per_rad")


class ConstantStep(Learner):
    """A 'learner' whose every update is the same increment (fit ignores the data)."""

    factor: ClassVar[float] = 1.0
    _fitted_attrs: ClassVar[tuple[str, ...]] = ("step_",)

    def __init__(self) -> None:
        self._set_params()

    def fit(self, data: Any) -> ConstantStep:
        step = np.zeros(12)
        step[SWF_K] = self.factor * TABLE_I_BOUNDS["SWF"][0, 1]  # raise SWF stiffness
        self.step_ = step
        return self

    def predict(self, x: Any) -> NDArray[np.float64]:
        self._check_fitted("predict")
        x = np.atleast_2d(np.asarray(x, dtype=np.float64))
        return np.tile(self.step_, (x.shape[0], 1))

    def _fitted_state(self) -> tuple[dict[str, Any], dict[str, NDArray[Any]]]:
        doc = {
            "features": {"state": [], "action": list(ACTION_NAMES)},
            "units": {},
            "normaliser": None,
            "data_hash": "none",
            "evaluation": "none",
        }
        return doc, {"step": self.step_}

    @classmethod
    def _restore(
        cls, config: dict[str, Any], doc: Mapping[str, Any], arrays: Mapping[str, NDArray[Any]]
    ) -> ConstantStep:
        obj = cls()
        obj.step_ = np.asarray(arrays["step"], dtype=np.float64)
        return obj


class AlwaysRaiseSwingStiffness(ConstantStep):
    """The maximum Table I step of SWF stiffness at every update, nothing else."""


class OutOfBoundsSwingStiffness(ConstantStep):
    """Five times the Table I step: every update violates the bounds."""

    factor: ClassVar[float] = 5.0


def _save(cls: type[ConstantStep], monkeypatch: pytest.MonkeyPatch, path: Path) -> Path:
    monkeypatch.setitem(learners.REGISTRY, cls.__name__, cls)  # loadable only inside this test
    cls().fit(None).save(path)
    return path


def test_bad_policy_max_step_fails_gait_replay(
    run_gait: Any, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    art = _save(AlwaysRaiseSwingStiffness, monkeypatch, tmp_path / "bad")
    status, out, err = run_gait(
        "replay",
        art,
        "--sim",
        "knee-fsm",
        "--episodes",
        "3",
        "--seed",
        "0",
        "--report",
        tmp_path / "rep",
    )
    assert status == 1, out + err
    assert "FAILED" in out and "gait replay: gate convergence failed" in err
    d = json.loads((tmp_path / "rep" / "report.json").read_text())
    assert d["passed"] is False and "convergence" in d["failed_gates"]
    assert d["policy"]["sha256"] == artifact_sha256(art)
    assert d["policy"]["learner"] == "AlwaysRaiseSwingStiffness"
    # every update is exactly at the Table I bound: allowed, but the stiffness only ever rises
    assert "action_bounds" not in d["failed_gates"]
    imp = np.asarray(d["episodes"][0]["settings"])
    np.testing.assert_allclose(np.diff(imp[:, SWF_K]), TABLE_I_BOUNDS["SWF"][0, 1])


def test_bad_policy_out_of_bounds_names_action_bounds(
    run_gait: Any, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    art = _save(OutOfBoundsSwingStiffness, monkeypatch, tmp_path / "oob")
    status, out, err = run_gait("replay", art, "--episodes", "2", "--json")
    assert status == 1
    d = json.loads(out)
    assert {"action_bounds", "rate_limit"} <= set(d["failed_gates"])
    assert "gait replay: gate action_bounds failed (40 violations)" in err  # 2 episodes x 20
    assert "SWF.stiffness_nm_per_rad" in err


def test_real_sim_zero_policy_is_deterministic_and_safe() -> None:
    class Zero:
        def predict(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
            return np.zeros((np.atleast_2d(x).shape[0], 12))

    a = validate(Zero(), "knee-fsm", episodes=2, updates=3, seed=5)
    b = validate(Zero(), "knee-fsm", episodes=2, updates=3, seed=5)
    np.testing.assert_array_equal(a.trajectories.state, b.trajectories.state)
    sim = make("knee-fsm")
    assert [g.name for g in a.gates] == gate_names(sim.spec, sim.gates())
    assert [g.name for g in a.gates] == [
        "action_bounds", "rate_limit", "safe_range", "knee_range_of_motion", "torque_limit",
        "finite", "convergence",
    ]
    t = a.trajectories
    assert (
        t.state.shape == (2, 14, 8)
        and t.signals["knee_min_rad"].shape[2] == a.config["sim"]["cycles_per_update"]
    )
    assert np.all(t.settings == t.settings[:, :1])  # nothing applied
    for name in (
        "action_bounds",
        "rate_limit",
        "safe_range",
        "finite",
        "torque_limit",
        "knee_range_of_motion",
    ):
        assert a.gate(name).passed, a.gate(name).violations[:3]
    # initial errors of a few degrees, as the paper's sessions (3-7°)
    assert 0.5 < np.degrees(np.abs(t.state[:, 0, 0::2]).max()) < 15
