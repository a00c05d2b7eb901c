"""The paper's protocol pieces for the knee: the safe-range-aware policy in the closed loop, the
per-episode report fields, and training sessions from several simulated people."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import learners
from gaitdata.errors import ConfigError
from gaitdata.tuples import TupleSet
from replay.report import write_report
from replay.simulated import validate
from replay.systems.knee_fsm.problem import (
    IMPEDANCE_PARAMS,
    PHASES,
    SAFE_RANGE,
    STATE_NAMES,
    action_bounds,
)
from replay.systems.knee_fsm.record import record_sessions

SAFE = {p: SAFE_RANGE[3 * i : 3 * i + 3] for i, p in enumerate(PHASES)}
HI = np.concatenate([action_bounds(p)[:, 1] for p in PHASES])


class PushUp:
    """Always the largest increase of every parameter: leaves the safe range in a few updates."""

    def __init__(self, aware: bool) -> None:
        self.uses_settings = aware
        self.seen: list[np.ndarray] = []

    def predict(self, x: np.ndarray, settings: np.ndarray | None = None) -> np.ndarray:
        n = np.atleast_2d(x).shape[0]
        if settings is None:
            return np.tile(HI, (n, 1))
        self.seen.append(np.array(settings))
        return np.asarray(np.minimum(np.tile(HI, (n, 1)), SAFE_RANGE[:, 1] - settings))


def test_a_settings_aware_policy_is_fed_the_impedance_in_force() -> None:
    init = np.tile(SAFE_RANGE.mean(axis=1), (2, 1))
    plain = validate(PushUp(False), "knee-fsm", initial=init, updates=3, hold_updates=3, seed=11)
    assert not plain.gate("safe_range").passed
    aware = PushUp(True)
    rep = validate(aware, "knee-fsm", initial=init, updates=3, hold_updates=3, seed=11)
    assert rep.gate("safe_range").passed
    # the loop's own settings were handed to the policy, update by update
    t = rep.trajectories
    assert len(aware.seen) == t.n_updates
    for k, s in enumerate(aware.seen):
        np.testing.assert_array_equal(s, t.settings[:, k, :])
    assert rep.summary() == {
        "policy": {"settings_aware": True, "projection": "safe_range", "q_estimate": None}
    }  # a hand-written policy: no Q̂ to describe
    assert plain.summary() == {
        "policy": {"settings_aware": False, "projection": None, "q_estimate": None}
    }


def _tuples(seed: int = 0) -> TupleSet:
    rng = np.random.default_rng(seed)
    xs, us, xns, ph = [], [], [], []
    for phase in PHASES:
        b = action_bounds(phase)
        x = np.column_stack([rng.uniform(-0.1, 0.1, 24), rng.uniform(-0.04, 0.04, 24)])
        u = rng.uniform(b[:, 0], b[:, 1], (24, 3))
        xn = 0.7 * x + u @ np.array([[0.002, 0.0, 0.9], [0.0, 1.5, 0.05]]).T
        xs.append(x)
        us.append(u)
        xns.append(xn)
        ph += [phase] * 24
    return TupleSet(
        x=np.vstack(xs), u=np.vstack(us), x_next=np.vstack(xns),
        state_names=list(STATE_NAMES), action_names=list(IMPEDANCE_PARAMS), phase=np.asarray(ph),
        provenance={"problem": "knee-fsm"},
    )


def test_report_has_per_episode_passed_initial_error_and_the_projection(tmp_path: Path) -> None:
    pol = learners.PhasedPolicy(safe_range=SAFE).fit(_tuples())
    art = pol.save(tmp_path / "policy")
    rep = validate(art, "knee-fsm", episodes=3, updates=2, hold_updates=1, seed=12, spread=1.0)
    assert rep.gate("safe_range").passed  # from the whole range, never past a limit
    files = write_report(rep, tmp_path / "report")
    d = json.loads(Path(files["json"]).read_text())
    assert d["config"]["spread"] == 1.0
    assert d["summary"]["policy"]["projection"] == "safe_range"
    assert "projected its updates onto the safe range" in Path(files["markdown"]).read_text()
    assert any("projected its updates onto the safe range" in ln for ln in rep.summary_lines())
    passed = rep.episode_passed()
    for e, ep in enumerate(d["episodes"]):
        assert ep["passed"] is passed[e]
        want = float(np.degrees(np.max(np.abs(rep.trajectories.state[e, 0, 0::2]))))
        assert ep["initial_max_peak_error_deg"] == pytest.approx(want, rel=1e-12)
        assert ep["initial_max_peak_error_deg"] > 0


def test_sessions_from_several_subjects(tmp_path: Path) -> None:
    kw = {"fmt": "mcap", "updates": 0, "cycles_per_update": 1, "seed": 2}
    s = record_sessions(tmp_path / "two.mcap", sessions=2, subjects=[0, 5], **kw)  # type: ignore[arg-type]
    assert s.subjects == [0, 5] and s.to_dict()["subjects"] == [0, 5]
    assert "subjects 0, 5" in s.lines()[0]
    one = record_sessions(tmp_path / "one.mcap", sessions=2, subject=5, **kw)  # type: ignore[arg-type]
    assert one.to_dict()["subjects"] == [5, 5] and "subject 5," in one.lines()[0]
    # a different person walks the second session: its first block's errors differ from subject 0's
    same = record_sessions(tmp_path / "zero.mcap", sessions=2, subjects=[0, 0], **kw)  # type: ignore[arg-type]
    np.testing.assert_array_equal(s.errors[0], same.errors[0])
    assert not np.allclose(s.errors[1], same.errors[1])
    with pytest.raises(ConfigError, match="expected 2 non-negative subject ids"):
        record_sessions(tmp_path / "bad.mcap", sessions=2, subjects=[0], **kw)  # type: ignore[arg-type]
    assert not (tmp_path / "bad.mcap").exists()
