"""Gait events, known answers on crafted signals (fast; the mutation group ``events`` runs it):
the knee and gyroscope fallbacks on piecewise-linear cycles, flags and logged times, event
matching, the contact sign's histogram rule, contact detection at its edges (the onset window,
one-sample stances, stances at the record's ends, the running baseline) and the input checks.

Every expected time below is derived by hand from the rule in the function's docstring: the
signals are piecewise linear between integer frames, so a threshold crossing interpolated between
two samples is exact.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pytest
from scipy.ndimage import minimum_filter1d, uniform_filter1d

from gaitdata.errors import ConfigError
from gaitdata.gait import (
    compare_events,
    contact_sign,
    detect_contact_events,
    events_from_flags,
    events_from_gyro,
    events_from_knee,
    events_from_times,
)
from gaitdata.gait.events import hysteresis_state

FPS = 100.0


def piecewise(knots: list[tuple[float, float]], n: int) -> np.ndarray:
    """Samples 0..n-1 of the piecewise-linear curve through ``knots`` (frame, value)."""
    xs, ys = zip(*sorted(knots), strict=True)
    return np.interp(np.arange(n, dtype=np.float64), xs, ys)


# -- the knee fallback --------------------------------------------------------------------------

# one stride from the swing's rise r: up to the peak at r+15, down to the heel strike minimum 0 at
# r+59 (in the first half between the peak and the next swing), a lower dip at r+66 (in the
# second half: not the heel strike), stance, flat 0.05 until the next rise
KNEE = [(0, 0.05), (15, 1.0), (59, 0.0), (63, 0.1), (66, -0.05), (75, 0.2), (95, 0.05)]


def knee_strides(starts: list[int], n: int, tail: Sequence[tuple[float, float]] = ()) -> np.ndarray:
    knots = [(0.0, 0.05)] + [(r + t, v) for r in starts for t, v in KNEE] + list(tail)
    if max(k[0] for k in knots) < n:
        knots.append((float(n), 0.05))
    return piecewise(knots, n)


def knee_level(q: np.ndarray) -> float:
    lo, hi = float(np.percentile(q, 2.0)), float(np.percentile(q, 98.0))
    return lo + 0.5 * (hi - lo)


def test_knee_known_answer_on_crafted_strides() -> None:
    starts = [20, 120, 220, 320]
    q = knee_strides(starts, 400)
    ev = events_from_knee(q, FPS)
    level = knee_level(q)
    # toe off: the rise from 0.05 at r to 1.0 at r+15 crosses the level
    to = [r + (level - 0.05) * 15.0 / 0.95 for r in starts]
    np.testing.assert_allclose(ev.toe_off_s, np.array(to) / FPS, rtol=0, atol=1e-12)
    # heel strike: the minimum in the first half between the peak and the next swing (r+59);
    # after the last swing: the minimum of the rest of the record (the dip at r+66)
    np.testing.assert_array_equal(ev.heel_strike_s, np.array([79.0, 179.0, 279.0, 386.0]) / FPS)
    assert ev.source == "knee"
    # NaN gaps are filled by linear interpolation: the same events
    gaps = q.copy()
    gaps[[5, 30, 31, 150, 399]] = np.nan
    ev2 = events_from_knee(gaps, FPS)
    np.testing.assert_allclose(ev2.toe_off_s, ev.toe_off_s, atol=1e-12)
    np.testing.assert_array_equal(ev2.heel_strike_s, ev.heel_strike_s)


def square(n: int, swings: list[tuple[int, int, float]]) -> np.ndarray:
    """0 everywhere, ``height`` on [start, start + width) for each (start, width, height)."""
    q = np.zeros(n)
    for a, w, h in swings:
        q[a : a + w] = h
    return q


def test_knee_swings_merge_when_they_start_less_than_min_stride_apart() -> None:
    # level 0.5 (2nd / 98th percentiles 0 and 1); a rise 0 -> 1 is crossed half a frame early
    apart = square(300, [(20, 20, 1.0), (70, 20, 1.0), (200, 20, 1.0)])  # starts 0.5 s apart
    ev = events_from_knee(apart, FPS)
    np.testing.assert_array_equal(ev.toe_off_s, np.array([19.5, 69.5, 199.5]) / FPS)
    np.testing.assert_array_equal(ev.heel_strike_s, np.array([40.0, 90.0, 220.0]) / FPS)
    # 0.49 s apart: one swing [20, 89); its peak is the first sample of the higher second part
    close = square(300, [(20, 20, 0.9), (69, 20, 1.0), (200, 20, 1.0)])
    ev = events_from_knee(close, FPS)
    np.testing.assert_allclose(ev.toe_off_s, np.array([19.5 + 0.5 / 0.9 - 0.5, 199.5]) / FPS,
                               atol=1e-12)
    np.testing.assert_array_equal(ev.heel_strike_s, np.array([89.0, 220.0]) / FPS)


def test_knee_shortest_swing_is_min_swing_s() -> None:
    q = square(300, [(20, 15, 1.0), (120, 14, 1.0), (220, 20, 1.0)])  # 0.15 s kept, 0.14 s not
    ev = events_from_knee(q, FPS)
    np.testing.assert_array_equal(ev.toe_off_s, np.array([19.5, 219.5]) / FPS)
    np.testing.assert_array_equal(ev.heel_strike_s, np.array([35.0, 240.0]) / FPS)


@pytest.mark.parametrize(("tail", "n", "last_hs"), [
    # the record ends in a swing that dips and rises again above the level: no heel strike
    ([(335, 1.0), (340, 0.7), (346, 0.9)], 347, None),
    # it ends after the swing while the knee still extends: the minimum is the last sample
    ([(335, 1.0), (349, 0.0)], 350, None),
    # the minimum is the second-to-last sample: a real minimum
    ([(335, 1.0), (348, 0.0), (349, 0.01)], 350, 348.0),
    # the sample right after the peak is the minimum
    ([(335, 0.95), (345, 1.0), (346, -0.2), (347, 0.1)], 360, 346.0),
])
def test_knee_last_swing_heel_strike_only_at_a_real_minimum(
    tail: list[tuple[float, float]], n: int, last_hs: float | None
) -> None:
    q = knee_strides([20, 120, 220], n, [(320.0, 0.05), *tail])
    ev = events_from_knee(q, FPS)
    want = [79.0, 179.0, 279.0] + ([last_hs] if last_hs is not None else [])
    np.testing.assert_array_equal(ev.heel_strike_s, np.array(want) / FPS)
    assert ev.toe_off_s.size == 4


def test_knee_swings_at_the_first_samples() -> None:
    # a swing already in progress at frame 0: no toe off; one starting at frame 1: toe off at 0.5
    q0 = square(300, [(0, 20, 1.0), (100, 20, 1.0), (200, 20, 1.0)])
    np.testing.assert_array_equal(events_from_knee(q0, FPS).toe_off_s,
                                  np.array([99.5, 199.5]) / FPS)
    q1 = square(300, [(1, 20, 1.0), (100, 20, 1.0), (200, 20, 1.0)])
    np.testing.assert_array_equal(events_from_knee(q1, FPS).toe_off_s,
                                  np.array([0.5, 99.5, 199.5]) / FPS)


def test_knee_flat_and_bad_input() -> None:
    ev = events_from_knee(np.full(100, 0.3), FPS)
    assert ev.heel_strike_s.shape == (0,) and ev.toe_off_s.shape == (0,) and ev.source == "knee"
    with pytest.raises(ConfigError, match=r"knee angle: expected a 1-D signal of shape \(n,\)"):
        events_from_knee(np.zeros((4, 2)), FPS)
    with pytest.raises(ConfigError, match="knee angle: the signal has no finite sample"):
        events_from_knee(np.full(4, np.nan), FPS)


# -- the gyroscope fallback -----------------------------------------------------------------------

# one stride of 150 frames from the swing start r: a push-off peak +2 at r-5, the swing rotation
# down to -5 at r+20, back up through the stance level 0 at r+38.75 (between -0.3 at r+38 and
# 0.1 at r+39; a kink there, so extrapolating from the next samples would miss it) to +0.6 at
# r+41, 0 at r+46
GYRO = [(-10, 0.0), (-5, 2.0), (0, 0.0), (20, -5.0), (38, -0.3), (39, 0.1), (41, 0.6),
        (46, 0.0)]


def gyro_strides(starts: list[int], n: int, extra: Sequence[tuple[float, float]] = ()
                 ) -> np.ndarray:
    knots = [(0.0, 0.0), (float(n), 0.0)] + [(r + t, v) for r in starts for t, v in GYRO]
    return piecewise(knots + list(extra), n)


def test_gyro_known_answer_on_crafted_strides() -> None:
    starts = [30, 180, 330, 480]
    g = gyro_strides(starts, 620)
    assert np.median(g) == 0.0
    ev = events_from_gyro(g, FPS)
    np.testing.assert_array_equal(ev.toe_off_s, (np.array(starts) - 5.0) / FPS)
    np.testing.assert_allclose(ev.heel_strike_s, (np.array(starts) + 38.75) / FPS, atol=1e-12)
    assert ev.source == "gyro"
    mirrored = events_from_gyro(-g + 3.0, FPS, sign=-1.0)  # sign and offset: the same events
    np.testing.assert_allclose(mirrored.heel_strike_s, ev.heel_strike_s, atol=1e-12)
    np.testing.assert_array_equal(mirrored.toe_off_s, ev.toe_off_s)


def test_gyro_first_swing_without_its_push_off_window_and_last_without_return() -> None:
    # the first swing is below the threshold from frame 10: the 0.15 s before it are not all in
    # the record, no toe off; the last swing (push-off at 445) never rises back to the stance
    # level: no heel strike
    g = gyro_strides([4, 154, 304], 480, [(440.0, 0.0), (445.0, 2.0), (450.0, 0.0),
                                          (470.0, -5.0), (479.0, -4.0)])
    ev = events_from_gyro(g, FPS)
    np.testing.assert_array_equal(ev.toe_off_s, np.array([149.0, 299.0, 445.0]) / FPS)
    np.testing.assert_allclose(ev.heel_strike_s, np.array([42.75, 192.75, 342.75]) / FPS,
                               atol=1e-12)


def _threshold(g: np.ndarray, frac: float = 0.3) -> float:
    level = float(np.median(g))
    return level - frac * (level - float(np.percentile(g, 1.0)))


def test_gyro_short_excursions_are_dropped_or_merged() -> None:
    starts = [30, 180, 330, 480]
    base = gyro_strides(starts, 620)
    thr = _threshold(base)
    # a 12-frame dip below the swing threshold 0.3 s before the second swing: longer than
    # min_swing_s / 3, so kept and merged with the swing (starts < 0.5 s apart): the toe off
    # moves to the push-off window before the dip (its maximum is the first swing's overshoot
    # tail: 0 at frame 150 - 15 = 135 .. 150, the first sample of the window)
    g = base.copy()
    g[150:162] = thr - 1.0
    ev = events_from_gyro(g, FPS)
    assert _threshold(g) == pytest.approx(thr, abs=0.2)
    np.testing.assert_array_equal(ev.toe_off_s, np.array([25.0, 135.0, 325.0, 475.0]) / FPS)
    np.testing.assert_allclose(ev.heel_strike_s, (np.array(starts) + 38.75) / FPS, atol=1e-12)
    # a 4-frame dip (< min_swing_s / 3 = 5 frames) is ignored, a 5-frame one merges
    g4 = base.copy()
    g4[150:154] = thr - 1.0
    np.testing.assert_array_equal(events_from_gyro(g4, FPS).toe_off_s,
                                  (np.array(starts) - 5.0) / FPS)
    g5 = base.copy()
    g5[150:155] = thr - 1.0
    np.testing.assert_array_equal(events_from_gyro(g5, FPS).toe_off_s,
                                  np.array([25.0, 135.0, 325.0, 475.0]) / FPS)
    # a lone 12-frame dip far from any swing: kept by the first filter, shorter than
    # min_swing_s after merging: no event
    lone = gyro_strides([30, 330, 480], 620)
    lone[200:212] = _threshold(lone) - 1.0
    ev = events_from_gyro(lone, FPS)
    np.testing.assert_array_equal(ev.toe_off_s, np.array([25.0, 325.0, 475.0]) / FPS)
    np.testing.assert_allclose(ev.heel_strike_s, np.array([68.75, 368.75, 518.75]) / FPS,
                               atol=1e-12)


def test_gyro_settings_move_the_events_as_documented() -> None:
    starts = [30, 180, 330, 480]
    g = gyro_strides(starts, 620)
    # min_stride_s = 1.5 s: a swing starting exactly 1.5 s after the previous is not merged,
    # 1.51 s merges it (its heel strike is that of the merged swing's minimum)
    ev = events_from_gyro(g, FPS, min_stride_s=1.5)
    assert ev.toe_off_s.size == 4
    ev = events_from_gyro(g, FPS, min_stride_s=1.51)
    np.testing.assert_array_equal(ev.toe_off_s, np.array([25.0, 325.0]) / FPS)
    np.testing.assert_allclose(ev.heel_strike_s, np.array([68.75, 368.75]) / FPS, atol=1e-12)
    # min_swing_s longer than every swing: none
    long = events_from_gyro(g, FPS, min_swing_s=1.0)
    assert long.toe_off_s.shape == (0,) and long.heel_strike_s.shape == (0,)
    # pre_swing_s = 0.01 s: the window [a - 1, a] misses the push-off peak (at r - 5)
    thr_run_start = [int(np.flatnonzero(g[r:] < _threshold(g))[0]) + r for r in starts]
    pre = events_from_gyro(g, FPS, pre_swing_s=0.01)
    want = [a - 1 + int(np.argmax(g[a - 1 : a + 1])) for a in thr_run_start]
    np.testing.assert_array_equal(pre.toe_off_s, np.array(want, dtype=float) / FPS)
    # swing_frac 0.9: only the deepest part is the swing; the toe off is the maximum of the
    # 15 frames before where it starts
    deep = events_from_gyro(g, FPS, swing_frac=0.9, min_swing_s=0.03)
    a90 = [int(np.flatnonzero(g[r:] < _threshold(g, 0.9))[0]) + r for r in starts]
    want90 = [a - 15 + int(np.argmax(g[a - 15 : a + 1])) for a in a90]
    np.testing.assert_array_equal(deep.toe_off_s, np.array(want90, dtype=float) / FPS)


def test_gyro_is_unit_free_and_needs_an_amplitude() -> None:
    starts = [30, 180, 330, 480]
    g = gyro_strides(starts, 620)
    small = events_from_gyro(0.1 * g, FPS)  # amplitude below 1: the same events
    np.testing.assert_array_equal(small.toe_off_s, (np.array(starts) - 5.0) / FPS)
    np.testing.assert_allclose(small.heel_strike_s, (np.array(starts) + 38.75) / FPS, atol=1e-12)
    # the 1st percentile equals the median (0.5 % of the samples below): no amplitude, no
    # swing, even though a 0.2 s excursion lies below the median
    z = np.zeros(4000)
    z[2000:2020] = -10.0
    ev = events_from_gyro(z, FPS)
    assert ev.toe_off_s.shape == (0,) and ev.heel_strike_s.shape == (0,)


def test_gyro_square_swings_at_their_edges() -> None:
    """Square strides: push-off +2 on the 5 frames before each swing, swing -5; the threshold is
    0 - 0.3 * 5 = -1.5, so each swing is exactly its -5 frames. The first swing starts at frame
    15 = pre_swing_s · fps (its push-off window starts at frame 0: toe off); a swing of exactly
    min_swing_s = 15 frames is kept; the heel strike is the first sample back at 0."""
    g = np.zeros(700)
    for a, w in ((15, 20), (200, 15), (400, 20)):
        g[a - 5 : a] = 2.0
        g[a : a + w] = -5.0
    ev = events_from_gyro(g, FPS)
    np.testing.assert_array_equal(ev.toe_off_s, np.array([10.0, 195.0, 395.0]) / FPS)
    np.testing.assert_array_equal(ev.heel_strike_s, np.array([35.0, 215.0, 420.0]) / FPS)
    # the record ends one sample after the last swing rises back: that sample is its heel strike
    end = g[:421]
    np.testing.assert_array_equal(events_from_gyro(end, FPS).heel_strike_s,
                                  np.array([35.0, 215.0, 420.0]) / FPS)


def test_gyro_flat_and_bad_input() -> None:
    ev = events_from_gyro(np.full(100, 1.5), FPS)
    assert ev.heel_strike_s.shape == (0,) and ev.toe_off_s.shape == (0,) and ev.source == "gyro"
    with pytest.raises(ConfigError, match=r"gyroscope signal: expected a 1-D signal"):
        events_from_gyro(np.zeros((3, 3)), FPS)
    with pytest.raises(ConfigError, match="positive sampling rate"):
        events_from_gyro(np.zeros(10), -1.0)


# -- flags, logged times ------------------------------------------------------------------------

def test_flags_known_answer() -> None:
    hs = np.array([3, 3, 0, 0, 7, 0, 0, 0, -1, 0])  # nonzero is true; true at 0: no edge
    to = np.array([0, 0, 1, 1, 0, 0, 2, 2, 0, 0])
    ev = events_from_flags(hs, 2.0, to)
    np.testing.assert_array_equal(ev.heel_strike_s, [2.0, 4.0])  # frames 4 and 8 at 2 Hz
    np.testing.assert_array_equal(ev.toe_off_s, [1.0, 3.0])  # frames 2 and 6
    assert ev.source == "flags" and ev.heel_strike_s.dtype == np.float64
    only = events_from_flags(hs, 1.0)  # 1 Hz is a valid rate
    np.testing.assert_array_equal(only.heel_strike_s, [4.0, 8.0])
    assert only.toe_off_s.shape == (0,)
    with pytest.raises(ConfigError, match=r"event flags: expected shape \(n,\), got \(2, 2\)"):
        events_from_flags(np.zeros((2, 2)), FPS)


def test_times_known_answer() -> None:
    ev = events_from_times([3, 1, 2], [[0.5, np.nan], [np.inf, 0.25]])
    np.testing.assert_array_equal(ev.heel_strike_s, [1.0, 2.0, 3.0])
    assert ev.heel_strike_s.dtype == np.float64
    np.testing.assert_array_equal(ev.toe_off_s, [0.25, 0.5])  # ravelled, NaN and inf dropped
    assert ev.source == "logged"
    none = events_from_times([1.0])
    assert none.toe_off_s.shape == (0,) and none.toe_off_s.dtype == np.float64


# -- matching -----------------------------------------------------------------------------------

def test_compare_events_nearest_pairs_first_and_one_to_one() -> None:
    # 1.3 is nearer to 1.25 than 1.0 is: 1.3 takes it, 1.0 is extra
    m = compare_events([1.0, 1.3], [1.25], tolerance_s=0.5)
    np.testing.assert_array_equal(m.matched, [[1, 0]])
    np.testing.assert_array_equal(m.extra, [0])
    np.testing.assert_allclose(m.errors_s, [0.05])
    # one detected event is used once
    m = compare_events([1.0], [0.9, 1.2], tolerance_s=0.5)
    np.testing.assert_array_equal(m.matched, [[0, 0]])
    np.testing.assert_array_equal(m.missed, [1])
    # crossing pairs are listed in reference order
    m = compare_events([1.0, 1.05], [1.04, 1.2], tolerance_s=0.3)
    np.testing.assert_array_equal(m.matched, [[1, 0], [0, 1]])
    np.testing.assert_allclose(m.errors_s, [1.05 - 1.04, 1.0 - 1.2])
    assert m.mean_abs_error_s == pytest.approx((0.01 + 0.2) / 2)
    assert m.as_dict() == {"matched": 2, "missed": 0, "extra": 0,
                           "mean_abs_error_s": m.mean_abs_error_s,
                           "max_abs_error_s": pytest.approx(0.2)}


def test_compare_events_tolerance_is_inclusive_and_positive() -> None:
    m = compare_events([0.5], [0.25], tolerance_s=0.25)  # exactly the tolerance (binary exact)
    assert m.n_matched == 1
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ConfigError, match="tolerance_s: expected a positive time in s"):
            compare_events([1.0], [1.0], tolerance_s=bad)


def test_compare_events_types_and_empty_results() -> None:
    m = compare_events([1, 2], [2, 3], tolerance_s=0.5)  # integer seconds in
    assert m.errors_s.dtype == np.float64
    np.testing.assert_array_equal(m.matched, [[1, 0]])
    np.testing.assert_array_equal(m.extra, [0])
    np.testing.assert_array_equal(m.missed, [1])
    none = compare_events([5.0], [1.0, 2.0], tolerance_s=0.1)
    assert none.matched.shape == (0, 2) and none.matched.dtype == np.int64
    assert none.missed.dtype == np.int64 and none.extra.dtype == np.int64
    np.testing.assert_array_equal(none.missed, [0, 1])
    np.testing.assert_array_equal(none.extra, [0])
    d = none.as_dict()
    assert (d["matched"], d["missed"], d["extra"]) == (0, 2, 1)
    assert np.isnan(d["mean_abs_error_s"]) and np.isnan(d["max_abs_error_s"])


def test_compare_events_ties_are_taken_in_detected_then_reference_order() -> None:
    # every detected event is exactly 0.5 s from two references: 40 tied candidate pairs; the
    # stable order takes (0, 0), (1, 1), ... so the last reference is missed
    d = np.arange(20.0) + 0.5
    r = np.arange(21.0)
    m = compare_events(d, r, tolerance_s=0.5)
    np.testing.assert_array_equal(m.matched, np.column_stack([np.arange(20), np.arange(20)]))
    np.testing.assert_array_equal(m.missed, [20])


# -- the contact sign ---------------------------------------------------------------------------

def test_contact_sign_histogram_rule_known_answers() -> None:
    rng = np.random.default_rng(0)
    # flat: +1 (nothing to decide)
    assert contact_sign(np.full(50, 7.0)) == 1.0
    # a cluster at 0.3 of the [1st, 99th] percentile range: the mode is in the lower half
    f = np.concatenate([np.full(400, 0.3), rng.uniform(0.0, 1.0, 600)])
    assert contact_sign(f) == 1.0
    # a cluster near the top, plus 0.5 % outliers far above: the 99th percentile ignores them
    f = np.concatenate([np.full(400, 0.8), rng.uniform(0.0, 1.0, 595), np.full(5, 100.0)])
    assert contact_sign(f) == -1.0
    # ... and the histogram spans [1st, 99th] too: 0.5 % outliers far below do not widen it
    f = np.concatenate([np.full(400, 0.8), rng.uniform(0.0, 1.0, 595), np.full(5, -100.0)])
    assert contact_sign(f) == -1.0
    # percentiles exactly 0 and 1 (2 % of the samples at each): 50 bins of 0.02; a cluster at
    # 0.495 is in the bin [0.48, 0.50), centre 0.49 < 0.5 (with 51 bins its centre would be 0.5)
    f = np.concatenate([np.zeros(20), np.ones(20), np.full(400, 0.495), rng.uniform(0, 1, 560)])
    assert tuple(np.percentile(f, [1.0, 99.0])) == (0.0, 1.0)
    assert contact_sign(f) == 1.0
    # 1.5 % outliers far below: the 1st percentile is among them (range [-100, 1], centre
    # -49.5, the cluster at 0.4 is in the upper half); the 2nd would not be
    f = np.concatenate([np.full(15, -100.0), np.full(400, 0.4), rng.uniform(0.0, 1.0, 585)])
    assert contact_sign(f) == -1.0
    # 50 bins: the cluster at 0.51 (bin [0.50, 0.52)) is the mode, above the centre; with 10 bins
    # the dense stretch [0, 0.1) would win
    f = np.concatenate([np.full(300, 0.51), rng.uniform(0.0, 0.1, 350), rng.uniform(0, 1, 350),
                        [0.0, 1.0]])
    lo, hi = np.percentile(f, [1.0, 99.0])
    assert 0.5 * (lo + hi) < 0.505
    assert contact_sign(f) == -1.0
    with pytest.raises(ConfigError, match="contact signal: expected a 1-D signal"):
        contact_sign(np.zeros((2, 5)))


# -- contact detection at its edges ---------------------------------------------------------------

def test_onset_frac_zero_times_events_at_the_swing_minimum() -> None:
    """With ``onset_frac=0`` the timing level is the local minimum itself: the heel strike is the
    last sample at the minimum, the toe off the first (a strict ``<`` never met the minimum and
    put both at the end of the onset window, 0.1 s off)."""
    f = np.zeros(300)
    f[100:200] = 700.0 * np.minimum((np.arange(100, 200) - 100) / 5.0,
                                    (200 - np.arange(100, 200)) / 5.0).clip(0.0, 1.0)
    ev = detect_contact_events(f, FPS, body_weight=700.0, onset_frac=0.0)
    np.testing.assert_array_equal(ev.heel_strike_s, [1.0])
    np.testing.assert_array_equal(ev.toe_off_s, [2.0])


def test_a_small_scale_signal_and_small_settings_are_valid() -> None:
    """Levels are relative: a signal in kN (scale 0.7) gives the events of the same in N;
    ``body_weight`` 0.7 and ``baseline_window_s`` 0.5 are valid."""
    from tests.gaitdata.test_gait_events import HS, TO, stance_signal

    f = stance_signal(HS, TO, 600)
    ev = detect_contact_events(f, FPS)
    kn = detect_contact_events(f / 1000.0, FPS)
    np.testing.assert_allclose(kn.heel_strike_s, ev.heel_strike_s, atol=1e-12)
    np.testing.assert_allclose(kn.toe_off_s, ev.toe_off_s, atol=1e-12)
    bw = detect_contact_events(f / 1000.0, FPS, body_weight=0.7)
    np.testing.assert_allclose(bw.heel_strike_s, (np.array(HS) + 0.25) / FPS, atol=1e-12)
    assert detect_contact_events(f, FPS, baseline_window_s=0.5).heel_strike_s.size == len(HS)


def _slopes() -> np.ndarray:
    """One stance [100, 200) of 700, before it a swing rising from 0 at frame 60 to 30 at 99,
    after it one sloping down from 20 at frame 200 to 0 at 240: the local minimum depends on the
    onset window's length."""
    k = [(0.0, 0.0), (60.0, 0.0), (99.0, 30.0), (105.0, 700.0), (195.0, 700.0), (200.0, 20.0),
         (240.0, 0.0), (400.0, 0.0)]
    return piecewise(k, 400)


