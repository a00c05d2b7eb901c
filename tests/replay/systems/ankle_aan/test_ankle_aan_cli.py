"""ankle-aan through the contract: registry, check_env via the simulator, `gait replay --sim`,
`gait fit adhdp` on tuples with a cost, `gait demo ankle-aan`, the report's summary shape."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import learners
from replay.systems.ankle_aan.problem import STATE_NAMES, STATE_SCALE

SUMMARY_KEYS = ["subjects", "lag_strides", "tier_cap_hits", "ep_B_mean", "ep_P_mean", "p_ep",
                "control_ep_B_mean", "control_ep_P_mean", "fall_response_strides",
                "climb_back_median_strides", "erms_B_mean", "erms_P_mean", "p_erms",
                "ephi_B_mean", "ephi_P_mean", "p_ephi", "arms"]
ARMS = ["adhdp", "fixed_2deg", "fixed_10deg", "fixed_20deg", "unassisted"]
TINY = ["--set", "baseline_s=16", "--set", "train_s=24", "--set", "post_s=16", "--set",
        "ramp_s=8", "--set", "analysis_s=8", "--set", "n_train=1"]


def test_registered_with_its_spec(run_gait) -> None:  # type: ignore[no-untyped-def]
    status, out, _ = run_gait("replay", "--list-sims", "--json")
    assert status == 0
    sims = {s["name"]: s for s in json.loads(out)["simulators"]}
    assert sims["ankle-aan"]["state"] == list(STATE_NAMES)
    assert sims["ankle-aan"]["action"] == ["d_rad"]


def test_replay_runs_the_protocol_with_gates_and_report(run_gait, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    pol = learners.ADHDP(seed=0).initialize(list(STATE_NAMES), "d_rad", list(STATE_SCALE))
    art = pol.save(tmp_path / "adhdp")
    status, out, err = run_gait("replay", art, "--sim", "ankle-aan", "--episodes", "2", *TINY,
                                "--report", tmp_path / "rep", "--json")
    assert status == 0, err
    doc = json.loads((tmp_path / "rep" / "report.json").read_text())
    assert list(doc["summary"]) == SUMMARY_KEYS and doc["summary"]["subjects"] == 2
    assert list(doc["summary"]["arms"]) == ["adhdp"]  # the other arms: `--set arms=true`
    # the diagnostics beyond the fixed summary: every lag with its r_peak, the climb-backs
    ex = doc["extras"]
    assert len(ex["lags_strides"]) == len(ex["lag_r_peak"]) == ex["lag_distribution"]["n"]
    assert len(ex["climb_back_strides"]) == ex["climb_back_distribution"]["n"]
    names = {g["name"] for g in doc["gates"]}
    assert {"ankle_range", "orthosis_torque", "phase_locked", "finite"} <= names
    assert doc["passed"] and all(e["ep_B_deg"] > 0 for e in doc["episodes"])
    assert (tmp_path / "rep" / "fig3_training_trial.png").is_file()
    assert (tmp_path / "rep" / "fig4_ep_and_metrics.png").is_file()
    assert all("passed" in e for e in json.loads(out)["episodes"])


def test_fit_adhdp_from_recorded_strides_with_cost(run_gait, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    from gaitdata.tuples import TupleSet
    from replay.systems.ankle_aan.physics import AnkleSimConfig
    from replay.systems.ankle_aan.protocol import run_protocol

    cfg = AnkleSimConfig(baseline_s=16.0, train_s=30.0, post_s=16.0, ramp_s=8.0, analysis_s=8.0,
                         n_train=1)
    res = run_protocol(learners.ADHDP(), n_subjects=1, seed=1, config=cfg, control=False)
    ts = res.tuples()
    r = res.strides["T1"][0]
    assert len(ts) == r.shape[0] - 1 and ts.state_names == list(STATE_NAMES)
    np.testing.assert_array_equal(ts.x_next[0], r[1, :3])  # x' = S(k), x = S(k-1)
    np.testing.assert_array_equal(ts.u[:, 0], r[1:, 4])  # u = d in force during stride k
    np.testing.assert_array_equal(ts.cost, r[1:, 3])  # cost = r(k), eq. 6
    data = ts.save(tmp_path / "strides.parquet")
    (tmp_path / "adhdp.toml").write_text("epochs = 2\nx_scale = [0.05, 0.05, 0.05]\n")
    status, out, err = run_gait("fit", "adhdp", data, "--config", tmp_path / "adhdp.toml",
                                "--out", tmp_path / "pre", "--json")
    assert status == 0, err
    summary = json.loads(out)
    assert summary["learner"] == "ADHDP" and summary["strides_learned"] == 2 * len(ts)
    pre = learners.load(tmp_path / "pre")
    assert isinstance(pre, learners.ADHDP) and (tmp_path / "pre" / "training.png").is_file()
    assert pre.state_units_ == ["1", "rad", "rad"]
    # the pre-trained artifact keeps learning online in the simulator loop
    res2 = run_protocol(pre, n_subjects=1, seed=2, config=cfg, control=False)
    assert res2.strides["T1"][0].shape[0] > 15
    # tuples without a cost are refused with the reason
    bare = TupleSet(x=ts.x, u=ts.u, x_next=ts.x_next, state_names=ts.state_names,
                    action_names=ts.action_names).save(tmp_path / "bare.parquet")
    status, _, err = run_gait("fit", "adhdp", bare, "--out", tmp_path / "x")
    assert status == 2 and "no cost column" in err


def test_demo_quick_runs_study_report_and_pretraining(run_gait, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    status, out, err = run_gait("demo", "ankle-aan", "--quick", "--out", tmp_path, "--set",
                                "episodes=1", *TINY)
    assert status == 0, err
    doc = json.loads((tmp_path / "report" / "report.json").read_text())
    s = doc["summary"]
    assert list(s) == SUMMARY_KEYS and list(s["arms"]) == ARMS
    # the learned arm is the summary's own group; every arm starts from the same B (same people,
    # same noise streams: B is walked before any arm differs)
    assert s["arms"]["adhdp"]["ep_P_mean"] == s["ep_P_mean"]
    assert s["arms"]["adhdp"]["p_erms"] == s["p_erms"]
    for name in ARMS:
        arm = s["arms"][name]
        assert arm["ep_B_mean"] == pytest.approx(s["ep_B_mean"], rel=1e-12)
        assert {"ep_P_mean", "p_ep", "erms_B_mean", "erms_P_mean", "ephi_P_mean"} <= set(arm)
        if name != "adhdp":
            assert "p_ep_change_vs_learned" in arm
    assert (tmp_path / "strides.parquet").is_file()
    from gaitdata.lerobot import Dataset  # the same strides as a dataset, one frame per stride
    assert Dataset.open(tmp_path / "dataset").num_frames > 0
    assert learners.load(tmp_path / "policies" / "adhdp-pretrained").is_fitted
    assert "[4/4] pre-train" in out
