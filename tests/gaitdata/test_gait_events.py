"""Gait events: contact detection (known answers, noise, drift, double bumps, partial ends),
logged flags and times, kinematic fallbacks, event matching, and the real C3D / gaitmap files."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gaitdata.errors import ConfigError
from gaitdata.gait import (
    compare_events,
    contact_sign,
    detect_contact_events,
    episode_events,
    events_from_flags,
    events_from_gyro,
    events_from_knee,
    events_from_times,
    logged_events,
    segment,
)

FPS = 100.0


def stance_signal(
    hs_frames: list[int], to_frames: list[int], n: int, weight: float = 700.0, ramp: int = 5
) -> np.ndarray:
    """Load: a linear ramp of ``ramp`` frames up from each heel strike, a plateau, a ramp down to
    zero at each toe off (so the 5 %-of-weight crossings are at known sub-frame times)."""
    f = np.zeros(n)
    for a, b in zip(hs_frames, to_frames, strict=True):
        k = np.arange(a, b)
        up = np.clip((k - a) / ramp, 0.0, 1.0)
        down = np.clip((b - k) / ramp, 0.0, 1.0)
        f[a:b] = weight * np.minimum(up, down)
    return f


HS = [50, 160, 272, 381, 490]
TO = [112, 224, 333, 443, 553]


def test_contact_known_answer_subframe() -> None:
    f = stance_signal(HS, TO, 600)
    ev = detect_contact_events(f, FPS, body_weight=700.0)
    # onset level: local minimum (0) + 5 % of 700 N = 35 N = 0.25 of the 5-frame ramp after HS
    np.testing.assert_allclose(ev.heel_strike_s, (np.array(HS) + 0.25) / FPS, atol=1e-12)
    # toe off: the ramp down reaches 35 N 0.25 frame before the zero at TO - 0 (value 700*(b-k)/5)
    np.testing.assert_allclose(ev.toe_off_s, (np.array(TO) - 0.25) / FPS, atol=1e-12)
    assert ev.source == "contact" and ev.info["scale"] == 700.0


def test_contact_sign_and_absolute_threshold() -> None:
    f = stance_signal(HS, TO, 600)
    ev_neg = detect_contact_events(-f, FPS, sign=-1.0)
    ev = detect_contact_events(f, FPS)
    np.testing.assert_allclose(ev_neg.heel_strike_s, ev.heel_strike_s)
    ev_abs = detect_contact_events(f, FPS, threshold=350.0, onset_frac=None)
    # absolute on level 350 N: half way up the 5-frame ramp
    np.testing.assert_allclose(ev_abs.heel_strike_s, (np.array(HS) + 2.5) / FPS, atol=1e-12)


def test_contact_sign_auto() -> None:
    f = stance_signal(HS, TO, 600)
    for a, b in zip(HS, TO, strict=True):  # M-shaped stance
        k = np.arange(a + 5, b - 5)
        f[k] -= 280.0 * np.sin(np.pi * (k - a - 5) / (b - a - 10)) ** 2
    f += np.random.default_rng(1).normal(0.0, 3.0, f.size)
    assert contact_sign(f) == 1.0 and contact_sign(-f) == -1.0
    assert contact_sign(0.01 * f - 300.0) == 1.0  # offset and scale invariant
    ev_auto = detect_contact_events(-f + 50.0, FPS, sign="auto")
    ev = detect_contact_events(f, FPS)
    np.testing.assert_allclose(ev_auto.heel_strike_s, ev.heel_strike_s, atol=1e-9)


def test_partial_cycles_at_the_ends_are_not_invented() -> None:
    # starts in stance (no heel strike observed), ends in stance (no toe off observed)
    full = stance_signal([10, *HS[1:], 580], [TO[0], *TO[1:], 640], 640)
    f = full[20:620]  # frame 0 is mid-stance, the last frame is mid-stance
    ev = detect_contact_events(f, FPS)
    assert ev.heel_strike_s.size == len(HS)  # HS[1:] and the one at 580; none at frame 0
    assert ev.toe_off_s.size == len(TO)  # TO[0..4]; none at the end of the record
    np.testing.assert_allclose(ev.heel_strike_s, (np.array([*HS[1:], 580]) - 20 + 0.25) / FPS)
    np.testing.assert_allclose(ev.toe_off_s, (np.array(TO) - 20 - 0.25) / FPS)


def test_noise_drift_and_double_bumps() -> None:
    rng = np.random.default_rng(3)
    n = 700
    f = stance_signal(HS, TO, n)
    # M-shaped stance (double bump, the valley at 60 % of weight), slow drift, sensor noise
    for a, b in zip(HS, TO, strict=True):
        k = np.arange(a + 5, b - 5)
        f[k] -= 280.0 * np.sin(np.pi * (k - a - 5) / (b - a - 10)) ** 2
    drift = np.sin(2 * np.pi * np.arange(n) / n)
    ramp = np.linspace(0.0, 250.0, n)  # a load cell warming up: +250 N (36 % of weight)
    f += rng.normal(0.0, 4.0, n)
    # a spike while the foot is in the air (a swinging foot brushing the plate: 5 frames)
    f[130:135] += 300.0
    for sig, kw in (
        (f + 15.0 * drift, {}),  # mild drift: the global baseline copes
        (f + ramp, {"baseline_window_s": 1.5}),  # strong drift: a running baseline
    ):
        ev = detect_contact_events(sig, FPS, **kw)
        m = compare_events(ev.heel_strike_s, np.array(HS) / FPS, tolerance_s=0.03)
        assert m.n_matched == len(HS) and m.extra.size == 0, (kw, m.as_dict())
        assert m.mean_abs_error_s < 0.015
        m2 = compare_events(ev.toe_off_s, np.array(TO) / FPS, tolerance_s=0.03)
        assert m2.n_matched == len(TO) and m2.extra.size == 0
    # without a running baseline the strong drift hides the later swings
    ev = detect_contact_events(f + ramp, FPS)
    assert ev.heel_strike_s.size < len(HS)


@settings(max_examples=30, deadline=None)
@given(shift=st.integers(0, 40), offset=st.floats(-500.0, 500.0))
def test_time_shift_and_offset_properties(shift: int, offset: float) -> None:
    rng = np.random.default_rng(0)
    base = stance_signal([60, 170, 282], [122, 234, 343], 460) + rng.normal(0.0, 3.0, 460)
    ev = detect_contact_events(base, FPS)
    # shifting: roll keeps the multiset of values (so the robust levels) and the signal ends
    # in swing with >= 40 frames of margin, so no stance wraps around
    ev_s = detect_contact_events(np.roll(base, shift), FPS)
    np.testing.assert_allclose(ev_s.heel_strike_s, ev.heel_strike_s + shift / FPS, atol=1e-9)
    np.testing.assert_allclose(ev_s.toe_off_s, ev.toe_off_s + shift / FPS, atol=1e-9)
    # a constant offset changes no event (levels are relative to the baseline)
    ev_o = detect_contact_events(base + offset, FPS)
    np.testing.assert_allclose(ev_o.heel_strike_s, ev.heel_strike_s, atol=1e-9)
    np.testing.assert_allclose(ev_o.toe_off_s, ev.toe_off_s, atol=1e-9)


def test_bad_parameters_are_listed_at_once() -> None:
    with pytest.raises(ConfigError) as ei:
        detect_contact_events(np.zeros(10), FPS, sign=2.0, threshold_frac=1.5, hysteresis=0.0)
    assert len(ei.value.problems) == 3
    assert "sign" in ei.value.problems[0] and "threshold_frac" in ei.value.problems[1]
    with pytest.raises(ConfigError, match="no finite sample"):
        detect_contact_events(np.full(5, np.nan), FPS)
    with pytest.raises(ConfigError, match="positive sampling rate"):
        detect_contact_events(np.zeros(5), 0.0)
    # a flat signal has no events (nothing to threshold), not an error
    assert detect_contact_events(np.ones(50), FPS).heel_strike_s.size == 0


def test_flags_and_times() -> None:
    flags = np.zeros(300, dtype=bool)
    flags[[0, 1, 100, 101, 250]] = True  # true at frame 0: not an observed edge
    ev = events_from_flags(flags, FPS)
    np.testing.assert_allclose(ev.heel_strike_s, [1.0, 2.5])
    ev2 = events_from_times([2.5, np.nan, 1.0], [1.6])
    np.testing.assert_allclose(ev2.heel_strike_s, [1.0, 2.5])
    np.testing.assert_allclose(ev2.toe_off_s, [1.6])


def test_compare_events_counts_and_error() -> None:
    m = compare_events([1.01, 2.0, 2.02, 5.0], [1.0, 2.01, 3.0], tolerance_s=0.05)
    assert m.n_matched == 2
    np.testing.assert_array_equal(m.matched, [[0, 0], [1, 1]])  # 2.0 nearer to 2.01 than 2.02
    np.testing.assert_array_equal(m.missed, [2])
    np.testing.assert_array_equal(m.extra, [2, 3])
    assert m.mean_abs_error_s == pytest.approx(0.01)
    assert m.as_dict()["extra"] == 2
    assert np.isnan(compare_events([], [1.0], 0.1).mean_abs_error_s)


def test_knee_fallback_on_winter_cycles() -> None:
    from gaitdata.gait.targets import normative_knee_curve

    tf, q, _ = normative_knee_curve()
    n_cyc, per = 8, 110
    t = np.arange(n_cyc * per + 30) / per
    knee = np.interp(t % 1.0, tf, q, period=1.0)
    ev = events_from_knee(knee, FPS)
    # toe off near 60 % of each stride (the mid level between stance minimum and swing peak)
    frac_to = (ev.toe_off_s * FPS / per) % 1.0
    assert ev.toe_off_s.size == n_cyc and np.all(np.abs(frac_to - 0.60) < 0.03)
    # heel strike = terminal-swing minimum at ~98 % of the stride (2 % early at most)
    frac_hs = (ev.heel_strike_s * FPS / per) % 1.0
    assert ev.heel_strike_s.size >= n_cyc
    assert np.all((frac_hs > 0.95) | (frac_hs < 0.01))


# ------------------------------------------------------------------------- real recordings


def _c3d_reference(path: Path) -> tuple[dict[str, np.ndarray], np.ndarray, float]:
    import ezc3d

    c = ezc3d.c3d(str(path))
    p = c["parameters"]
    first = c["header"]["points"]["first_frame"] / p["POINT"]["RATE"]["value"][0]
    times = np.asarray(p["EVENT"]["TIMES"]["value"])[1] - first
    ref = {
        side: np.sort(times[[lab == "Foot Strike" and ctx == side.capitalize()
                             for lab, ctx in zip(p["EVENT"]["LABELS"]["value"],
                                                 p["EVENT"]["CONTEXTS"]["value"], strict=True)]])
        for side in ("left", "right")
    }
    return ref, c["data"]["analogs"][0], float(p["PROCESSING"]["Bodymass"]["value"][0])


def test_c3d_force_plates_match_foot_strikes_raw(gait_data_dir: Path) -> None:
    """The trial's own events vs heel strikes from each plate (plate 1 = left, 2 = right; the
    other foot sometimes loads a plate, so a plate's unloaded interval can be a few frames)."""
    ref, analogs, mass = _c3d_reference(gait_data_dir / "gaitalytics_treadmill_events.c3d")
    for side, ch in (("left", 2), ("right", 8)):
        fz_100 = analogs[ch].reshape(-1, 10).mean(axis=1)  # 1 kHz -> 100 Hz frames
        assert contact_sign(analogs[ch]) == -1.0  # the plates' raw Fz is negative under load
        for sig, fs in ((fz_100, 100.0), (analogs[ch], 1000.0)):
            ev = detect_contact_events(sig, fs, sign=-1.0)
            m = compare_events(ev.heel_strike_s, ref[side], tolerance_s=0.1)
            assert ref[side].size == 11
            assert m.missed.size == 0 and m.extra.size == 0, (side, fs, m.as_dict())
            assert m.mean_abs_error_s <= 0.02, (side, fs, m.as_dict())  # <= 2 frames at 100 Hz
        _ = mass


