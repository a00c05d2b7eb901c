"""The force-field study (``gait demo force-field``): two groups of different people per cohort,
the control population, the statistics by known answers, the demo's report shape."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from replay.systems.force_field.physics import ForceFieldBatch, ForceFieldConfig, Subjects
from replay.systems.force_field.study import change_ci, draw_cohorts, wilson


@given(seed=st.integers(0, 2**31 - 1), cohorts=st.integers(1, 6), n=st.integers(1, 12))
@settings(max_examples=25, deadline=None)
def test_cohorts_are_distinct_people_fixed_by_the_seed(seed: int, cohorts: int, n: int) -> None:
    a = draw_cohorts(seed, cohorts, n)
    b = draw_cohorts(seed, cohorts, n)
    ids = np.concatenate([np.concatenate([c["bo"], c["greedy"]]) for c in a])
    assert ids.size == 2 * n * cohorts and np.unique(ids).size == ids.size  # nobody twice
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x["bo"], y["bo"])
        np.testing.assert_array_equal(x["greedy"], y["greedy"])


def test_control_population_engagement_does_not_depend_on_lambda() -> None:
    people = Subjects.sample(6, 3)
    lam = np.linspace(0.1, 1.0, 7)
    default = ForceFieldBatch(people)
    flat = ForceFieldBatch(people, config=ForceFieldConfig(lambda_dependence=0.0))
    curves = np.array([flat.engagement_curve(np.full(6, x)) for x in lam])
    np.testing.assert_allclose(curves, curves[:1].repeat(7, 0), rtol=0, atol=1e-15)
    # its level: each person's default curve averaged over λ (an independent trapezoid integral;
    # the model's 101-point mean weighs the two ends fully: it differs by at most 0.75 / 100)
    fine = np.linspace(0.1, 1.0, 2001)
    dense = np.array([default.engagement_curve(np.full(6, x)) for x in fine])
    mean = np.trapezoid(dense, fine, axis=0) / 0.9
    np.testing.assert_allclose(curves[0], mean, atol=0.0075)
    # the default population keeps its inverted U: the peak at λ_c
    at_c = default.engagement_curve(people.challenge)
    np.testing.assert_allclose(at_c, 1.0)
    with pytest.raises(Exception, match="lambda_dependence must be in"):
        ForceFieldConfig(lambda_dependence=1.5)


def test_wilson_interval_known_values() -> None:
    # 0 of 5: upper bound z²/(n + z²); 5 of 5 mirrors it
    z2 = 1.959963984540054**2
    assert wilson(0, 5) == pytest.approx((0.0, z2 / (5 + z2)))
    assert wilson(5, 5) == pytest.approx((5 / (5 + z2), 1.0))
    lo, hi = wilson(3, 10)
    assert lo == pytest.approx(0.1078, abs=1e-4) and hi == pytest.approx(0.6032, abs=1e-4)


def test_change_ci_brackets_the_change_and_is_a_point_without_spread() -> None:
    pre = np.full(8, 2.0)
    post = np.full(8, 1.5)
    assert change_ci(pre, post, seed=0) == pytest.approx((-25.0, -25.0))
    rng = np.random.default_rng(1)
    pre = rng.uniform(5, 9, 10)
    post = pre * rng.uniform(0.6, 0.8, 10)
    lo, hi = change_ci(pre, post, seed=0)
    est = 100 * (post.mean() - pre.mean()) / pre.mean()
    assert lo < est < hi and lo > -40 and hi < -20


def test_gait_demo_force_field_quick(run_gait, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    code, out, err = run_gait("demo", "force-field", "--quick", "--out", tmp_path)
    assert code == 0, err
    doc = json.loads((tmp_path / "report.json").read_text())
    s = doc["summary"]
    assert doc["passed"] and s["subjects_in_both_groups"] == []
    for name in ("bo", "greedy"):
        g = s["groups"][name]
        for key in ("te", "eg"):
            lo, hi = g[f"{key}_change_ci95"]
            assert lo <= g[f"{key}_change_pct"] <= hi
        pre, post = g["te_pre_mm"], g["te_post_mm"]
        assert g["te_change_pct"] == pytest.approx(100 * (post - pre) / pre, rel=1e-9)
    assert {"p_te_post", "p_eg_post", "p_te_pre", "p_eg_pre"} <= set(s["between_groups"])
    assert len(s["cohorts"]) >= 5 and s["cohort_distribution"]["n_cohorts"] == len(s["cohorts"])
    ids = [i for c in s["cohorts"] for g in ("bo", "greedy") for i in c["subject_ids"][g]]
    assert len(ids) == len(set(ids))  # different people in every group of every cohort
    assert set(s["control"]["groups"]) == {"bo", "greedy"} and len(s["control"]["cohorts"]) >= 5
    # the control population is the same people: the same TR1 (λ plays no part before training)
    assert s["control"]["groups"]["bo"]["te_pre_mm"] == pytest.approx(
        s["groups"]["bo"]["te_pre_mm"])
    assert s["paper"]["groups"]["bo"]["te_change_pct"] == -34.59
    for f in ("report.md", "fig7_pre_post.png", "fig8_training.png", "cohorts.png"):
        assert (tmp_path / f).is_file()
    assert "[3/3] report" in out
    code, _, err = run_gait("demo", "force-field", "--quick", "--out", tmp_path, "--set",
                            "cohorts=0")
    assert code == 2 and "cohorts must be an integer >= 1" in err