@pytest.mark.parametrize(("window_s", "frames"), [(None, 10), (0.1, 10), (0.01, 1), (0.3, 30)])
def test_onset_window_is_the_local_minimum_span(window_s: float | None, frames: int) -> None:
    f = _slopes()
    kw = {} if window_s is None else {"onset_window_s": window_s}  # the default is 0.1 s
    ev = detect_contact_events(f, FPS, body_weight=700.0, **kw)  # type: ignore[arg-type]
    # on 70, off 56, onset 35 above the local minimum. Heel strike: the stance starts at
    # a = 100 (f = 141.7); minimum over [100 - frames, 100) on the rise 0 -> 30 over [60, 99]
    m_hs = 30.0 * max(0.0, (100 - frames) - 60) / 39.0
    level = min(m_hs + 35.0, 70.0)
    np.testing.assert_allclose(ev.heel_strike_s, [(99.0 + (level - 30.0) / (670.0 / 6.0)) / FPS],
                               atol=1e-12)
    # toe off: b = 200 (f = 20 <= 56); minimum over [200, 200 + frames] on 20 -> 0 over 40 frames
    m_to = 20.0 - 0.5 * min(frames, 40)
    level = min(m_to + 35.0, 56.0)
    np.testing.assert_allclose(ev.toe_off_s, [(195.0 + (700.0 - level) / 136.0) / FPS],
                               atol=1e-12)