def test_c3d_recipe_dataset_segments_like_the_trial(
    gait_data_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from gaitdata.pipeline import ingest

    recipe = Path(__file__).resolve().parents[2] / "datasets" / "gaitalytics-treadmill-c3d"
    ds = ingest([gait_data_dir / "gaitalytics_treadmill_events.c3d"],
                mapping=recipe / "mapping.toml", out=tmp_path / "c3d", progress=False)
    assert ds.episode_metadata(0)["mass_kg"] == pytest.approx(55.3, abs=0.1)
    maes = {}
    for side, plate in (("left", "fz1_n"), ("right", "fz2_n")):
        # default: sign decided from the signal (the recipe negates Fz), threshold from mass_kg
        ev = episode_events(ds, 0, contact=f"observation.force_plates.{plate}")
        ref = logged_events(ds, 0, f"heel_strike_{side}")
        assert ref is not None and ref.size == 11
        m = compare_events(ev.heel_strike_s, ref, tolerance_s=0.1)
        assert m.missed.size == 0 and m.extra.size == 0, (side, m.as_dict())
        maes[side] = m.mean_abs_error_s * ds.fps
    # measured: left 0.61 frames, right 1.19 frames
    assert maes["left"] <= 2.0 and maes["right"] <= 2.0, maes
    # the same from the command line, with the trial's knee angle (no action feature)
    from gaitdata.cli import main

    status = main(["cycles", str(ds.root), "--contact", "observation.force_plates.fz2_n",
                   "--knee", "observation.state.knee_angle_right_rad", "--plot",
                   str(tmp_path / "knee.png")])
    out = capsys.readouterr().out
    assert status == 0 and "10 gait cycles in 1 episodes (events: contact" in out
    assert "plot:" in out and (tmp_path / "knee.png").is_file()


def test_gaitmap_gyro_strides_match_annotated_borders(gait_data_dir: Path) -> None:
    """Stride borders of gaitmap's sample (samples at 204.8 Hz; consecutive strides share a border;
    a walking bout's strides are contiguous) vs toe offs from the sagittal gyroscope (gyr_y)."""
    imu = pd.read_csv(gait_data_dir / "gaitmap_imu_sample.csv", header=[0, 1], index_col=0)
    borders = pd.read_csv(gait_data_dir / "gaitmap_stride_borders_sample.csv")
    fs = 204.8
    for foot, n_strides in (("left", 28), ("right", 30)):
        ann = borders[borders.foot == foot]
        assert len(ann) == n_strides
        ev = events_from_gyro(imu[(f"{foot}_sensor", "gyr_y")].to_numpy(), fs)
        to = np.round(ev.toe_off_s * fs).astype(int)
        detected = {(a, b) for a, b in itertools.pairwise(to) if (b - a) / fs < 1.5}
        annotated = set(zip(ann.start, ann.end, strict=True))
        found = annotated & detected
        # every stride but the last one of a walking bout (the stopping step) is found, with
        # both borders on the exact annotated sample
        assert len(found) >= n_strides - 1, (foot, sorted(annotated - detected))
        assert len(detected - annotated) <= 1, (foot, sorted(detected - annotated))


def test_gaitmap_recipe_dataset_gyro_events(gait_data_dir: Path, tmp_path: Path) -> None:
    from gaitdata.pipeline import ingest

    recipe = Path(__file__).resolve().parents[2] / "datasets" / "gaitmap-imu"
    ds = ingest([gait_data_dir / "gaitmap_imu_sample.csv"], mapping=recipe / "mapping.toml",
                out=tmp_path / "gm", progress=False)
    borders = pd.read_csv(gait_data_dir / "gaitmap_stride_borders_sample.csv")
    for foot in ("left", "right"):
        g = np.asarray(ds.to_numpy(f"observation.imu_{foot}.gyr_y", episodes=[0])).ravel()
        ev = events_from_gyro(g, ds.fps)  # rad/s at 200 fps: the rule is unit-free
        ann = borders[borders.foot == foot]
        ref = np.unique(np.r_[ann.start, ann.end]) / 204.8
        m = compare_events(ev.toe_off_s, ref, tolerance_s=0.05)
        assert m.missed.size <= 1 and m.extra.size <= 1, m.as_dict()
        assert m.mean_abs_error_s < 1.0 / ds.fps, m.as_dict()  # measured ~0.35 frame
    # the cycle table from the gyroscope fallback: heel strikes vs the motion-capture initial
    # contacts of gaitmap's stride events (samples at 204.8 Hz)
    ic = pd.read_csv(gait_data_dir / "gaitmap_stride_events_sample.csv")
    cyc = segment(ds, gyro="observation.imu_right.gyr_y")
    assert cyc.attrs["event_source"] == "gyro"
    ref = ic[ic.foot == "right"].ic.to_numpy() / 204.8
    m = compare_events(cyc.heel_strike_s.to_numpy(), ref, tolerance_s=0.05)
    assert m.n_matched >= ref.size - 2 and m.mean_abs_error_s < 0.01, m.as_dict()


def _chatter_stance() -> np.ndarray:
    """One stance, hand-built at 100 Hz (body weight 1000 -> on 100, off 80): 0 to frame 50, ramp
    +50 per frame to a 500 plateau, from frame 150 four 5-frame blocks chattering between 90 and
    110 (below the on level, above the off level), then a ramp of −11 per frame from 110 to 0."""
    f = np.zeros(300)
    f[50:61] = 50.0 * np.arange(11)
    f[61:150] = 500.0
    f[150:170] = np.repeat([90.0, 110.0, 90.0, 110.0], 5)
    f[170:181] = 110.0 - 11.0 * np.arange(11)
    return f


def test_contact_chatter_near_threshold_is_one_stance_by_hysteresis() -> None:
    f = _chatter_stance()
    ev = detect_contact_events(f, FPS, body_weight=1000.0, onset_frac=None)
    assert ev.info["on_level"] == 100.0 and ev.info["off_level"] == 80.0  # 0 + 0.8 · 100
    # one stance: on at f[52] = 100 exactly; off between f[172] = 88 and f[173] = 77 through 80
    np.testing.assert_allclose(ev.heel_strike_s, [52.0 / FPS], atol=1e-12)
    np.testing.assert_allclose(ev.toe_off_s, [(172.0 + 8.0 / 11.0) / FPS], atol=1e-12)
    # the default timing level: 5 % of 1000 above the swing minimum 0 -> 50, between f[175] = 55
    # and f[176] = 44 (a detector without hysteresis ends the stance at frame 150, 0.25 s early)
    ev5 = detect_contact_events(f, FPS, body_weight=1000.0)
    np.testing.assert_allclose(ev5.toe_off_s, [(175.0 + 5.0 / 11.0) / FPS], atol=1e-12)
    np.testing.assert_allclose(ev5.heel_strike_s, [51.0 / FPS], atol=1e-12)  # 50 at f[51]
    # hysteresis 1.0 (off = on): the chatter now ends the stance at the first dip
    ev1 = detect_contact_events(f, FPS, body_weight=1000.0, onset_frac=None, hysteresis=1.0)
    assert ev1.info["off_level"] == 100.0
    np.testing.assert_allclose(ev1.toe_off_s[0], (149.0 + 400.0 / 410.0) / FPS, atol=1e-12)


def test_hysteresis_state_known_answer() -> None:
    from gaitdata.gait.events import hysteresis_state

    x = np.array([5.0, 9.0, 10.0, 9.0, 8.5, 8.0, 9.5, 10.5, 7.0])
    got = hysteresis_state(x, on_level=10.0, off_level=8.0)
    np.testing.assert_array_equal(got, [0, 0, 1, 1, 1, 0, 0, 1, 0])
    np.testing.assert_array_equal(hysteresis_state(np.array([9.0, 10.0]), 10.0, 8.0), [-1, 1])


def _pulses() -> np.ndarray:
    """Rectangular loads of 500 on frames [10, 40), [45, 80) and [90, 100) (cut by the end)."""
    f = np.zeros(100)
    f[10:40] = f[45:80] = f[90:100] = 500.0
    return f


def test_merge_and_minimum_durations_at_their_edges() -> None:
    """Known answers on rectangular pulses (on 50, off 40 with a body weight of 500): each rise
    is crossed 0.1 frame after the last zero, each fall 0.92 frame after the last 500."""
    kw: dict[str, float | None] = {"body_weight": 500.0, "onset_frac": None}
    ev = detect_contact_events(_pulses(), FPS, min_swing_s=0.05, min_stance_s=0.3, **kw)
    # a 5-frame swing is exactly min_swing_s: not merged; a 30-frame stance exactly
    # min_stance_s: kept; the last, cut by the record's end, kept whatever its length, no toe off
    np.testing.assert_allclose(ev.heel_strike_s, np.array([9.1, 44.1, 89.1]) / FPS, atol=1e-12)
    np.testing.assert_allclose(ev.toe_off_s, np.array([39.92, 79.92]) / FPS, atol=1e-12)
    merged = detect_contact_events(_pulses(), FPS, min_swing_s=0.051, min_stance_s=0.3, **kw)
    np.testing.assert_allclose(merged.heel_strike_s, np.array([9.1, 89.1]) / FPS, atol=1e-12)
    np.testing.assert_allclose(merged.toe_off_s, [79.92 / FPS], atol=1e-12)
    short = detect_contact_events(_pulses(), FPS, min_swing_s=0.05, min_stance_s=0.31, **kw)
    np.testing.assert_allclose(short.heel_strike_s, np.array([44.1, 89.1]) / FPS, atol=1e-12)
    np.testing.assert_allclose(short.toe_off_s, [79.92 / FPS], atol=1e-12)
    zero = detect_contact_events(_pulses(), FPS, min_swing_s=0.0, min_stance_s=0.0,
                                 onset_frac=0.0, body_weight=500.0)
    assert zero.heel_strike_s.size == 3 and zero.toe_off_s.size == 2


def test_a_flat_signal_has_no_events_and_says_its_levels() -> None:
    ev = detect_contact_events(np.full(200, 3.0), FPS)
    assert ev.heel_strike_s.shape == (0,) and ev.toe_off_s.shape == (0,)
    assert ev.source == "contact" and ev.info == {"baseline": 3.0, "scale": 0.0}


def test_baseline_and_scale_are_the_documented_percentiles() -> None:
    f = np.random.default_rng(5).gamma(2.0, 100.0, 500)
    ev = detect_contact_events(f, FPS)
    b = float(np.percentile(f, 2.0))
    assert ev.info["baseline"] == b and ev.info["scale"] == float(np.percentile(f, 98.0)) - b
    assert ev.info["on_level"] == pytest.approx(b + 0.1 * ev.info["scale"])
    assert ev.info["off_level"] == pytest.approx(b + 0.08 * ev.info["scale"])


@pytest.mark.parametrize("bad", [
    {"threshold_frac": 0.0}, {"threshold_frac": 1.0}, {"hysteresis": 0.0}, {"hysteresis": 1.01},
    {"body_weight": 0.0}, {"body_weight": float("inf")}, {"onset_frac": -0.01},
    {"onset_frac": 1.0}, {"baseline_window_s": 0.0}, {"min_stance_s": -0.1},
    {"min_swing_s": -0.1}, {"sign": 0.5}])
def test_each_parameter_edge_is_refused(bad: dict[str, float]) -> None:
    with pytest.raises(ConfigError) as info:
        detect_contact_events(_pulses(), FPS, **bad)  # type: ignore[arg-type]
    assert len(info.value.problems) == 1 and next(iter(bad)) in info.value.problems[0]
