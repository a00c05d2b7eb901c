"""The knee FSM simulator: kinematics, sensitivities, control points, determinism, batching."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gaitdata.errors import ConfigError
from gaitdata.gait.targets import normative_knee_curve
from replay.systems.knee_fsm.physics import NOMINAL_IMPEDANCE, SAFE_RANGE, KneeFSMBatch, SimConfig
from replay.systems.knee_fsm.problem import ACTION_NAMES, PHASE_STATE, PHASES, TABLE_I_BOUNDS
from replay.systems.knee_fsm.targets import control_points, target_points

DEG = math.pi / 180.0
QUIET = SimConfig(noise=0.0, subject_spread=0.0)  # the average subject, identical cycles
STEP = np.concatenate([TABLE_I_BOUNDS[p][:, 1] for p in PHASES])  # Table I upper bounds (12,)

# Sign of the effect of raising each parameter (rows, ACTION_NAMES order) on each phase's peak
# (columns STF, STE, SWF, SWE): +1 raises it, -1 lowers it, 0 no effect (< 0.03° for 3 Table I
# steps), None: sign depends on the subject (not asserted; these are carry-over effects through
# the knee state at the next heel strike or a neighbouring phase).
EXPECTED_SIGN: list[list[int | None]] = [
    [-1, 0, 0, 0],  # STF.K: a stiffer stance knee flexes less in loading response
    [-1, 0, 0, 0],  # STF.B
    [+1, 0, 0, 0],  # STF.θe
    [0, +1, 0, None],  # STE.K: pulls the mid-stance minimum up towards θe
    [0, +1, +1, 0],  # STE.B
    [0, +1, -1, -1],  # STE.θe: a more flexed pre-swing knee gives a lower swing peak
    [0, 0, +1, -1],  # SWF.K
    [0, 0, -1, +1],  # SWF.B: more swing damping, lower swing peak
    [0, 0, +1, None],  # SWF.θe
    [0, 0, 0, -1],  # SWE.K
    [None, 0, 0, +1],  # SWE.B: a damped extension stops short of full extension
    [None, 0, 0, +1],  # SWE.θe
]


def _sensitivity(config: SimConfig, subjects: list[int], k_steps: float = 3.0) -> np.ndarray:
    """Change of each phase's peak (deg) for +k Table I steps of each parameter: (S, 12, 4)."""
    imps = np.array(
        [NOMINAL_IMPEDANCE]
        + [NOMINAL_IMPEDANCE + np.eye(12)[j] * STEP[j] * k_steps for j in range(12)]
    )
    ids = [s for s in subjects for _ in range(13)]
    sim = KneeFSMBatch(len(ids), seed=0, config=config, subjects=ids)
    e = sim.run(np.tile(imps, (len(subjects), 1)), 3).errors[:, -1].reshape(len(subjects), 13, 8)
    return (e[:, 1:, 0::2] - e[:, :1, 0::2]) / DEG


@pytest.mark.parametrize("spread", [0.0, 1.0])
def test_sensitivity_signs(spread: float) -> None:
    cfg = SimConfig(noise=0.0, subject_spread=spread)
    d = _sensitivity(cfg, [0] if spread == 0 else [0, 1, 2, 3])
    for j, row in enumerate(EXPECTED_SIGN):
        for k, sign in enumerate(row):
            vals = d[:, j, k]
            where = f"{ACTION_NAMES[j]} on the {PHASES[k]} peak: {np.round(vals, 4)} deg"
            if sign is None:
                continue
            if sign == 0:
                assert np.all(np.abs(vals) < 0.03), where
            else:
                assert np.all(np.sign(vals) == sign) and np.all(np.abs(vals) > 0.003), where


def test_equilibrium_is_the_main_lever() -> None:
    """Peak sensitivity to the own phase's θe is near 1 (deg/deg), as a Table I θe step needs."""
    d = _sensitivity(QUIET, [0], k_steps=1.0)[0]
    for k, phase in enumerate(PHASES):
        step_deg = TABLE_I_BOUNDS[phase][2, 1] / DEG
        gain = d[3 * k + 2, k] / step_deg
        assert 0.7 < gain < 1.6, (phase, gain)


def test_nominal_gives_near_normal_kinematics() -> None:
    res = KneeFSMBatch(1, config=QUIET).run(NOMINAL_IMPEDANCE, 3)
    err = res.errors[0, -1]
    assert np.all(np.abs(err[0::2]) < 1.0 * DEG), err[0::2] / DEG
    assert np.all(np.abs(err[1::2]) < 0.02), err[1::2]
    # the whole curve is close to Winter's normative knee angle
    _, q_norm, _ = normative_knee_curve()
    q = res.knee_norm_rad[0, -1, ::2]
    assert np.sqrt(np.mean((q - q_norm) ** 2)) < 6.0 * DEG
    assert np.corrcoef(q, q_norm)[0, 1] > 0.97
    assert res.finite.all() and not res.clipped.any()
    assert 20.0 < res.peak_torque_nm.max() < 80.0


