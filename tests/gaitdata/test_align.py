"""gaitdata.align: known answers for resampling, ordering, gaps, spans, events; properties."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from gaitdata.align import align, flag_edges, frame_times, resample, sort_dedupe
from gaitdata.errors import MappingError
from gaitdata.mapping import Mapping
from gaitdata.recording import FieldRef, Recording, Series

S = 1_000_000_000
A = FieldRef("/a", "x")
B = FieldRef("/b", "y")


def ns(seconds: Any) -> NDArray[np.int64]:
    return np.round(np.asarray(seconds, dtype=np.float64) * S).astype(np.int64)


def mapping(dims: dict[str, dict[str, Any]], **top: Any) -> Mapping:
    return Mapping.from_dict({"fps": top.pop("fps", 100), "features": {"f": dims}, **top})


def rec(
    series: dict[FieldRef, Series], events: dict[str, NDArray[np.int64]] | None = None
) -> Recording:
    return Recording(path=Path("fake.rec"), format="fake", series=series, events=events or {})


def dim(ref: FieldRef, **kw: Any) -> dict[str, Any]:
    return {"topic": ref.topic, "field": ref.field, **kw}


def test_frame_times_exact_integer_grid() -> None:
    g = frame_times(5, 5 + S, 3)
    assert g.tolist() == [5, 5 + 333_333_333, 5 + 666_666_666, 5 + S]
    assert frame_times(0, S - 1, 100).size == 100  # 0 .. 0.99 s
    assert frame_times(0, S, 100).size == 101
    assert frame_times(10, 9, 100).size == 0


def test_linear_ramp_sampled_irregularly_is_exact_at_frame_times() -> None:
    rng = np.random.default_rng(0)
    t_s = np.sort(np.concatenate([[0.0, 2.0], rng.uniform(0, 2.0, 300)]))
    t = ns(t_s)
    values = 3.0 * (t / S) - 0.5  # exactly linear in the stored int-ns stamps
    m = mapping({"v": dim(A, dtype="float64")})
    out = align(rec({A: Series(t_log_ns=t, values=values)}), m)
    (ep,) = out.episodes
    grid = frame_times(0, 2 * S, 100)
    assert ep.start_ns == 0 and ep.n_frames == 201
    np.testing.assert_allclose(ep.data["f"][:, 0], 3.0 * grid / S - 0.5, rtol=0, atol=1e-12)
    assert out.dropped == [] and out.warnings == []


def test_hold_and_nearest_known_answers() -> None:
    t = ns([0.0, 0.1, 0.25])
    v = np.array([1, 2, 3], dtype=np.int64)
    m = mapping({"h": dim(A, dtype="int64"), "n": dim(A, dtype="int64", interp="nearest")}, fps=20)
    (ep,) = align(rec({A: Series(t_log_ns=t, values=v)}), m).episodes
    # frames at 0, .05, .10, .15, .20, .25 s
    assert ep.data["f"][:, 0].tolist() == [1, 1, 2, 2, 2, 3]
    # nearest: .05 is a tie between 0 and .1 -> the earlier; .15 -> .1; .20 -> .25
    assert ep.data["f"][:, 1].tolist() == [1, 1, 2, 2, 3, 3]
    assert ep.data["f"].dtype == np.int64


def test_resample_rejects_extrapolation() -> None:
    t = ns([0.0, 1.0])
    with pytest.raises(ValueError, match="no extrapolation"):
        resample(t, np.array([0.0, 1.0]), ns([0.5, 1.5]), "linear")


def test_duplicates_keep_the_last_logged_sample() -> None:
    t = np.array([0, 10, 10, 20, 20, 20], dtype=np.int64)
    v = np.array([0.0, 1.0, 2.0, 3.0, 4.0, 5.0])
    ts, vs, n_back, n_dup = sort_dedupe(t, v)
    assert ts.tolist() == [0, 10, 20] and vs.tolist() == [0.0, 2.0, 5.0]
    assert (n_back, n_dup) == (0, 3)
    m = mapping({"v": dim(A, dtype="float64", interp="hold")}, fps=100_000_000)
    out = align(rec({A: Series(t_log_ns=t, values=v)}), m)
    assert out.episodes[0].data["f"][:, 0].tolist() == [0.0, 2.0, 5.0]
    assert any("3 sample(s) with a repeated timestamp" in w for w in out.warnings)


def test_out_of_order_samples_are_sorted() -> None:
    t = ns(np.arange(0, 1.001, 0.01))
    v = t / S * 10.0
    perm = np.arange(t.size)
    perm[[10, 11]] = perm[[11, 10]]  # two messages delivered swapped
    perm[[50, 53]] = perm[[53, 50]]
    m = mapping({"v": dim(A, dtype="float64")})
    ref = align(rec({A: Series(t_log_ns=t, values=v)}), m).episodes[0].data["f"]
    out = align(rec({A: Series(t_log_ns=t[perm], values=v[perm])}), m)
    np.testing.assert_array_equal(out.episodes[0].data["f"], ref)
    assert any("out-of-order sample(s) sorted" in w for w in out.warnings)
    assert len(out.episodes) == 1


def test_common_span_trims_and_never_extrapolates() -> None:
    ta = ns(np.arange(0.0, 10.0001, 0.1))
    tb = ns(np.arange(1.005, 9.0, 0.1))
    m = mapping({"a": dim(A, dtype="float64"), "b": dim(B, dtype="float64")}, fps=10)
    out = align(
        rec({A: Series(t_log_ns=ta, values=ta / S), B: Series(t_log_ns=tb, values=-tb / S)}), m
    )
    (ep,) = out.episodes
    assert ep.start_ns == tb[0] and ep.end_ns == tb[-1]
    last_frame = ep.start_ns + (ep.n_frames - 1) * S // 10
    assert last_frame <= tb[-1]
    grid = frame_times(ep.start_ns, ep.end_ns, 10)
    np.testing.assert_allclose(ep.data["f"][:, 0], grid / S, atol=1e-12)
    np.testing.assert_allclose(ep.data["f"][:, 1], -grid / S, atol=1e-12)
    reasons = [d.reason for d in out.dropped]
    assert reasons == ["head trimmed: /b:y starts last", "tail trimmed: /b:y ends first"]
    assert out.dropped[0].start_ns == 0 and out.dropped[0].end_ns == tb[0]


def test_no_common_span_gives_no_episode() -> None:
    m = mapping({"a": dim(A), "b": dim(B)})
    out = align(
        rec(
            {
                A: Series(t_log_ns=ns([0, 1]), values=np.zeros(2)),
                B: Series(t_log_ns=ns([2, 3]), values=np.zeros(2)),
            }
        ),
        m,
    )
    assert out.episodes == []
    assert "no common time span" in out.dropped[0].reason


def test_gap_longer_than_episode_gap_splits() -> None:
    t = ns(np.concatenate([np.arange(0, 1.0001, 0.01), np.arange(2.0, 3.0001, 0.01)]))
    tb = ns(np.arange(0, 3.0001, 0.005))
    m = mapping({"a": dim(A, dtype="float64"), "b": dim(B, dtype="float64")}, episode_gap_s=0.5)
    out = align(
        rec({A: Series(t_log_ns=t, values=t / S), B: Series(t_log_ns=tb, values=tb / S)}), m
    )
    assert [(e.start_ns, e.end_ns) for e in out.episodes] == [(0, S), (2 * S, 3 * S)]
    assert [e.n_frames for e in out.episodes] == [101, 101]
    (gap,) = out.dropped
    assert (gap.start_ns, gap.end_ns) == (S, 2 * S)
    assert "gap of 1.000 s in /a:x" in gap.reason
    # without episode_gap_s the gap is bridged (one episode per file)
    one = align(
        rec({A: Series(t_log_ns=t, values=t / S), B: Series(t_log_ns=tb, values=tb / S)}),
        mapping({"a": dim(A, dtype="float64"), "b": dim(B, dtype="float64")}),
    )
    assert len(one.episodes) == 1 and one.episodes[0].n_frames == 301


def test_a_lone_sample_after_a_gap_is_a_one_frame_episode() -> None:
    m = mapping({"a": dim(A)}, episode_gap_s=0.1)
    out = align(rec({A: Series(t_log_ns=ns([0.0, 0.05, 0.1, 0.5]), values=np.zeros(4))}), m)
    assert [e.n_frames for e in out.episodes] == [11, 1]
    assert [d.reason for d in out.dropped] == ["gap of 0.400 s in /a:x (> episode_gap_s)"]


def test_held_state_does_not_end_the_span_and_has_no_gaps() -> None:
    t = ns(np.arange(0, 3.0001, 0.01))
    t_param = ns([0.0, 1.0])  # impedance published on change only, last change at 1 s
    m = mapping(
        {"a": dim(A, dtype="float64"), "k": dim(B, dtype="float64", interp="hold")},
        fps=10,
        episode_gap_s=0.5,
    )
    out = align(
        rec(
            {
                A: Series(t_log_ns=t, values=t / S),
                B: Series(t_log_ns=t_param, values=np.array([5.0, 7.0])),
            }
        ),
        m,
    )
    (ep,) = out.episodes
    assert (ep.start_ns, ep.end_ns, ep.n_frames) == (0, 3 * S, 31)
    assert ep.data["f"][:, 1].tolist() == [5.0] * 10 + [7.0] * 21
    assert out.dropped == []
    # it still needs a value at the first frame: the span starts at its first sample
    late = align(
        rec(
            {
                A: Series(t_log_ns=t, values=t / S),
                B: Series(t_log_ns=ns([0.5, 1.0]), values=np.array([5.0, 7.0])),
            }
        ),
        m,
    )
    assert late.episodes[0].start_ns == S // 2
    # the same field also mapped with linear interpolation is bound by its last sample again
    both = mapping(
        {
            "k": dim(B, dtype="float64", interp="hold"),
            "l": dim(B, dtype="float64"),
            "a": dim(A, dtype="float64"),
        },
        fps=10,
    )
    out2 = align(
        rec(
            {
                A: Series(t_log_ns=t, values=t / S),
                B: Series(t_log_ns=t_param, values=np.array([5.0, 7.0])),
            }
        ),
        both,
    )
    assert out2.episodes[0].end_ns == S


def test_backwards_clock_jump_splits_and_is_reported() -> None:
    # header stamps reset to 0 after 1 s (a controller restart); log time keeps running
    log = ns(np.arange(0, 2.0001, 0.01)) + 100 * S
    hdr = np.concatenate([ns(np.arange(0, 1.0001, 0.01)), ns(np.arange(0, 0.99001, 0.01))])
    log_b = log + 2_000_000  # the other topic logs 2 ms later
    m = mapping({"a": dim(A, dtype="float64"), "b": dim(B, dtype="float64")})
    out = align(
        rec(
            {
                A: Series(t_log_ns=log, t_header_ns=hdr, values=np.arange(log.size, dtype=float)),
                B: Series(
                    t_log_ns=log_b, t_header_ns=hdr, values=-np.arange(log.size, dtype=float)
                ),
            }
        ),
        m,
    )
    assert len(out.episodes) == 2
    assert [e.epoch for e in out.episodes] == [0, 1]
    assert out.episodes[0].data["f"][0].tolist() == [0.0, 0.0]
    assert out.episodes[1].data["f"][0].tolist() == [101.0, -101.0]
    assert out.episodes[1].n_frames == 100
    assert any("1 backwards clock jump" in w for w in out.warnings)


def test_log_clock_jump_in_a_controller_file_splits() -> None:
    t = np.concatenate([ns(np.arange(0, 1.0001, 0.01)), ns(np.arange(0, 0.5001, 0.01))])
    v = np.arange(t.size, dtype=float)
    out = align(rec({A: Series(t_log_ns=t, values=v)}), mapping({"a": dim(A)}, clock="log"))
    assert [e.n_frames for e in out.episodes] == [101, 51]


def test_scale_offset_after_interpolation_and_dtypes() -> None:
    t = ns([0.0, 1.0])
    m = mapping({"a": dim(A, scale=-2.0, offset=1.0)}, fps=4)
    (ep,) = align(rec({A: Series(t_log_ns=t, values=np.array([0.0, 1.0]))}), m).episodes
    assert ep.data["f"].dtype == np.float32
    np.testing.assert_allclose(ep.data["f"][:, 0], [1.0, 0.5, 0.0, -0.5, -1.0])


def test_int64_needs_whole_numbers_and_bool_is_nonzero() -> None:
    t = ns([0.0, 1.0, 2.0])
    bad = mapping({"s": dim(A, dtype="int64")}, fps=1)
    with pytest.raises(MappingError, match=r"fake.rec: /a:x .*not whole numbers"):
        align(rec({A: Series(t_log_ns=t, values=np.array([1.0, 1.5, 2.0]))}), bad)
    ok = align(rec({A: Series(t_log_ns=t, values=np.array([1.0, 3.0, 2.0]))}), bad)
    assert ok.episodes[0].data["f"][:, 0].tolist() == [1, 3, 2]
    flags = mapping({"c": dim(A, dtype="bool")}, fps=1)
    got = align(rec({A: Series(t_log_ns=t, values=np.array([0.0, 2.0, 0.0]))}), flags)
    assert got.episodes[0].data["f"][:, 0].tolist() == [False, True, False]


def test_nan_samples_are_missing_samples() -> None:
    t = ns([0.0, 0.5, 1.0])
    m = mapping({"a": dim(A, dtype="float64")}, fps=4)
    out = align(rec({A: Series(t_log_ns=t, values=np.array([0.0, np.nan, 1.0]))}), m)
    np.testing.assert_allclose(out.episodes[0].data["f"][:, 0], [0, 0.25, 0.5, 0.75, 1.0])
    assert any("1 NaN/inf sample(s) ignored" in w for w in out.warnings)


def test_missing_series_is_a_mapping_error() -> None:
    with pytest.raises(MappingError, match="no series for /b:y"):
        align(
            rec({A: Series(t_log_ns=ns([0, 1]), values=np.zeros(2))}),
            mapping({"a": dim(A), "b": dim(B)}),
        )


def test_events_flags_at_nearest_frame_and_exact_times() -> None:
    t = ns(np.arange(0, 1.0001, 0.01))
    ev = ns([0.123, 0.5, 1.5])  # the last one lies outside the recording
    m = Mapping.from_dict(
        {
            "fps": 10,
            "features": {"f": {"a": dim(A)}},
            "events": {"hs": {"topic": "/a", "field": "hs", "kind": "flag"}},
        }
    )
    out = align(rec({A: Series(t_log_ns=t, values=np.zeros(t.size))}, {"hs": ev}), m)
    (ep,) = out.episodes
    flags = ep.data["events.hs"]
    assert flags.dtype == np.bool_ and flags.shape == (11,)
    assert np.flatnonzero(flags).tolist() == [1, 5]
    assert ep.events_s["hs"] == pytest.approx([0.123, 0.5], abs=1e-12)
    assert out.events_outside == {"hs": 1}


def test_flag_edges() -> None:
    t = np.array([0, 1, 2, 3, 4, 5, 6], dtype=np.int64)
    assert flag_edges(t, np.array([1, 1, 0, 1, 0, 0, 1])).tolist() == [0, 3, 6]
    assert flag_edges(t, np.array([0, np.nan, 2.0, 0, 0, 1.0, 1.0])).tolist() == [2, 5]
    assert flag_edges(t[::-1], np.array([0, 0, 0, 1, 0, 0, 0])).tolist() == [3]


@settings(max_examples=60, deadline=None)
@given(
    slope=st.floats(-1e3, 1e3, allow_nan=False),
    icept=st.floats(-1e3, 1e3, allow_nan=False),
    fps=st.integers(1, 1000),
    n=st.integers(2, 200),
    seed=st.integers(0, 2**32 - 1),
)
def test_property_linear_functions_resample_exactly(
    slope: float, icept: float, fps: int, n: int, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    t = np.unique(rng.integers(0, 3 * S, n)).astype(np.int64)
    if t.size < 2:
        return
    f = slope * ((t - t[0]) / S) + icept
    grid = frame_times(int(t[0]), int(t[-1]), fps)
    got = resample(t, f, grid, "linear")
    want = slope * ((grid - t[0]) / S) + icept
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * (abs(slope) + abs(icept) + 1))


@settings(max_examples=40, deadline=None)
@given(
    shift=st.integers(-(10**15), 10**15),
    interp=st.sampled_from(["linear", "hold", "nearest"]),
    seed=st.integers(0, 2**32 - 1),
)
def test_property_time_shift_invariance(shift: int, interp: str, seed: int) -> None:
    rng = np.random.default_rng(seed)
    ta = np.unique(rng.integers(0, 2 * S, 80)).astype(np.int64)
    tb = np.unique(rng.integers(0, 2 * S, 50)).astype(np.int64)
    va, vb = rng.normal(size=ta.size), rng.normal(size=tb.size)
    m = mapping(
        {"a": dim(A, dtype="float64", interp=interp), "b": dim(B, dtype="float64")},
        fps=50,
        episode_gap_s=0.3,
    )
    base = align(rec({A: Series(t_log_ns=ta, values=va), B: Series(t_log_ns=tb, values=vb)}), m)
    moved = align(
        rec({A: Series(t_log_ns=ta + shift, values=va), B: Series(t_log_ns=tb + shift, values=vb)}),
        m,
    )
    assert len(base.episodes) == len(moved.episodes)
    for e0, e1 in zip(base.episodes, moved.episodes, strict=True):
        assert e1.start_ns - e0.start_ns == shift
        np.testing.assert_array_equal(e0.data["f"], e1.data["f"])
    assert [d.reason for d in base.dropped] == [d.reason for d in moved.dropped]


def test_unset_header_stamps_fall_back_to_log_time() -> None:
    log = ns(np.arange(0, 1.0001, 0.01))
    m = mapping({"a": dim(A, dtype="float64")}, fps=10)
    s = Series(t_log_ns=log, t_header_ns=np.zeros(log.size, dtype=np.int64), values=log / S)
    out = align(rec({A: s}), m)
    assert out.episodes[0].n_frames == 11
    np.testing.assert_allclose(out.episodes[0].data["f"][:, 0], np.arange(11) / 10, atol=1e-12)
    assert any("every header stamp is zero" in w for w in out.warnings)


def test_no_common_span_on_mixed_clocks_hints_at_clock_log() -> None:
    log = ns(np.arange(0, 1.0001, 0.01)) + 1000 * S  # wall-clock log time
    sim = ns(np.arange(0, 1.0001, 0.01))  # sim-time header stamps
    m = mapping({"a": dim(A), "b": dim(B)})
    out = align(
        rec(
            {
                A: Series(t_log_ns=log, t_header_ns=sim, values=np.zeros(log.size)),
                B: Series(t_log_ns=log, values=np.zeros(log.size)),
            }
        ),
        m,
    )
    assert out.episodes == []
    assert 'use clock = "log"' in out.dropped[0].reason
    fixed = align(
        rec(
            {
                A: Series(t_log_ns=log, t_header_ns=sim, values=np.zeros(log.size)),
                B: Series(t_log_ns=log, values=np.zeros(log.size)),
            }
        ),
        mapping({"a": dim(A), "b": dim(B)}, clock="log"),
    )
    assert fixed.episodes[0].n_frames == 101
