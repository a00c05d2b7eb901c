"""Replay what is exported: ``gait replay EXPORT_DIR`` gives the same per-episode gate results and
errors (to 1e-9) as ``gait replay POLICY_DIR`` at the same seed — the knee's per-phase quadratic
policy with its safe-range projection, the hip-lift GMR and the ankle-aan ADHDP actor (C), and the
actor as ONNX. Short runs: one episode, few updates."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

import learners
from gaitdata.frames import Frames
from learners.export import export_policy
from learners.phased import problem_safe_range

torch.set_num_threads(1)


def _replay(run_gait: Any, policy: Path, *args: str) -> dict[str, Any]:
    code, out, err = run_gait("replay", policy, "--seed", "3", "--json", *args)
    assert code in (0, 1), err  # 1: a gate failed — still a report to compare
    doc: dict[str, Any] = json.loads(out)
    return doc


def _same_report(a: dict[str, Any], b: dict[str, Any]) -> None:
    assert b["policy"]["learner"] == "ExportedPolicy"
    assert [(g["name"], g["passed"], g["n_violations"]) for g in a["gates"]] == \
        [(g["name"], g["passed"], g["n_violations"]) for g in b["gates"]]
    assert a["passed"] == b["passed"] and a["episodes_passed"] == b["episodes_passed"]
    assert len(a["episodes"]) == len(b["episodes"]) >= 1
    checked = 0
    for ea, eb in zip(a["episodes"], b["episodes"], strict=True):
        assert ea.keys() == eb.keys()
        assert (ea["passed"], ea["failed_gates"], ea["updates_to_converge"]) == \
            (eb["passed"], eb["failed_gates"], eb["updates_to_converge"])
        for key in ("state", "settings", "actions", "final_state", "final_settings"):
            va = np.asarray(ea[key], dtype=np.float64)
            vb = np.asarray(eb[key], dtype=np.float64)
            assert va.shape == vb.shape and va.size > 0
            np.testing.assert_array_equal(np.isnan(va), np.isnan(vb))
            ok = ~np.isnan(va)
            np.testing.assert_allclose(vb[ok], va[ok], rtol=1e-9, atol=1e-12)
            checked += va.size
    assert checked > 0


def _both(policy: Any, tmp_path: Path, target: str = "c") -> tuple[Path, Path]:
    art = policy.save(tmp_path / "policy")
    out = export_policy(art, tmp_path / f"export-{target}", target=target, measure=False).folder
    return art, out


def test_knee_replay_of_the_export_equals_the_policy(run_gait: Any, knee_tuples: Any,
                                                     tmp_path: Path) -> None:
    ts = knee_tuples(0, n_per_phase=24)
    base = learners.QuadraticPolicyIteration(gamma=0.8, Rx=[10.0, 10.0], evaluation="model",
                                             model="increment")
    pol = learners.PhasedPolicy(base=base, safe_range=problem_safe_range("knee-fsm", ts, "t"))
    art, out = _both(pol.fit(ts), tmp_path)
    args = ("--sim", "knee-fsm", "--episodes", "1", "--updates", "3", "--hold-updates", "1")
    a, b = _replay(run_gait, art, *args), _replay(run_gait, out, *args)
    _same_report(a, b)
    assert b["summary"]["policy"]["projection"] == "safe_range"  # the C projected, as Python


def test_hip_lift_gmr_replay_of_the_export_equals_the_policy(run_gait: Any,
                                                             tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    x = np.column_stack([rng.uniform(-0.3, 0.3, 200), rng.uniform(-1.0, 4.0, 200)])
    y = (0.04 + 0.05 * np.tanh(3 * x[:, :1]) + 0.005 * rng.normal(size=(200, 1))).clip(0, 0.12)
    fr = Frames(X=x, Y=y, x_names=["delta_toe_x_m", "sound_toe_velocity_m_s"],
                y_names=["robot_lift_m"])
    art, out = _both(learners.GMR(n_components=3, seed=0).fit(fr), tmp_path)
    args = ("--sim", "hip-lift", "--episodes", "1", "--updates", "4", "--set", "compare=false")
    _same_report(_replay(run_gait, art, *args), _replay(run_gait, out, *args))


ANKLE = ("--sim", "ankle-aan", "--episodes", "1", "--set", "online=false", "--set",
         "control=false", "--set", "n_train=1", "--set", "train_s=24", "--set", "baseline_s=16",
         "--set", "post_s=16", "--set", "ramp_s=4", "--set", "analysis_s=10")


@pytest.mark.parametrize("target", ["c", "onnx"])
def test_ankle_actor_replay_of_the_export_equals_the_policy(run_gait: Any, tmp_path: Path,
                                                            target: str) -> None:
    """online=false: the exported actor is the frozen actor (it does not learn online), so the
    comparison is with the Python ADHDP not learning either; the tier law (the control goal the
    protocol reports) comes from the export's manifest."""
    ex = learners.ADHDP.example_data(0)
    art, out = _both(learners.ADHDP(**ex.params).fit(ex.data), tmp_path, target)
    a, b = _replay(run_gait, art, *ANKLE), _replay(run_gait, out, *ANKLE)
    _same_report(a, b)
