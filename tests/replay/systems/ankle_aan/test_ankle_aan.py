"""ankle-aan: the orthosis law (eq. 1), the foot sensor and phase estimator, determinism, the
gymnasium Env, and the protocol's effect coming from the subject model (control group)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import learners
from gaitdata.errors import ConfigError
from gaitdata.gait import stage_cost
from replay.systems.ankle_aan.physics import AnkleAANBatch, AnkleSimConfig, impedance_torque
from replay.systems.ankle_aan.problem import COST_DISPLAY_SCALE, stride_cost
from replay.systems.ankle_aan.protocol import cross_correlation_lag, run_protocol

DEG = math.pi / 180.0


def test_impedance_law_eq1_deadband_sign_and_bound() -> None:
    d = 5 * DEG
    assert impedance_torque(1.9 * DEG, d) == 0.0  # inside the 2° deadband
    want = 5.0 * (1 - math.exp(-((3 * DEG) / d) ** 2))  # |Δθ| = 5°: 3° beyond the deadband
    assert impedance_torque(5 * DEG, d) == pytest.approx(want)
    assert impedance_torque(-5 * DEG, d) == pytest.approx(-want)
    tau = impedance_torque(np.linspace(-1, 1, 201), np.full(201, 0.01))
    assert np.all(np.abs(tau) <= 5.0)
    # a wider d makes the field more compliant (Fig. 2b)
    assert impedance_torque(6 * DEG, 2 * DEG) > impedance_torque(6 * DEG, 10 * DEG)


def test_stride_cost_is_eq6_in_percent_and_degrees() -> None:
    s = np.array([0.02, -3 * DEG, 2 * DEG])
    assert stride_cost(s) == pytest.approx(2.0**2 + 1.5 * 9 + 1.5 * 4)
    assert stride_cost(s) == pytest.approx(stage_cost(s * np.asarray(COST_DISPLAY_SCALE)))


def test_heel_strikes_phase_lock_and_per_subject_streams() -> None:
    cfg = AnkleSimConfig()
    batch = AnkleAANBatch(3, seed=5, subjects=[4, 7, 9])
    w = batch.walk(30.0)
    # every true stride is detected once, within two samples of the true heel strike
    for i in range(3):
        hs = w.heel_strikes[i]
        true = np.flatnonzero(np.diff(w.true_phase[i]) < -0.5) + 1
        assert abs(hs.size - true.size) <= 1
        lag = hs[:, None] - true[None, :]
        nearest = lag[np.arange(hs.size), np.argmin(np.abs(lag), axis=1)]
        assert np.all((nearest >= 0) & (nearest <= 2))
    # the oscillator estimate is locked after 20 s (measured rms ~2 % of the cycle)
    pe = w.phase_error()[:, 2000:]
    assert np.sqrt(np.mean(pe**2)) < cfg.phase_lock_tol
    # walker 1 of the batch is the same person and noise as a one-subject run of subject 7
    single = AnkleAANBatch(1, seed=5, subjects=[7]).walk(30.0)
    np.testing.assert_array_equal(single.theta_rad[0], w.theta_rad[1])
    again = AnkleAANBatch(3, seed=5, subjects=[4, 7, 9]).walk(30.0)
    np.testing.assert_array_equal(again.theta_rad, w.theta_rad)


def test_config_errors_are_reported_together() -> None:
    with pytest.raises(ConfigError) as info:
        AnkleSimConfig.from_mapping({"dt_s": -1.0, "stride_cv": -0.1, "nonsense": 1})
    assert any("unknown option 'nonsense'" in p for p in info.value.problems)
    with pytest.raises(ConfigError) as info:
        AnkleSimConfig(dt_s=-1.0, stride_cv=-0.1)
    assert len(info.value.problems) == 2


def test_cross_correlation_lag_finds_a_known_delay() -> None:
    rng = np.random.default_rng(0)
    lead = np.cumsum(rng.normal(size=300))
    follow = np.r_[np.zeros(4), lead[:-4]] + 0.05 * rng.normal(size=300)
    assert cross_correlation_lag(lead, follow) == 4
    assert cross_correlation_lag(np.ones(50), np.ones(50)) is None


def test_env_steps_one_stride_with_d_from_the_normalised_action() -> None:
    # check_env runs for every registered simulator in tests/replay/test_sims_registry.py
    from replay.systems.ankle_aan.env import AnkleAAN

    env = AnkleAAN(max_strides=4, baseline_s=6.0, ramp_s=4.0)
    obs, info = env.reset(seed=3, options={"subject": 2})
    assert obs.shape == (3,) and info["subject"] == 2
    _, reward, term, trunc, info = env.step(np.array([0.5], dtype=np.float32))
    assert reward == pytest.approx(-info["cost"]) and info["d_rad"] == pytest.approx(10 * DEG)
    assert not term and not trunc


QUICK = AnkleSimConfig(baseline_s=30.0, train_s=60.0, post_s=30.0, ramp_s=10.0, analysis_s=20.0)


def test_protocol_effect_comes_from_motor_learning_not_from_the_metrics() -> None:
    res = run_protocol(learners.ADHDP(), n_subjects=2, seed=0, config=QUICK)
    s = res.summary()
    assert list(s)[:8] == ["subjects", "lag_strides", "tier_cap_hits", "ep_B_mean",
                           "ep_P_mean", "p_ep", "control_ep_B_mean", "control_ep_P_mean"]
    # issue 26's keys after the original eight; the learned arm is the summary's own group
    assert list(s["arms"]) == ["adhdp"]  # the other arms only with arms=True (run_arms)
    assert s["arms"]["adhdp"]["ep_P_mean"] == s["ep_P_mean"] and s["p_erms"] == pytest.approx(
        s["arms"]["adhdp"]["p_erms"])
    b, p = res.means("B")[:, 1], res.means("P")[:, 1]
    cb, cp = res.means("B", "control")[:, 1], res.means("P", "control")[:, 1]
    # the same subjects and noise in B: identical baselines for both groups
    np.testing.assert_allclose(b, cb, atol=0.1 * DEG)
    assert np.all(p < b - 0.5 * DEG)  # learning subjects retain a smaller peak error
    assert np.all(np.abs(cp - cb) < 0.5 * DEG)  # no learning, no B -> P change
    for st in res.stats:
        assert np.all(st.max_torque_nm <= 5.0) and np.all(st.finite)
    assert max(st.phase_rms.max() for st in res.stats[1:]) < QUICK.phase_lock_tol
    t1 = res.strides["T1"][0]
    assert np.nanmax(t1[:, 5]) <= 30.0 and np.all(t1[:, 4] > 0)
    # the critic's Ṽ after each learned stride (column 12) is recorded; none before the first
    assert t1.shape[1] == 13 and np.isnan(t1[0, 12]) and np.all(np.isfinite(t1[1:, 12]))
    assert np.all(t1[1:, 8] >= math.radians(1.0))  # the actor's d never below its floor d_min


def test_width_runner_stiffer_field_assists_more() -> None:
    import replay.simulators as sims

    sim = sims.make("ankle-aan", {"strides_per_update": 15})
    res = sim.batch(3, seed=0, subjects=[1, 1, 1]).run(np.radians([[1.0], [6.0], [19.0]]))
    assert res.state.shape == (3, 15, 3) and res.finite is not None and res.finite.all()
    assert {"ankle_min_rad", "ankle_max_rad", "torque_abs_max_nm"} <= set(res.signals)
    torque = res.signals["torque_abs_max_nm"][:, 0]
    assert np.all(torque <= 5.0)
    # a narrow d (stiff field) pulls the swing peak closer to the target: smaller |e_p|
    ep = np.abs(res.state[:, :, 1]).mean(axis=1)
    assert ep[0] < ep[2] and torque[0] > torque[2]


def test_protocol_sessions_recorded_as_readable_bags(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import gaitdata
    from replay.systems.ankle_aan.record import ANKLE_TOPICS, record_protocol

    cfg = AnkleSimConfig(baseline_s=6.0, train_s=6.0, post_s=6.0, ramp_s=2.0, analysis_s=3.0,
                         n_train=1)
    res = run_protocol(learners.ADHDP(), n_subjects=1, seed=0, config=cfg, keep_walks=True)
    out = record_protocol(res, tmp_path / "bags")
    assert [p.name for p in out.paths] == ["subject-0.mcap", "control-0.mcap"]
    rec = gaitdata.read_recording(out.paths[0])
    n = sum(w.n_samples for w in res.walks.values())
    assert out.messages == 2 * 3 * n
    for topic in ANKLE_TOPICS:
        assert any(ref.topic == topic for ref in rec.series)
    pos = next(s for ref, s in rec.series.items()
               if ref.topic == "/ankle/joint_states" and ref.field.startswith("position"))
    assert pos.values.size == n
    np.testing.assert_allclose(pos.values[: res.walks["ramp-B"].n_samples],
                               res.walks["ramp-B"].theta_rad[0])


def test_lag_is_the_peak_of_the_level_cross_correlation() -> None:
    from replay.systems.ankle_aan.protocol import cross_correlation, cross_correlation_peak

    # a staircase goal and a first-order follower with a 3-stride dead time
    lead = np.repeat([10.0, 20.0, 10.0, 30.0, 20.0, 10.0], 40)
    follow = np.zeros_like(lead)
    for k in range(1, lead.size):
        follow[k] = follow[k - 1] + 0.5 * (lead[max(k - 3, 0)] - follow[k - 1])
    cc = cross_correlation(lead, follow)
    assert cc.shape == (41,) and np.all(np.abs(cc) <= 1.0 + 1e-12)
    lag, peak = cross_correlation_peak(lead, follow)
    assert lag == 4 and peak > 0.95   # dead time 3 + the follower's one-stride time constant
    assert cross_correlation_peak(np.ones(50), np.arange(50.0)) == (None, pytest.approx(np.nan,
                                                                                   nan_ok=True))


def test_effort_drift_is_off_by_default_and_validated() -> None:
    from replay.systems.ankle_aan.physics import AnkleAANBatch

    with pytest.raises(ConfigError, match="effort_drift_ar"):
        AnkleSimConfig(effort_drift_ar=1.5)
    walks = []
    for cfg in (AnkleSimConfig(), AnkleSimConfig(effort_drift_deg=0.0),
                AnkleSimConfig(effort_drift_deg=2.0)):
        walks.append(AnkleAANBatch(1, seed=1, config=cfg).walk(8.0).theta_rad)
    np.testing.assert_array_equal(walks[0], walks[1])   # 0 = the model without the drift
    assert not np.array_equal(walks[0], walks[2])


def test_climb_back_counts_strides_to_half_way_after_a_fall_to_zeta1() -> None:
    from replay.systems.ankle_aan.protocol import ProtocolResult

    # Ū_c: climbs 0 → 20 (the trial's start: not a climb-back), holds, falls to 10, climbs
    # back to 20 at stride 45 and holds; d (deg): 15 at Ū_c = 20, floor 1 after the fall, then
    # 1 + 2·(strides since 45) → half-way to the median 15 (8°) at 45 + 4
    uc = np.concatenate([np.arange(0.0, 21.0), np.full(10, 20.0), [18.0, 16.0, 14.0, 12.0, 10.0],
                         np.arange(11.0, 21.0), np.full(30, 20.0)])
    d = np.full(uc.size, 15.0)
    k0 = int(np.flatnonzero((uc == 20.0) & (np.roll(uc, 1) < 20.0))[1])
    assert k0 == 45
    d[31:k0] = 1.0
    d[k0:k0 + 7] = 1.0 + 2.0 * np.arange(7)
    rows = np.full((uc.size, 13), np.nan)
    rows[:, 5], rows[:, 8] = uc, np.radians(d)
    res = ProtocolResult.__new__(ProtocolResult)
    res.trials, res.n_subjects, res.zeta = ["B", "T1", "P"], 1, (10.0, 20.0, 30.0)
    res.strides = {"B": [rows[:0]], "T1": [rows], "P": [rows[:0]]}
    table = res.climb_back_table()
    assert len(table) == 1
    row = table[0]
    assert (row["trial"], row["subject"], row["stride"]) == ("T1", 0, k0)
    assert row["strides"] == 4 and row["d_start_deg"] == pytest.approx(1.0)
    assert row["d_ref_deg"] == pytest.approx(15.0)


def test_fall_response_counts_strides_to_half_way_down_after_a_fall_to_zeta1() -> None:
    from replay.systems.ankle_aan.protocol import ProtocolResult

    # Ū_c holds 20 (d 15°), falls 20 → 10 at stride 30 for 10 strides (d 13, 9, 5, 3, then the
    # floor 1), back to 20; a second fall at stride 60 for 3 strides with d held at 12°. The
    # trial's median d at Ū_c ≤ 10 (13 strides) is 3°: half-way from 15° is 9°, reached one
    # stride after the first fall; the second fall never gets there and is left out
    uc = np.concatenate([np.full(30, 20.0), np.full(10, 10.0), np.full(20, 20.0),
                         np.full(3, 10.0), np.full(10, 20.0)])
    d = np.full(uc.size, 15.0)
    d[30:40] = [13.0, 9.0, 5.0, 3.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
    d[60:63] = 12.0
    rows = np.full((uc.size, 13), np.nan)
    rows[:, 5], rows[:, 8] = uc, np.radians(d)
    res = ProtocolResult.__new__(ProtocolResult)
    res.trials, res.n_subjects, res.zeta = ["B", "T1", "P"], 1, (10.0, 20.0, 30.0)
    res.strides = {"B": [rows[:0]], "T1": [rows], "P": [rows[:0]]}
    table = res.fall_response_table()
    assert len(table) == 1
    row = table[0]
    assert (row["trial"], row["subject"], row["stride"], row["strides"]) == ("T1", 0, 30, 1)
    assert row["d_start_deg"] == pytest.approx(15.0) and row["d_floor_deg"] == pytest.approx(3.0)


def test_arms_hold_their_width_and_unassisted_applies_no_torque() -> None:
    from replay.systems.ankle_aan.protocol import FixedWidth

    cfg = AnkleSimConfig(baseline_s=16.0, train_s=20.0, post_s=16.0, ramp_s=8.0, analysis_s=8.0,
                         n_train=1)
    pols = [FixedWidth(math.radians(w)) for w in (2.0, 20.0)]
    res = run_protocol(pols[0], n_subjects=2, seed=3, config=cfg, subjects=[5, 5],
                       control=False, policies=pols)
    d = [np.degrees(res.strides["T1"][i][:, 4]) for i in range(2)]
    np.testing.assert_allclose(d[0], 2.0)
    np.testing.assert_allclose(d[1], 20.0)
    # the same person on the same stream: one B for both arms
    np.testing.assert_array_equal(res.means("B")[0], res.means("B")[1])
    free = run_protocol(FixedWidth(0.0), n_subjects=1, seed=3, config=cfg, subjects=[5],
                        control=False, assist_training=False)
    t1 = next(s for s in free.stats if s.name == "T1")
    assert float(t1.max_torque_nm[0]) == 0.0
    np.testing.assert_array_equal(free.means("B")[0], res.means("B")[0])
    with pytest.raises(ConfigError, match="one per walker"):
        run_protocol(pols[0], n_subjects=1, seed=3, config=cfg, policies=pols)
