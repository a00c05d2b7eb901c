"""The paper's baseline (no cord, no robot) and the body-weight-supported patient."""

from __future__ import annotations

import numpy as np
import pytest

from gaitdata.errors import ConfigError
from replay.systems.hip_lift import HipLiftBatch, HipLiftConfig
from replay.systems.hip_lift.physics import PATIENTS


@pytest.fixture(scope="module")
def baseline() -> object:
    return HipLiftBatch(6, seed=3, config=HipLiftConfig(cycles=6),
                        subjects=[0, 1, 2, 3, 4, 5]).run("baseline")


def test_baseline_is_the_patients_own_gait(baseline) -> None:  # type: ignore[no-untyped-def]
    # no robot: the rope never pulls and the hip is never lifted
    assert np.all(baseline.trace["rope_force_n"] == 0.0)
    assert np.all(baseline.trace["hip_lift_m"] == 0.0)
    # no cord: the affected foot clears every mid swing, as the sound foot does
    assert np.all(baseline.min_clearance_m["affected"] > 0.0)
    assert np.all(baseline.min_clearance_m["sound"] > 0.0)
    # both legs are the same normal leg (the walker is symmetric): the same maximum clearance
    # up to the per-cycle variability (36 swings each; SD ~ 7 mm -> SE of the difference ~ 2 mm)
    a = baseline.max_clearance_m["affected"] * 1000.0
    s = baseline.max_clearance_m["sound"] * 1000.0
    assert abs(a.mean() - s.mean()) < 6.0


def test_baseline_differs_from_unassisted_only_by_the_cord(baseline) -> None:  # type: ignore[no-untyped-def]
    un = HipLiftBatch(6, seed=3, config=HipLiftConfig(cycles=6),
                      subjects=[0, 1, 2, 3, 4, 5]).run("unassisted")
    assert np.all(un.min_clearance_m["affected"] <= 0.0)  # the cord: every swing scuffs
    assert baseline.min_clearance_m["affected"].min() > 0.0


def _series_rope_n(t0: float, k_d: float, k_rope: float, k_leg: float) -> float:
    """Static rope tension of robot impedance K_d, rope and stance leg in series, preload T_0:
    K_d (home − x) = T, T = T_0 + k_rope (x − y), T − T_0 = k_leg y."""
    return t0 * (1 / k_leg + 1 / k_rope) / (1 / k_d + 1 / k_leg + 1 / k_rope)


@pytest.mark.parametrize("k_d", [311.29, 911.29])
def test_bws_harness_load_sags_the_impedance_as_the_series_springs(k_d: float) -> None:
    cfg = HipLiftConfig(cycles=3, patient="bws", stiffness_imitation=k_d, noise=0.0)
    run = HipLiftBatch(1, seed=0, config=cfg).run("unassisted")
    pm = PATIENTS["bws"]
    assert pm.support_stiffness_n_per_m is not None
    t_exp = _series_rope_n(pm.harness_load_n, k_d, cfg.rope_stiffness_n_per_m,
                           pm.support_stiffness_n_per_m)
    rope = run.trace["rope_force_n"][0, -50:]
    y = run.trace["hip_lift_m"][0, -50:]
    assert rope.mean() == pytest.approx(t_exp, rel=0.02)
    assert y.mean() == pytest.approx((t_exp - pm.harness_load_n) / pm.support_stiffness_n_per_m,
                                     rel=0.02)
    # the robot gave up (T_0 − T) of the harness load to the stance leg
    assert t_exp < 0.5 * pm.harness_load_n


def test_bws_therapist_carries_the_harness_load() -> None:
    cfg = HipLiftConfig(cycles=2, patient="bws")
    run = HipLiftBatch(2, seed=1, config=cfg).run("demonstration")
    early = slice(5, 30)  # 0.05-0.30 s: before the lift starts (late stance)
    hand = run.trace["hand_force_n"][:, early]
    rope = run.trace["rope_force_n"][:, early]
    np.testing.assert_allclose(hand, PATIENTS["bws"].harness_load_n, atol=1.0)
    np.testing.assert_allclose(rope, PATIENTS["bws"].harness_load_n, atol=1.0)


def test_the_default_patient_is_the_cooperative_one_and_names_are_checked() -> None:
    assert HipLiftConfig().patient == "cooperative"
    assert PATIENTS["cooperative"].harness_load_n == 0.0
    with pytest.raises(ConfigError, match="patient='heavy': expected one of cooperative, bws"):
        HipLiftConfig(patient="heavy")


def test_study_pools_runs_with_wilson_and_t_intervals() -> None:
    from replay.systems.hip_lift.study import markdown, study_rows

    rec = [{"model": "bws", "patient": p, "seed": 0, "configuration": "paper",
            "scenario": "imitation", "scuffed": float(k), "swings": 5.0,
            "affected_mm": mm, "sound_mm": 100.0 + p}
           for p, k, mm in ((0, 1, 1.0), (1, 2, 2.0), (2, 0, 3.0))]
    (row,) = study_rows(rec)
    assert (row["scuffed"], row["swings"], row["runs"]) == (3, 15, 3)
    # Wilson 95 % for 3 / 15, by its formula
    z, n, ph = 1.959963984540054, 15, 0.2
    c = (ph + z * z / (2 * n)) / (1 + z * z / n)
    h = z * np.sqrt(ph * (1 - ph) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    assert row["scuff_ci"] == pytest.approx([c - h, c + h], abs=1e-9)
    # t interval of 1, 2, 3: 2 ± t(0.975, 2) · 1 / √3, t(0.975, 2) = 4.302652729911275
    half = 4.302652729911275 / np.sqrt(3.0)
    assert row["affected_mm"] == pytest.approx((2.0, 2.0 - half, 2.0 + half), abs=1e-9)
    assert "3 / 15" in markdown([row])[-1]