def test_the_toe_off_window_at_the_end_of_the_record_includes_the_last_sample() -> None:
    f = np.zeros(400)
    f[200:396] = 700.0
    f[396:400] = [0.0, -2.0, -4.0, -40.0]  # b = 396; the lowest value is the last sample
    ev = detect_contact_events(f, FPS, body_weight=700.0)
    # window [396, 399] (n - 1): minimum -40, level -5: between f[398] = -4 and f[399] = -40
    np.testing.assert_allclose(ev.toe_off_s, [(398.0 + 1.0 / 36.0) / FPS], atol=1e-12)


def test_the_toe_off_window_stops_at_b_plus_the_window() -> None:
    f = np.zeros(400)
    f[100:200] = 700.0
    f[200:260] = 30.0 - 0.5 * np.arange(60)  # slopes down past the 10-frame window
    ev = detect_contact_events(f, FPS, body_weight=1000.0)
    # on 100, off 80; window [200, 210]: minimum f[210] = 25, level 75, on the fall 700 -> 30
    np.testing.assert_allclose(ev.toe_off_s, [(199.0 + 625.0 / 670.0) / FPS], atol=1e-12)
    np.testing.assert_allclose(ev.heel_strike_s, [(99.0 + 50.0 / 700.0) / FPS], atol=1e-12)


