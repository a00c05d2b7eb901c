"""Per-episode and dataset statistics in the layout lerobot 0.4.4 writes.

Per episode and feature (``compute_stats.compute_episode_stats``): ``min``/``max`` in the feature's
dtype, ``mean``/``std`` (population std) and the quantiles ``q01 q10 q50 q90 q99`` as float64,
each a vector of the feature's width; ``count`` = ``[T]``. lerobot estimates quantiles from a
5000-bin histogram; we compute them exactly with ``np.quantile`` (linear interpolation) per
episode.

Dataset stats (``compute_stats.aggregate_feature_stats``), over episodes ``e`` with counts ``n_e``:
``mean = Σ n_e·mean_e / N``, ``var = Σ n_e·(std_e² + (mean_e − mean)²) / N`` (parallel variance),
``min``/``max`` element-wise, and each quantile the count-weighted mean of the episode quantiles.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.lerobot._format import QUANTILES, STATS_KEYS

__all__ = ["aggregate_stats", "episode_stats"]

Stats = dict[str, NDArray[Any]]


def episode_stats(values: NDArray[Any]) -> Stats:
    """Statistics of one feature over one episode; ``values`` (T,) or (T, k), T >= 1.

    Returns ``{stat: array (k,)}`` (``k = 1`` for a scalar feature) and ``count`` = ``[T]``.
    """
    arr = values.reshape(values.shape[0], -1)
    as_float = arr.astype(np.float64, copy=False)
    out: Stats = {
        "min": arr.min(axis=0),
        "max": arr.max(axis=0),
        "mean": as_float.mean(axis=0),
        "std": as_float.std(axis=0),
        "count": np.array([arr.shape[0]], dtype=np.int64),
    }
    qs = np.quantile(as_float, [q for _, q in QUANTILES], axis=0)  # (5, k)
    for i, (key, _) in enumerate(QUANTILES):
        out[key] = qs[i]
    return out


def aggregate_stats(per_episode: Sequence[Mapping[str, NDArray[Any]]]) -> Stats:
    """Dataset statistics of one feature from its per-episode statistics (lerobot's rule)."""
    counts = np.array([int(np.asarray(s["count"]).reshape(-1)[0]) for s in per_episode], np.int64)
    total = int(counts.sum())
    w = counts.astype(np.float64)[:, None]
    means = np.stack([np.asarray(s["mean"], np.float64) for s in per_episode])
    stds = np.stack([np.asarray(s["std"], np.float64) for s in per_episode])
    mean = (means * w).sum(axis=0) / total
    var = ((stds**2 + (means - mean) ** 2) * w).sum(axis=0) / total
    out: Stats = {
        "min": np.min(np.stack([np.asarray(s["min"]) for s in per_episode]), axis=0),
        "max": np.max(np.stack([np.asarray(s["max"]) for s in per_episode]), axis=0),
        "mean": mean,
        "std": np.sqrt(var),
        "count": np.array([total], dtype=np.int64),
    }
    for key, _ in QUANTILES:
        qv = np.stack([np.asarray(s[key], np.float64) for s in per_episode])
        out[key] = (qv * w).sum(axis=0) / total
    return {k: out[k] for k in STATS_KEYS}
