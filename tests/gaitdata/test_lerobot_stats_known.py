"""Known answers for the LeRobot statistics (:mod:`gaitdata.lerobot._stats`), computed with numpy
from the frames themselves: per-episode stats of the frames, dataset stats of the concatenation
(mean, population std, min, max, count) and the count-weighted episode quantiles."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from gaitdata.lerobot._format import QUANTILES, STATS_KEYS
from gaitdata.lerobot._stats import aggregate_stats, episode_stats


def test_episode_stats_of_a_two_column_feature() -> None:
    frames = np.array([[1.0, -2.0], [3.0, 4.0], [5.0, 0.5], [7.0, 1.5]])
    st_ = episode_stats(frames)
    np.testing.assert_array_equal(st_["min"], [1.0, -2.0])
    np.testing.assert_array_equal(st_["max"], [7.0, 4.0])
    np.testing.assert_array_equal(st_["mean"], [4.0, 1.0])
    np.testing.assert_allclose(st_["std"], [np.sqrt(5.0), np.sqrt(4.625)], rtol=1e-15)
    np.testing.assert_array_equal(st_["count"], [4])
    assert st_["count"].dtype == np.int64
    # linear interpolation between order statistics: q50 of 1 3 5 7 is 4, q10 is 1 + 0.3 * 2
    np.testing.assert_allclose(st_["q50"], [4.0, 1.0])
    np.testing.assert_allclose(st_["q10"], [1.6, -2.0 + 0.3 * 2.5])
    assert [k for k, _ in QUANTILES] == ["q01", "q10", "q50", "q90", "q99"]


def test_episode_stats_of_integer_and_image_like_features() -> None:
    ints = np.array([3, -1, 10, 4], dtype=np.int32)
    st_ = episode_stats(ints)
    assert st_["min"].dtype == np.int32 and st_["max"].dtype == np.int32  # the feature's dtype
    np.testing.assert_array_equal(st_["min"], [-1])
    np.testing.assert_array_equal(st_["max"], [10])
    assert st_["mean"].dtype == np.float64
    np.testing.assert_array_equal(st_["mean"], [4.0])
    np.testing.assert_allclose(st_["std"], [np.std([3.0, -1.0, 10.0, 4.0])], rtol=1e-15)
    cube = np.arange(24, dtype=np.float32).reshape(3, 2, 4)  # (T, 2, 4): 8 values per frame
    st_ = episode_stats(cube)
    assert st_["mean"].shape == (8,)
    np.testing.assert_array_equal(st_["mean"], cube.reshape(3, 8).astype(np.float64).mean(0))
    np.testing.assert_array_equal(st_["count"], [3])


def test_aggregate_of_float32_stats_is_computed_in_float64() -> None:
    """Per-episode stats read back as float32 (a float32 parquet column) are aggregated in
    float64: std² is not rounded to float32 first."""
    std32 = np.array([0.1, 1e-3, 3.3], dtype=np.float32)
    mean32 = np.array([1.0, -2.0, 0.7], dtype=np.float32)
    ep_mean = [mean32, mean32 * np.float32(2)]  # float32 arrays
    ep_std = [std32, std32 * np.float32(2)]
    per = [{"count": np.array([n]), "mean": m, "std": s, "min": m, "max": m,
            **{k: m for k, _ in QUANTILES}}
           for n, m, s in zip([3, 5], ep_mean, ep_std, strict=True)]
    agg = aggregate_stats(per)
    means = np.stack(ep_mean).astype(np.float64)
    stds = np.stack(ep_std).astype(np.float64)
    w = np.array([[3.0], [5.0]])
    mean = (means * w).sum(0) / 8
    var = ((stds**2 + (means - mean) ** 2) * w).sum(0) / 8
    assert agg["std"].dtype == np.float64
    np.testing.assert_allclose(agg["mean"], mean, rtol=1e-15)
    np.testing.assert_allclose(agg["std"], np.sqrt(var), rtol=1e-13)


def test_aggregate_accepts_a_scalar_count() -> None:
    """``count`` as lerobot writes it is ``[T]``; a bare number (0-d) is read the same."""
    a = episode_stats(np.array([1.0, 2.0, 3.0]))
    b = episode_stats(np.array([10.0]))
    b["count"] = np.asarray(1)
    agg = aggregate_stats([a, b])
    np.testing.assert_array_equal(agg["count"], [4])
    np.testing.assert_allclose(agg["mean"], [4.0])
    assert list(agg) == list(STATS_KEYS)


@settings(max_examples=40, deadline=None)
@given(
    data=st.lists(st.floats(-1e3, 1e3, allow_nan=False), min_size=2, max_size=40),
    cuts=st.lists(st.integers(1, 39), max_size=4),
    width=st.integers(1, 3),
)
def test_aggregate_equals_the_stats_of_the_concatenated_frames(
    data: list[float], cuts: list[int], width: int
) -> None:
    frames = np.array(data)[:, None] * np.arange(1, width + 1)  # (T, width)
    edges = sorted({c for c in cuts if c < len(data)})
    episodes = np.split(frames, edges)
    per = [episode_stats(e) for e in episodes]
    agg = aggregate_stats(per)
    np.testing.assert_array_equal(agg["count"], [len(data)])
    np.testing.assert_array_equal(agg["min"], frames.min(0))
    np.testing.assert_array_equal(agg["max"], frames.max(0))
    scale = np.abs(frames).max() + 1.0
    np.testing.assert_allclose(agg["mean"], frames.mean(0), rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(agg["std"], frames.std(0), rtol=1e-9, atol=1e-6 * scale)
    n = np.array([len(e) for e in episodes], dtype=np.float64)
    for key, q in QUANTILES:
        want = sum(ni * np.quantile(e, q, axis=0) for ni, e in zip(n, episodes, strict=True))
        np.testing.assert_allclose(agg[key], want / n.sum(), rtol=1e-12, atol=1e-12 * scale)
