"""The force-field simulator: eq. 1, 4–5 and 6–10 by known answers, the subject model, the Env."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from replay.systems.force_field.env import ForceFieldEnv
from replay.systems.force_field.physics import (
    GUIDE_POINTS_M,
    RADIUS_M,
    ForceFieldBatch,
    ForceFieldConfig,
    Subjects,
    assistive_force,
    desired_y,
    stribeck_friction,
)

FAST = ForceFieldConfig(v_ref_m_s=0.1)  # 6 s trials instead of 31 s: same physics, faster pace


def test_eq_1_force_field() -> None:
    lam = np.array([0.1, 0.5, 1.0])
    np.testing.assert_allclose(assistive_force(np.zeros(3), lam, 8.0), 0.0)
    np.testing.assert_allclose(assistive_force(lam / 10, lam, 8.0), 8.0 * (1 - math.exp(-1)))
    np.testing.assert_allclose(assistive_force(-lam / 10, lam, 8.0), 8.0 * (1 - math.exp(-1)))
    assert assistive_force(np.array([1.0]), np.array([0.1]), 8.0)[0] == pytest.approx(8.0)
    # a smaller λ is a stiffer field: more force at the same deviation
    f = assistive_force(np.full(3, 0.01), lam, 8.0)
    assert f[0] > f[1] > f[2]


def test_eq_4_5_stribeck_friction() -> None:
    cfg = ForceFieldConfig(coulomb_n=2.0, stiction_n=3.0, stribeck_velocity_m_s=0.1,
                           stribeck_exponent=1.0)
    v = np.array([0.1, -0.1, 10.0, 0.0, 0.0, 0.0])
    f_ext = np.array([0.0, 0.0, 0.0, 1.5, -2.9, 5.0])
    out = stribeck_friction(v, f_ext, cfg)
    want = [-(2.0 + math.exp(-1)), 2.0 + math.exp(-1), -2.0, -1.5, 2.9, -3.0]
    np.testing.assert_allclose(out, want, atol=1e-12)


def test_reference_trajectory_passes_p1_to_p5() -> None:
    np.testing.assert_allclose(desired_y(GUIDE_POINTS_M[:, 0]), GUIDE_POINTS_M[:, 1], atol=1e-12)


def test_eg_te_j_are_eq_6_to_10_of_the_simulated_forces_and_positions() -> None:
    sim = ForceFieldBatch(Subjects.sample(1, 3, FAST), seed=1, config=FAST)
    r = sim.run_trial(np.array([0.4]), trace=True, learn=False)
    assert r.trace is not None and r.finished[0]
    p = np.vstack([GUIDE_POINTS_M[:1], r.trace["position_m"][:, 0]])
    f_hat = r.trace["force_n"][:, 0]
    d = np.abs(np.diff(p, axis=0))
    eg = np.sum(np.abs(f_hat[:, 0]) * d[:, 0]) + np.sum(np.abs(f_hat[:, 1]) * d[:, 1])  # eq. 7
    mid = 0.5 * (p[1:] + p[:-1])
    te = np.sum(np.abs(mid[:, 1] - desired_y(mid[:, 0])) * d[:, 0]) / (2 * math.pi * RADIUS_M)
    assert r.eg_j[0] == pytest.approx(eg, rel=1e-12)
    assert r.te_m[0] == pytest.approx(te, rel=1e-12)
    assert r.j[0] == pytest.approx(eg - FAST.beta_j_per_m * te, rel=1e-12)  # eq. 10
    assert p[-1, 0] > 0.45 and 1e-3 < te < 0.05  # reached P5 with a mm-scale error


@given(a=st.floats(0.1, 1.0), b=st.floats(0.1, 1.0))
def test_engagement_falls_as_assistance_rises(a: float, b: float) -> None:
    subj = Subjects.sample(8, 0)
    sim = ForceFieldBatch(subj)
    lo, hi = min(a, b), max(a, b)
    e_lo = sim.engagement_curve(np.full(8, lo))
    e_hi = sim.engagement_curve(np.full(8, hi))
    below = hi <= subj.challenge  # both below the challenge point: less λ = more assistance
    assert np.all(e_lo[below] <= e_hi[below] + 1e-12)
    assert np.all((e_lo >= FAST.engagement_floor) & (e_hi <= 1.0))


def test_motor_learning_lowers_the_transparent_error() -> None:
    subj = Subjects.sample(6, 2, FAST)
    sim = ForceFieldBatch(subj, seed=0, config=FAST)
    pre = np.mean([sim.run_trial(None, learn=False).te_m for _ in range(3)], axis=0)
    skill0 = sim.subjects.skill.copy()
    r = sim.run_trial(np.full(6, 0.5))
    np.testing.assert_allclose(
        sim.subjects.skill, skill0 + subj.learning_rate * r.engagement * (1 - skill0))
    for _ in range(12):
        sim.run_trial(np.full(6, 0.5))
    post = np.mean([sim.run_trial(None, learn=False).te_m for _ in range(3)], axis=0)
    assert post.mean() < pre.mean()


def test_subjects_depend_only_on_seed_and_id() -> None:
    a = Subjects.sample(5, 7)
    b = Subjects.sample(2, 7, ids=np.array([3, 4]))
    np.testing.assert_array_equal(a.challenge[3:], b.challenge)


def test_env_steps_are_trials() -> None:
    """(check_env runs on every registered simulator in tests/replay/test_sims_registry.py.)"""
    env = ForceFieldEnv(config=FAST, n_trials=3)
    obs, info = env.reset(seed=0, options={"subject": 4})
    assert obs.shape == (3,) and info["subject"] == 4
    lam = []
    for k in range(3):
        obs, reward, term, trunc, info = env.step(env.action_of(0.55))
        lam.append(info["lambda"])
        assert reward == pytest.approx(float(obs[2]), rel=1e-6) and not term
        assert trunc == (k == 2)
    assert lam == pytest.approx([0.55] * 3)


def test_replay_cli_reports_bo_against_greedy(run_gait, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "rep"
    code, stdout, _ = run_gait(
        "replay", "--sim", "force-field", "--optimizer", "bo,greedy", "--subjects", "2",
        "--set", "v_ref_m_s=0.1", "--set", "grid_points=5", "--set", "grid_repeats=1",
        "--set", "transparent_trials=1", "--report", out, "--json")
    assert code == 0
    doc = json.loads(stdout)
    assert doc["passed"] and [g["name"] for g in doc["gates"]] == [
        "action_bounds", "safe_range", "finite"]
    groups = doc["summary"]["groups"]
    assert set(groups) == {"bo", "greedy"} and groups["bo"]["n_subjects"] == 2
    for g in groups.values():  # the pre/post change is this run's own numbers
        assert g["te_change_pct"] == pytest.approx(
            100 * (g["te_post_mm"] - g["te_pre_mm"]) / g["te_pre_mm"], rel=1e-9)
        assert len(g["per_trial"]["j"]) == 21
    assert doc["summary"]["paper"]["bo"]["te_change_pct"] == -34.59
    for row in doc["summary"]["subjects"]:
        lam = np.array(row["lambda"])
        assert lam.shape == (21,) and np.all((lam >= 0.1) & (lam <= 1.0))
        assert row["regret"] >= -1e-12
        if row["group"] == "greedy":  # eq. 21: ±0.1 every trial
            np.testing.assert_allclose(np.abs(np.diff(lam)), 0.1, atol=1e-9)
    files = {Path(f).name for f in doc["files"].values()}
    assert {"report.json", "report.md", "fig7_pre_post.png", "fig8_training.png", "regret.png",
            "gp_posterior.png"} <= files
    md = (out / "report.md").read_text()
    assert f"{groups['bo']['te_change_pct']:+.1f} %" in md
    code, _, err = run_gait("replay", "--sim", "force-field", "--optimizer", "bo,sgd")
    assert code == 2 and "expected distinct names among bo, greedy, random" in err