def test_a_stance_ending_at_the_last_samples() -> None:
    """The record ends one sample after the stance: the toe-off window is that sample."""
    f = np.zeros(120)
    f[50:119] = 700.0
    f[50:55] = 700.0 * np.arange(5) / 5.0
    f[119] = -100.0  # the last sample, well below the off level
    on = detect_contact_events(f, FPS, body_weight=700.0, onset_frac=None)
    # off level 56: the fall 700 -> -100 between frames 118 and 119: 118 + 644 / 800
    np.testing.assert_allclose(on.toe_off_s, [(118.0 + 644.0 / 800.0) / FPS], atol=1e-12)
    five = detect_contact_events(f, FPS, body_weight=700.0)
    # onset level: min over [119, 119] = -100, + 35 = -65: 118 + 765 / 800
    np.testing.assert_allclose(five.toe_off_s, [(118.0 + 765.0 / 800.0) / FPS], atol=1e-12)


def test_one_sample_stances() -> None:
    """min_stance_s = 0 keeps a one-sample stance; its heel strike is on the rise before it, its
    toe off on the fall after it."""
    f = np.zeros(40)
    f[20] = 10.0
    ev = detect_contact_events(f, FPS, threshold=5.0, hysteresis=0.8, onset_frac=None,
                               min_stance_s=0.0, min_swing_s=0.0)
    # on 5 (absolute), off = baseline 0 + 0.8 * 5 = 4
    np.testing.assert_allclose(ev.heel_strike_s, [19.5 / FPS], atol=1e-12)
    np.testing.assert_allclose(ev.toe_off_s, [(20.0 + 6.0 / 10.0) / FPS], atol=1e-12)
    five = detect_contact_events(f, FPS, threshold=5.0, body_weight=10.0, min_stance_s=0.0)
    # onset level min(0 + 0.5, 4) = 0.5: 19.05 and 20.95
    np.testing.assert_allclose(five.heel_strike_s, [19.05 / FPS], atol=1e-12)
    np.testing.assert_allclose(five.toe_off_s, [20.95 / FPS], atol=1e-12)