def test_population_at_nominal_is_personal_but_plausible() -> None:
    res = KneeFSMBatch(64, seed=3).run(NOMINAL_IMPEDANCE, 4)
    per_subject = res.errors.mean(axis=1)  # (64, 8)
    peak = per_subject[:, 0::2] / DEG
    assert np.all(np.abs(peak.mean(axis=0)) < 1.5)  # unbiased on average
    assert np.all(peak.std(axis=0) < 3.0)
    assert np.quantile(np.abs(per_subject[:, 1::2]), 0.9) < 0.025
    assert res.finite.all()


def test_safe_range_starts_have_paper_like_errors() -> None:
    """From SAFE_RANGE the errors are a few degrees (paper: 3–7°) and the walk is safe."""
    rng = np.random.default_rng(0)
    imp = rng.uniform(SAFE_RANGE[:, 0], SAFE_RANGE[:, 1], size=(64, 12))
    res = KneeFSMBatch(64, seed=1).run(imp, 4)
    peak = np.abs(res.errors.mean(axis=1)[:, 0::2]) / DEG
    assert 1.5 < np.median(peak) < 5.0
    assert np.quantile(peak, 0.95) < 12.0
    assert res.finite.all()
    cfg = SimConfig()
    assert res.knee_min_rad.min() > cfg.knee_range_rad[0]
    assert res.knee_max_rad.max() < cfg.knee_range_rad[1]
    assert res.peak_torque_nm.max() < cfg.torque_limit_nm


def test_each_phase_corrects_itself_within_ten_bounded_updates() -> None:
    """A bounded θe-only correction per phase (Table I steps) enters ±2° within 10 updates."""
    rng = np.random.default_rng(7)
    b = 24
    imp = rng.uniform(SAFE_RANGE[:, 0], SAFE_RANGE[:, 1], size=(b, 12))
    sim = KneeFSMBatch(b, seed=11)
    x = sim.run(imp, 4).errors.mean(axis=1)
    lo, hi = STEP * -1, STEP
    inside = np.zeros(b, dtype=bool)
    for _ in range(10):
        u = np.zeros((b, 12))
        u[:, 2::3] = -x[:, 0::2] / 1.2
        u = np.clip(u, lo, hi)
        assert np.all(u >= lo) and np.all(u <= hi)
        imp = imp + u
        x = sim.run(imp, 4).errors.mean(axis=1)
        inside |= np.all(np.abs(x[:, 0::2]) <= 2.0 * DEG, axis=1)
    assert inside.mean() >= 0.9, inside.mean()
    assert np.mean(np.abs(x[:, 1::2]) <= 0.02) >= 0.85  # durations stay mostly in their band


def test_control_points_equal_gaitdata_control_points() -> None:
    sim = KneeFSMBatch(2, seed=4)
    sched = np.array([NOMINAL_IMPEDANCE, SAFE_RANGE[:, 0]])
    tr = sim.trace(sched, subject=1, cycles_per_update=2)
    hs = tr.heel_strike_s
    assert len(hs) == 5
    for c in range(4):
        sel = (tr.t_s >= hs[c] - 1e-12) & (tr.t_s < hs[c + 1] - 1e-9)
        t_frac = (tr.t_s[sel] - hs[c]) / (hs[c + 1] - hs[c])
        ref = control_points(t_frac, tr.knee_rad[sel], 0.6, phase=tr.fsm_state[sel])
        np.testing.assert_allclose(tr.result.control_points[0, c], ref, rtol=0, atol=1e-9)
        expected = ref - target_points()
        np.testing.assert_allclose(tr.result.errors[0, c], expected.reshape(8), rtol=0, atol=1e-9)
        # every phase occurs in order within the cycle
        ph = tr.fsm_state[sel]
        assert list(np.unique(ph)) == [0, 1, 2, 3]
        assert np.all(np.diff(ph) >= 0)
        assert ph[0] == PHASE_STATE["STF"]


def test_trace_matches_run_and_has_the_rates() -> None:
    sched = np.array([NOMINAL_IMPEDANCE])
    sim = KneeFSMBatch(1, seed=9)
    tr = sim.trace(sched, subject=0, cycles_per_update=3)
    res = KneeFSMBatch(1, seed=9).run(NOMINAL_IMPEDANCE, 3)
    np.testing.assert_array_equal(tr.result.errors, res.errors)
    dt = np.diff(tr.t_s)
    assert dt.max() <= 1.0 / 500.0 + 1e-12
    assert np.all(dt > 0)
    assert tr.load_n.max() > 500.0 and tr.load_n.min() == 0.0
    assert np.all(np.abs(tr.torque_nm) <= SimConfig().torque_limit_nm)
    # the recorded velocity is the integrated state: θ[i+1] = θ[i] + dt·ω[i+1]
    np.testing.assert_allclose(
        np.diff(tr.knee_rad)[:-1], dt[:-1] * tr.knee_vel_rad_s[1:-1], atol=1e-12
    )
    # toe off lies inside each cycle at about 60 %
    frac = (tr.toe_off_s - tr.heel_strike_s[:-1]) / np.diff(tr.heel_strike_s)
    assert np.all((frac > 0.57) & (frac < 0.63))


