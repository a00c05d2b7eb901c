"""Gait events (heel strike, toe off) from contact signals, logged flags and kinematics.

All functions here are pure and work on numpy arrays sampled at a constant rate ``fps`` (Hz).
Event times are float seconds from the first sample (sample ``i`` is at ``i / fps``), with
sub-frame resolution from linear interpolation of the threshold crossing.

Contact rule (:func:`detect_contact_events`), for a vertical force / load cell / insole signal
``f`` (shape (n,)), after multiplying by ``sign`` so that loading is positive:

1. baseline ``b`` = 2nd percentile of ``f`` (the unloaded level), scale ``s`` = body weight in the
   signal's units when given, else the robust range ``q98 - b`` (with ``baseline_window_s``, a
   running minimum is subtracted first, so slow drift is followed);
2. a Schmitt trigger: contact starts when ``f >= b + threshold_frac·s`` (default 10 %) and ends
   when ``f <= b + hysteresis·threshold_frac·s`` (default 8 %); an absolute ``threshold``
   replaces the on level;
3. unloaded intervals shorter than ``min_swing_s`` are merged (double bumps, noise dips), then
   stances shorter than ``min_stance_s`` are dropped (spikes, a swinging foot brushing the plate);
   a stance cut by the end of the record is kept;
4. timing: the heel strike is where ``f`` last rises through ``m + onset_frac·s`` (default 5 %)
   before the on crossing, ``m`` the minimum over the ``onset_window_s`` before the stance (the
   local unloaded level, so drift and a plate that never fully unloads do not delay it); the toe
   off likewise where ``f`` first falls through ``m + onset_frac·s``, ``m`` the minimum over the
   window after the stance; crossings are interpolated linearly between samples;
5. a stance already in progress at the first sample has no heel strike, one still in progress at
   the last sample no toe off (partial cycles at the ends are not invented).

On the gaitalytics treadmill C3D trial (two plates, 100 Hz) this finds all 11 + 11 foot strikes of
the trial's own events, none extra, mean absolute timing error 0.6 and 1.2 frames.

Every level is relative to the signal's own baseline, so adding a constant offset changes no event,
and shifting the signal in time shifts every event by the same amount (the hypothesis tests check
both).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gaitdata.errors import ConfigError
from gaitdata.gait._orderstats import median, percentile

__all__ = [
    "EventMatch",
    "GaitEvents",
    "compare_events",
    "contact_sign",
    "detect_contact_events",
    "events_from_flags",
    "events_from_gyro",
    "events_from_knee",
    "events_from_times",
    "hysteresis_state",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class GaitEvents:
    """Event times of one leg in one episode, float seconds from the episode's first frame.

    ``heel_strike_s`` (n_hs,) and ``toe_off_s`` (n_to,) sorted ascending; ``source`` says how they
    were obtained (``"contact"``, ``"flags"``, ``"logged"``, ``"gyro"``, ``"knee"``).
    """

    heel_strike_s: FloatArray
    toe_off_s: FloatArray
    source: str = ""
    info: dict[str, float] = field(default_factory=dict)


def _as_signal(x: ArrayLike, what: str) -> FloatArray:
    a = np.asarray(x, dtype=np.float64)
    if a.ndim != 1:
        raise ConfigError(f"{what}: expected a 1-D signal of shape (n,), got shape {a.shape}")
    bad = ~np.isfinite(a)
    if bad.all():
        raise ConfigError(f"{what}: the signal has no finite sample; check the feature name")
    if bad.any():  # fill gaps by linear interpolation (ends: nearest finite value)
        idx = np.arange(a.size)
        a = a.copy()
        a[bad] = np.interp(idx[bad], idx[~bad], a[~bad])
    return a


def _check_fps(fps: float) -> float:
    if not np.isfinite(fps) or fps <= 0:
        raise ConfigError(f"fps: expected a positive sampling rate in Hz, got {fps!r}")
    return float(fps)


def hysteresis_state(x: FloatArray, on_level: float, off_level: float) -> NDArray[np.int8]:
    """Schmitt-trigger state of ``x`` (n,): 1 after ``x >= on_level``, 0 after ``x <= off_level``.

    Samples before the first decisive sample are -1 (unknown). Vectorised (no Python loop).
    """
    above = x >= on_level
    below = x <= off_level
    decisive = above | below
    idx = np.where(decisive, np.arange(x.size), -1)
    last = np.maximum.accumulate(idx)
    state = np.full(x.size, -1, dtype=np.int8)
    known = last >= 0
    state[known] = above[last[known]].astype(np.int8)
    return state


def _runs(mask: NDArray[np.bool_]) -> NDArray[np.int64]:
    """Runs of True in ``mask`` as an (k, 2) array of [start, end) sample indices."""
    m = np.concatenate(([False], mask, [False]))
    d = np.diff(m.astype(np.int8))
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1)
    return np.column_stack((starts, ends)).astype(np.int64)


def _rise_time(x: FloatArray, lo: int, hi: int, level: float) -> float:
    """Fractional sample index where ``x`` last rises through ``level`` in [lo, hi] (hi: above)."""
    seg = x[lo : hi + 1]
    below = np.flatnonzero(seg <= level)  # <=: a level met at the minimum (onset_frac=0)
    if below.size == 0:
        return float(lo)
    i = lo + int(below[-1])
    if i >= hi:
        return float(hi)
    x0, x1 = x[i], x[i + 1]
    return i + float((level - x0) / (x1 - x0)) if x1 != x0 else float(i)


def _fall_time(x: FloatArray, lo: int, hi: int, level: float) -> float:
    """Fractional sample index where ``x`` first falls through ``level`` in [lo, hi] (lo: above)."""
    seg = x[lo : hi + 1]
    below = np.flatnonzero(seg <= level)  # <=: a level met at the minimum (onset_frac=0)
    if below.size == 0:
        return float(hi)
    i = lo + int(below[0])
    if i <= lo:
        return float(lo)
    x0, x1 = x[i - 1], x[i]
    return (i - 1) + float((x0 - level) / (x0 - x1)) if x1 != x0 else float(i)


def _merge_and_filter(
    stances: NDArray[np.int64],
    fps: float,
    min_stance_s: float,
    min_swing_s: float,
    n: int | None = None,
) -> NDArray[np.int64]:
    """Merge stances separated by a swing shorter than ``min_swing_s``; drop short stances.

    A last stance reaching sample ``n`` (cut by the end of the record) is kept whatever its length.
    """
    if stances.shape[0] == 0:
        return stances
    merged: list[list[int]] = [list(map(int, stances[0]))]
    for a, b in stances[1:]:
        if (a - merged[-1][1]) / fps < min_swing_s:
            merged[-1][1] = int(b)
        else:
            merged.append([int(a), int(b)])
    out = np.asarray(merged, dtype=np.int64)
    keep = (out[:, 1] - out[:, 0]) / fps >= min_stance_s
    if n is not None and out[-1, 1] >= n:  # truncated by the end of the record: partial, keep
        keep[-1] = True
    return out[keep]


def contact_sign(force: ArrayLike) -> float:
    """+1 when loading makes the contact signal (n,) larger, -1 when smaller.

    Rule: the unloaded level (swing, ~40 % of walking) is the signal's densest narrow cluster,
    while the loaded stance values spread over the range (the M-shaped force). The sign is +1 when
    the mode of a 50-bin histogram between the 1st and 99th percentiles lies in the lower half of
    that range, else -1. Invariant to offset and scale.
    """
    f = _as_signal(force, "contact signal")
    lo, hi = float(percentile(f, 1.0)), float(percentile(f, 99.0))
    if not hi > lo:
        return 1.0
    counts, edges = np.histogram(f, bins=50, range=(lo, hi))
    k = int(np.argmax(counts))
    mode = 0.5 * (edges[k] + edges[k + 1])
    return 1.0 if mode < 0.5 * (lo + hi) else -1.0


def detect_contact_events(
    force: ArrayLike,
    fps: float,
    *,
    sign: float | str = 1.0,
    threshold: float | None = None,
    threshold_frac: float = 0.1,
    hysteresis: float = 0.8,
    body_weight: float | None = None,
    onset_frac: float | None = 0.05,
    onset_window_s: float = 0.1,
    baseline_window_s: float | None = None,
    min_stance_s: float = 0.2,
    min_swing_s: float = 0.02,
) -> GaitEvents:
    """Heel strikes and toe offs of one foot from a contact signal (see the module rule).

    Parameters
    ----------
    force : (n,) vertical force, load-cell or insole signal, any unit (N for a force plate).
    fps : sampling rate in Hz.
    sign : +1 when loading makes the signal larger, -1 when smaller (e.g. a plate's raw ``Fz``),
        ``"auto"`` to decide with :func:`contact_sign`.
    threshold : absolute on level in the signal's units (after ``sign``); overrides
        ``threshold_frac`` (then a constant offset does change events).
    threshold_frac : on level above baseline as a fraction of ``body_weight`` (when given) or of the
        robust range; default 10 %.
    hysteresis : off level as a fraction of the on level's height above baseline (0 < h <= 1).
    body_weight : body weight in the signal's units (N: ``mass_kg * 9.81``) or ``None``.
    onset_frac : timing level above the local swing minimum (the lowest value in the
        ``onset_window_s`` before the stance / after it), fraction of the scale; default 5 % (about
        the 20–30 N force-plate convention for an adult); ``None`` times events at the on/off
        crossings instead.
    baseline_window_s : follow a drifting baseline: subtract a running minimum over this window
        (s; longer than one stride, e.g. 1.5 s), smoothed by a running mean of the same length.
        ``None`` (default): one baseline for the whole signal (exact offset and shift invariance).
    min_stance_s, min_swing_s : shortest stance and unloaded interval in s (0.2 s and 0.02 s: on
        a split-belt treadmill the other foot may load this plate, so the "swing" seen by one
        plate can be only a few frames long; noise is handled by the hysteresis band).

    Returns :class:`GaitEvents` (times in s from sample 0; ``info`` holds the levels used).
    """
    fps = _check_fps(fps)
    problems = []
    if sign not in (1.0, -1.0, "auto"):
        problems.append(f"sign: expected +1, -1 or 'auto', got {sign!r}")
    if not 0.0 < threshold_frac < 1.0:
        problems.append(f"threshold_frac: expected a fraction in (0, 1), got {threshold_frac!r}")
    if not 0.0 < hysteresis <= 1.0:
        problems.append(f"hysteresis: expected a fraction in (0, 1], got {hysteresis!r}")
    if body_weight is not None and not (np.isfinite(body_weight) and body_weight > 0):
        problems.append(f"body_weight: expected a positive weight, got {body_weight!r}")
    if onset_frac is not None and not 0.0 <= onset_frac < 1.0:
        problems.append(f"onset_frac: expected a small non-negative fraction, got {onset_frac!r}")
    if baseline_window_s is not None and not baseline_window_s > 0:
        problems.append(f"baseline_window_s: expected a window in s > 0, got {baseline_window_s!r}")
    if min_stance_s < 0 or min_swing_s < 0:
        problems.append("min_stance_s / min_swing_s: expected durations >= 0 s")
    if problems:
        raise ConfigError(problems)
    f = _as_signal(force, "contact signal")
    f = (contact_sign(f) if sign == "auto" else float(sign)) * f
    if baseline_window_s is not None:
        from scipy.ndimage import minimum_filter1d, uniform_filter1d

        w = max(3, round(baseline_window_s * fps))
        f = f - uniform_filter1d(minimum_filter1d(f, w, mode="nearest"), w, mode="nearest")
    baseline = float(percentile(f, 2.0))
    scale = (
        float(body_weight) if body_weight is not None else float(percentile(f, 98.0)) - baseline
    )
    empty = GaitEvents(np.zeros(0), np.zeros(0), "contact", {"baseline": baseline, "scale": scale})
    if not scale > 0:
        return empty
    on = baseline + threshold_frac * scale if threshold is None else float(threshold)
    off = baseline + hysteresis * (on - baseline)
    state = hysteresis_state(f, on, off)
    stances = _merge_and_filter(_runs(state == 1), fps, min_stance_s, min_swing_s, f.size)
    info = {"baseline": baseline, "scale": scale, "on_level": on, "off_level": off}
    if stances.shape[0] == 0:
        return GaitEvents(np.zeros(0), np.zeros(0), "contact", info)
    n = f.size
    window = max(1, round(onset_window_s * fps))
    first_known = int(np.argmax(state >= 0)) if (state >= 0).any() else n
    hs: list[float] = []
    to: list[float] = []
    for k, (a, b) in enumerate(stances):
        a, b = int(a), int(b)
        prev_end = int(stances[k - 1][1]) if k > 0 else None
        next_start = int(stances[k + 1][0]) if k + 1 < stances.shape[0] else None
        # heel strike: only when a swing before it was observed
        if prev_end is not None or (a > first_known and state[a - 1] == 0):
            lo = prev_end if prev_end is not None else first_known
            if onset_frac is None:
                hs.append(_rise_time(f, max(a - 1, lo), a, on))
            else:
                lo = max(lo, a - window)
                m = float(f[lo:a].min()) if a > lo else float(f[a])
                hs.append(_rise_time(f, lo, a, min(m + onset_frac * scale, on)))
        # toe off: only when a swing after it was observed
        if next_start is not None or (b < n and (state[b:] == 0).any()):
            hi = next_start if next_start is not None else n - 1
            if onset_frac is None:
                to.append(_fall_time(f, b - 1, min(b, n - 1), off))
            else:
                hi = min(hi, b + window)
                m = float(f[b : hi + 1].min()) if hi >= b else float(f[b - 1])
                to.append(_fall_time(f, b - 1, hi, min(m + onset_frac * scale, off)))
    return GaitEvents(np.asarray(hs) / fps, np.asarray(to) / fps, "contact", info)


def events_from_flags(
    heel_strike: ArrayLike, fps: float, toe_off: ArrayLike | None = None
) -> GaitEvents:
    """Events at the rising edges (false→true; nonzero is true) of per-frame flags (n,).

    A flag already true at frame 0 is not an event (its edge was not observed). Times are
    ``frame / fps``: frame resolution only — prefer exact times (:func:`events_from_times`).
    """
    fps = _check_fps(fps)

    def edges(x: ArrayLike) -> FloatArray:
        b = np.asarray(x).astype(bool)
        if b.ndim != 1:
            raise ConfigError(f"event flags: expected shape (n,), got {b.shape}")
        return np.flatnonzero(b[1:] & ~b[:-1]).astype(np.float64) + 1.0

    hs = edges(heel_strike) / fps
    to = edges(toe_off) / fps if toe_off is not None else np.zeros(0)
    return GaitEvents(hs, to, "flags")


def events_from_times(
    heel_strike_s: Sequence[float] | ArrayLike, toe_off_s: Sequence[float] | ArrayLike | None = None
) -> GaitEvents:
    """Events from logged times in s from the episode start (sorted; NaNs dropped)."""

    def clean(x: Sequence[float] | ArrayLike | None) -> FloatArray:
        if x is None:
            return np.zeros(0)
        a = np.asarray(x, dtype=np.float64).ravel()
        return np.sort(a[np.isfinite(a)])

    return GaitEvents(clean(heel_strike_s), clean(toe_off_s), "logged")


def events_from_gyro(
    gyro: ArrayLike,
    fps: float,
    *,
    sign: float = 1.0,
    swing_frac: float = 0.3,
    min_swing_s: float = 0.15,
    min_stride_s: float = 0.5,
    pre_swing_s: float = 0.15,
) -> GaitEvents:
    """Kinematic fallback: events from a foot- or shank-mounted gyroscope's sagittal rate (n,).

    Rule (documented in the user guide; ``sign`` makes the swing rotation negative): the swing is a
    sustained excursion of ``sign·gyro`` below ``-swing_frac`` × its robust negative amplitude (1st
    percentile), lasting at least ``min_swing_s``;

    - toe off = the maximum of ``sign·gyro`` in the ``pre_swing_s`` before the swing starts (the
      push-off rotation peak that ends stance; gaitmap's stride borders sit there);
    - heel strike = the first rise of ``sign·gyro`` through its median (the stance level) after the
      swing's minimum (the end of the swing rotation), interpolated.

    Swings closer than ``min_stride_s`` to the previous one are merged. Unit-free (deg/s or rad/s).
    """
    fps = _check_fps(fps)
    g = sign * _as_signal(gyro, "gyroscope signal")
    level = float(median(g))
    amp = level - float(percentile(g, 1.0))
    if not amp > 0:
        return GaitEvents(np.zeros(0), np.zeros(0), "gyro")
    swing = _runs(g < level - swing_frac * amp)
    swing = swing[(swing[:, 1] - swing[:, 0]) / fps >= min_swing_s / 3.0]
    merged: list[list[int]] = []
    for a, b in swing:
        if merged and (a - merged[-1][0]) / fps < min_stride_s:
            merged[-1][1] = int(b)
        else:
            merged.append([int(a), int(b)])
    hs: list[float] = []
    to: list[float] = []
    pre = max(1, round(pre_swing_s * fps))
    n = g.size
    for a, b in merged:
        if (b - a) / fps < min_swing_s:
            continue
        if a - pre >= 0:
            lo = a - pre
            to.append(float(lo + int(np.argmax(g[lo : a + 1]))))
        i_min = a + int(np.argmin(g[a:b]))
        up = np.flatnonzero(g[i_min:] >= level)
        if up.size and i_min + int(up[0]) < n:
            j = i_min + int(up[0])
            x0, x1 = g[j - 1], g[j]
            hs.append((j - 1) + float((level - x0) / (x1 - x0)) if x1 != x0 else float(j))
    return GaitEvents(np.asarray(hs) / fps, np.asarray(to) / fps, "gyro")


def events_from_knee(
    knee_rad: ArrayLike,
    fps: float,
    *,
    swing_level: float = 0.5,
    min_swing_s: float = 0.15,
    min_stride_s: float = 0.5,
) -> GaitEvents:
    """Kinematic fallback: events from the knee flexion angle (n,), flexion positive.

    Rule: with ``lo`` / ``hi`` the 2nd / 98th percentiles, the swing is where the knee is flexed
    beyond ``lo + swing_level·(hi - lo)`` for at least ``min_swing_s``;

    - toe off = the upward crossing of that level (in able-bodied walking the knee passes midway
      between its stance minimum and swing peak at about 60 % of the stride, i.e. at toe off);
    - heel strike = the knee's minimum between the swing peak and the next swing (terminal swing
      extension; Winter's minimum sits at 98 % of the stride, about 2 % early).

    Approximate (±2–3 % of the stride); prefer a contact signal or logged events when available.
    """
    fps = _check_fps(fps)
    q = _as_signal(knee_rad, "knee angle")
    lo, hi = float(percentile(q, 2.0)), float(percentile(q, 98.0))
    if not hi > lo:
        return GaitEvents(np.zeros(0), np.zeros(0), "knee")
    level = lo + swing_level * (hi - lo)
    swing = _runs(q > level)
    merged: list[list[int]] = []
    for a, b in swing:
        if merged and (a - merged[-1][0]) / fps < min_stride_s:
            merged[-1][1] = int(b)
        else:
            merged.append([int(a), int(b)])
    merged = [s for s in merged if (s[1] - s[0]) / fps >= min_swing_s]
    hs: list[float] = []
    to: list[float] = []
    n = q.size
    for k, (a, b) in enumerate(merged):
        if a > 0:
            x0, x1 = q[a - 1], q[a]
            to.append((a - 1) + float((level - x0) / (x1 - x0)) if x1 != x0 else float(a))
        if k + 1 < len(merged):
            nxt = merged[k + 1][0]
            peak = a + int(np.argmax(q[a:b]))
            # the minimum in the first half between the swing peak and the next swing
            stop = peak + max(1, (nxt - peak) // 2)
            hs.append(float(peak + int(np.argmin(q[peak:stop]))))
        elif b < n:
            peak = a + int(np.argmax(q[a:b]))
            seg = q[peak:]
            i = int(np.argmin(seg))
            if peak + i < n - 1 and i > 0:  # a real minimum, not the last sample
                hs.append(float(peak + i))
    return GaitEvents(np.asarray(hs) / fps, np.asarray(to) / fps, "knee")


@dataclass(frozen=True)
class EventMatch:
    """Result of :func:`compare_events`.

    ``matched`` (k, 2) int index pairs (detected, reference); ``missed`` reference indices without a
    detected event within tolerance; ``extra`` detected indices without a reference;
    ``errors_s`` (k,) detected − reference time of each pair; ``mean_abs_error_s`` (NaN if k = 0).
    """

    matched: NDArray[np.int64]
    missed: NDArray[np.int64]
    extra: NDArray[np.int64]
    errors_s: FloatArray
    mean_abs_error_s: float

    @property
    def n_matched(self) -> int:
        return int(self.matched.shape[0])

    def as_dict(self) -> dict[str, float | int]:
        """Counts and errors as plain numbers (for JSON)."""
        return {
            "matched": self.n_matched,
            "missed": int(self.missed.size),
            "extra": int(self.extra.size),
            "mean_abs_error_s": self.mean_abs_error_s,
            "max_abs_error_s": float(np.max(np.abs(self.errors_s)))
            if self.errors_s.size
            else float("nan"),
        }


def compare_events(detected: ArrayLike, reference: ArrayLike, tolerance_s: float) -> EventMatch:
    """One-to-one matching of detected to reference event times (s), nearest pairs first.

    Pairs are formed greedily in order of increasing |Δt| among those with |Δt| <= ``tolerance_s``
    (each event used once); for events further apart than the tolerance this equals the optimal
    assignment. Returns an :class:`EventMatch` with the matched pairs, the missed reference events,
    the extra detected events and the mean absolute timing error in s.
    """
    if not tolerance_s > 0:
        raise ConfigError(f"tolerance_s: expected a positive time in s, got {tolerance_s!r}")
    d = np.asarray(detected, dtype=np.float64).ravel()
    r = np.asarray(reference, dtype=np.float64).ravel()
    pairs: list[tuple[int, int]] = []
    if d.size and r.size:
        diff = np.abs(d[:, None] - r[None, :])
        cand = np.argwhere(diff <= tolerance_s)
        order = np.argsort(diff[cand[:, 0], cand[:, 1]], kind="stable")
        used_d: set[int] = set()
        used_r: set[int] = set()
        for i, j in cand[order]:
            if int(i) not in used_d and int(j) not in used_r:
                used_d.add(int(i))
                used_r.add(int(j))
                pairs.append((int(i), int(j)))
    pairs.sort(key=lambda p: p[1])
    matched = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    errors = d[matched[:, 0]] - r[matched[:, 1]] if matched.size else np.zeros(0)
    missed = np.setdiff1d(np.arange(r.size), matched[:, 1]).astype(np.int64)
    extra = np.setdiff1d(np.arange(d.size), matched[:, 0]).astype(np.int64)
    mae = float(np.mean(np.abs(errors))) if errors.size else float("nan")
    return EventMatch(matched, missed, extra, errors, mae)