def test_stances_that_cannot_be_timed() -> None:
    # starts in stance and ends in swing: no heel strike at frame 0, one toe off
    f = np.zeros(100)
    f[0:40] = 500.0
    ev = detect_contact_events(f, FPS, body_weight=500.0, onset_frac=None)
    assert ev.heel_strike_s.shape == (0,)
    np.testing.assert_allclose(ev.toe_off_s, [(39.0 + 460.0 / 500.0) / FPS], atol=1e-12)
    # undecided first sample (between off and on), one decisive swing sample, then stance
    g = np.zeros(60)
    g[0] = 45.0  # between off 40 and on 50
    g[2:40] = 500.0
    ev = detect_contact_events(g, FPS, body_weight=500.0, onset_frac=None, min_swing_s=0.0)
    np.testing.assert_allclose(ev.heel_strike_s, [(1.0 + 50.0 / 500.0) / FPS], atol=1e-12)


def test_no_stance_at_all_is_an_empty_result_with_the_levels() -> None:
    f = np.zeros(100)
    f[50:55] = 700.0  # a 0.05 s spike: shorter than min_stance_s
    f[10:11] = 700.0
    f[80:83] = 700.0  # the last stance, not at the record's end: dropped too
    ev = detect_contact_events(f, FPS, body_weight=700.0)
    assert ev.heel_strike_s.shape == (0,) and ev.toe_off_s.shape == (0,)
    assert ev.source == "contact"
    assert ev.info == {"baseline": 0.0, "scale": 700.0, "on_level": 70.0, "off_level": 56.0}
    never = detect_contact_events(f, FPS, threshold=1e9)  # nothing reaches the on level
    assert never.heel_strike_s.shape == (0,) and never.info["on_level"] == 1e9