def test_determinism_and_seed() -> None:
    imp = np.tile(NOMINAL_IMPEDANCE, (3, 1))
    a = KneeFSMBatch(3, seed=5).run(imp, 3)
    b = KneeFSMBatch(3, seed=5).run(imp, 3)
    c = KneeFSMBatch(3, seed=6).run(imp, 3)
    np.testing.assert_array_equal(a.errors, b.errors)
    np.testing.assert_array_equal(a.knee_norm_rad, b.knee_norm_rad)
    assert not np.array_equal(a.errors, c.errors)


def test_batch_equals_single_subject_runs() -> None:
    rng = np.random.default_rng(2)
    imp = rng.uniform(SAFE_RANGE[:, 0], SAFE_RANGE[:, 1], size=(4, 12))
    batch = KneeFSMBatch(4, seed=8)
    r1 = batch.run(imp, 2)
    r2 = batch.run(imp[::-1].copy(), 2)  # the walk continues across calls
    for b in range(4):
        one = KneeFSMBatch(1, seed=8, first_subject=b)
        s1 = one.run(imp[b], 2)
        s2 = one.run(imp[::-1][b], 2)
        np.testing.assert_allclose(s1.errors[0], r1.errors[b], rtol=0, atol=1e-12)
        np.testing.assert_allclose(s2.errors[0], r2.errors[b], rtol=0, atol=1e-12)
        np.testing.assert_allclose(s2.knee_norm_rad[0], r2.knee_norm_rad[b], rtol=0, atol=1e-12)


def test_subjects_are_the_same_people_for_every_seed() -> None:
    a = KneeFSMBatch(2, seed=1)
    b = KneeFSMBatch(2, seed=2)
    np.testing.assert_array_equal(a.body_mass_kg, b.body_mass_kg)
    np.testing.assert_array_equal(a.cycle_s, b.cycle_s)
    c = KneeFSMBatch(2, seed=1, config=SimConfig(population_seed=1))
    assert not np.array_equal(a.body_mass_kg, c.body_mass_kg)


def test_torque_limit_clips_and_reports() -> None:
    cfg = SimConfig(noise=0.0, subject_spread=0.0, torque_limit_nm=20.0)
    res = KneeFSMBatch(1, config=cfg).run(NOMINAL_IMPEDANCE, 2)
    assert res.clipped.all()
    assert res.peak_torque_nm.min() > 20.0
    tr = KneeFSMBatch(1, config=cfg).trace(np.array([NOMINAL_IMPEDANCE]), cycles_per_update=1)
    assert np.abs(tr.torque_nm).max() <= 20.0 + 1e-12


def test_unstable_impedance_is_flagged_not_raised() -> None:
    imp = NOMINAL_IMPEDANCE.copy()
    imp[6], imp[8] = 2.0 / DEG, 170.0 * DEG  # SWF pulled far beyond the knee's range
    res = KneeFSMBatch(1, config=QUIET).run(imp, 2)
    assert not (res.finite.all() and res.knee_max_rad.max() < SimConfig().knee_range_rad[1])


def test_bad_arguments_raise_config_errors() -> None:
    with pytest.raises(ConfigError, match="n_subjects"):
        KneeFSMBatch(0)
    with pytest.raises(ConfigError, match="fs_hz"):
        SimConfig(fs_hz=10.0)
    with pytest.raises(ConfigError, match="impedance shape"):
        KneeFSMBatch(2).run(np.zeros((3, 12)), 1)
    with pytest.raises(ConfigError, match="subjects"):
        KneeFSMBatch(2, subjects=[1])


@settings(max_examples=8, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.0, 1.0))
def test_property_errors_are_consistent(seed: int, frac: float) -> None:
    """For any seed and impedance in SAFE_RANGE: errors = control points − targets, all finite."""
    imp = SAFE_RANGE[:, 0] + frac * (SAFE_RANGE[:, 1] - SAFE_RANGE[:, 0])
    res = KneeFSMBatch(2, seed=seed).run(imp, 1)
    assert res.finite.all()
    np.testing.assert_allclose(
        res.errors, (res.control_points - target_points()[None, None]).reshape(2, 1, 8), atol=1e-15
    )
    t = res.control_points[..., 1]
    assert np.all(np.diff(t, axis=-1) > 0)  # control points in phase order within the cycle
    assert np.all(res.knee_min_rad <= res.control_points[..., 0].min(axis=-1))