def test_running_baseline_is_the_documented_filter() -> None:
    from tests.gaitdata.test_gait_events import HS, TO, stance_signal

    # a drift falling from 200 to 0 (the running minimum slopes at the record's start, where the
    # first heel strike is) and sensor noise
    f = (stance_signal([8, *HS[1:]], [40, *TO[1:]], 600) + np.linspace(200.0, 0.0, 600)
         + np.random.default_rng(2).normal(0.0, 3.0, 600))

    def by_hand(w: int) -> np.ndarray:
        return np.asarray(
            f - uniform_filter1d(minimum_filter1d(f, w, mode="nearest"), w, mode="nearest"))

    for window_s, w in ((0.01, 3), (0.03, 3), (0.3, 30), (1.5, 150)):  # at least 3 frames
        ev = detect_contact_events(f, FPS, baseline_window_s=window_s)
        ref = detect_contact_events(by_hand(w), FPS)
        np.testing.assert_array_equal(ev.heel_strike_s, ref.heel_strike_s)
        np.testing.assert_array_equal(ev.toe_off_s, ref.toe_off_s)
        assert ev.info == ref.info
    # (the comparison can tell neighbouring windows apart)
    assert detect_contact_events(by_hand(4), FPS).info != ref.info
    assert detect_contact_events(by_hand(4), FPS).info != detect_contact_events(
        f, FPS, baseline_window_s=0.03).info
    assert detect_contact_events(f, FPS, baseline_window_s=1.5).heel_strike_s.size == len(HS)


def test_hysteresis_state_is_int8_and_gaps_are_filled() -> None:
    s = hysteresis_state(np.array([9.0, 10.0, 7.0]), 10.0, 8.0)
    assert s.dtype == np.int8
    np.testing.assert_array_equal(s, [-1, 1, 0])
    from tests.gaitdata.test_gait_events import HS, TO, stance_signal

    f = stance_signal(HS, TO, 600)
    gaps = f.copy()
    gaps[[0, 1, 70, 71, 72, 300, 599]] = np.nan  # on flat stretches: filled by their neighbours
    ev, ref = detect_contact_events(gaps, FPS), detect_contact_events(f, FPS)
    np.testing.assert_array_equal(ev.heel_strike_s, ref.heel_strike_s)
    np.testing.assert_array_equal(ev.toe_off_s, ref.toe_off_s)
    with pytest.raises(ConfigError, match="contact signal: the signal has no finite sample"):
        detect_contact_events(np.full(3, np.nan), FPS)
    with pytest.raises(ConfigError) as info:
        detect_contact_events(f, FPS, min_swing_s=-1.0)
    assert info.value.problems == ["min_stance_s / min_swing_s: expected durations >= 0 s"]
