"""Spatiotemporal parameters per gait cycle and per side, and symmetry indices.

For a cycle of side X from its heel strike ``a`` to the next ``b`` (times in s), with X's toe off
``t`` in between and, where the other side's events exist, its heel strike ``c`` and toe off ``o``
inside the cycle (Perry & Burnfield's stride / step definitions):

- ``stride_time_s`` = b − a; ``cadence_steps_per_min`` = 2 · 60 / stride time (two steps a
  stride);
- ``swing_fraction`` = 1 − ``stance_fraction`` (stance = (t − a) / stride);
- ``step_time_s`` = b − c, X's step (the other foot's heel strike to X's);
  ``opposite_foot_contact`` = (c − a) / stride (≈ 0.5 in symmetric walking);
- ``double_support_fraction`` = ((o − a) + (t − c)) / stride: initial double support (X's heel
  strike to the other toe off) plus terminal double support (the other heel strike to X's toe off);
- with a treadmill belt speed v (m/s): ``stride_length_m`` = v · stride time, ``step_length_m`` =
  v · step time, ``speed_m_s`` = v; with a heel (or foot) marker position along the walking
  direction p_X(t) in m, overground: stride length = |p_X(b) − p_X(a)|, step length =
  |p_X(b) − p_other(b)|, speed = stride length / stride time.

Symmetry index (Robinson et al. 1987): SI = 100 · (L − R) / ((L + R) / 2) %, 0 for perfect symmetry.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    import pandas as pd

__all__ = [
    "SPATIOTEMPORAL_COLUMNS",
    "SYMMETRY_COLUMNS",
    "add_spatiotemporal",
    "side_summary",
    "symmetry_index",
]

SPATIOTEMPORAL_COLUMNS = (
    "stride_time_s",
    "cadence_steps_per_min",
    "stance_fraction",
    "swing_fraction",
    "step_time_s",
    "opposite_foot_contact",
    "double_support_fraction",
    "stride_length_m",
    "step_length_m",
    "speed_m_s",
)
"""Per-cycle columns :func:`add_spatiotemporal` fills (NaN where the events do not allow one)."""
SYMMETRY_COLUMNS = ("stride_time_s", "step_time_s", "stance_fraction", "swing_fraction",
                    "double_support_fraction", "step_length_m")
"""The per-side means whose symmetry index :func:`side_summary` reports."""


def _first_in(x: NDArray[np.float64], a: float, b: float) -> float:
    inside = x[(x > a) & (x < b)]
    return float(inside[0]) if inside.size else float("nan")


def add_spatiotemporal(
    cycles: pd.DataFrame,
    other_heel_strike_s: ArrayLike | None = None,
    other_toe_off_s: ArrayLike | None = None,
    *,
    speed_m_s: float | None = None,
    position_m: NDArray[np.float64] | None = None,
    other_position_m: NDArray[np.float64] | None = None,
    fps: float | None = None,
) -> pd.DataFrame:
    """``cycles`` (one episode, one side: columns ``heel_strike_s``, ``end_s``, ``toe_off_s``)
    with the :data:`SPATIOTEMPORAL_COLUMNS` added (see the module docstring).

    ``other_*``: the other side's event times (s), ``None`` when unknown; ``speed_m_s`` a treadmill
    belt speed; ``position_m`` / ``other_position_m`` (n_frames,) heel positions along the walking
    direction (m) sampled at ``fps``.
    """
    out = cycles.copy()
    if not len(out):
        import pandas as pd

        for col in SPATIOTEMPORAL_COLUMNS:
            out[col] = pd.Series(dtype=float)
        return out
    a = out["heel_strike_s"].to_numpy(dtype=np.float64)
    b = out["end_s"].to_numpy(dtype=np.float64)
    t = out["toe_off_s"].to_numpy(dtype=np.float64)
    stride = b - a
    ohs = np.sort(np.asarray(other_heel_strike_s if other_heel_strike_s is not None else [],
                             dtype=np.float64).ravel())
    oto = np.sort(np.asarray(other_toe_off_s if other_toe_off_s is not None else [],
                             dtype=np.float64).ravel())
    c = np.array([_first_in(ohs, x, y) for x, y in zip(a, b, strict=True)])
    o = np.array([_first_in(oto, x, y) for x, y in zip(a, b, strict=True)])
    with np.errstate(invalid="ignore"):
        init_ds = np.where((o > a) & (o < t), o - a, np.nan)
        term_ds = np.where((c < t), t - c, np.nan)
        out["stride_time_s"] = stride
        out["cadence_steps_per_min"] = 120.0 / stride
        out["stance_fraction"] = (t - a) / stride
        out["swing_fraction"] = 1.0 - (t - a) / stride
        out["step_time_s"] = b - c
        out["opposite_foot_contact"] = (c - a) / stride
        out["double_support_fraction"] = (init_ds + term_ds) / stride
    nan = np.full(len(out), np.nan)
    stride_len, step_len, speed = nan.copy(), nan.copy(), nan.copy()
    if speed_m_s is not None and np.isfinite(speed_m_s):
        speed[:] = float(speed_m_s)
        stride_len = speed_m_s * stride
        step_len = speed_m_s * (b - c)
    elif position_m is not None and fps is not None:
        p = np.asarray(position_m, dtype=np.float64).ravel()
        tt = np.arange(p.size) / float(fps)
        pa, pb = np.interp(a, tt, p), np.interp(b, tt, p)
        stride_len = np.abs(pb - pa)
        speed = stride_len / stride
        if other_position_m is not None:
            q = np.asarray(other_position_m, dtype=np.float64).ravel()
            step_len = np.abs(pb - np.interp(b, np.arange(q.size) / float(fps), q))
    out["stride_length_m"] = stride_len
    out["step_length_m"] = step_len
    out["speed_m_s"] = speed
    return out


def symmetry_index(left: float, right: float) -> float:
    """SI = 100 · (L − R) / ((L + R) / 2) in %; NaN when either is not finite or L + R = 0."""
    if not (np.isfinite(left) and np.isfinite(right)) or left + right == 0:
        return float("nan")
    return float(100.0 * (left - right) / (0.5 * (left + right)))


def _stats(v: NDArray[np.float64]) -> dict[str, Any]:
    f = v[np.isfinite(v)]
    if not f.size:
        return {"n": 0, "mean": None, "sd": None}
    return {"n": int(f.size), "mean": float(f.mean()),
            "sd": float(f.std(ddof=1)) if f.size > 1 else None}


def side_summary(
    cycles: pd.DataFrame, columns: Sequence[str] = SPATIOTEMPORAL_COLUMNS
) -> dict[str, Any]:
    """Per side (``"left"`` / ``"right"`` / ``"none"``) ``{column: {"n", "mean", "sd"}}`` over the
    cycles, and ``"symmetry_index_pct"`` ``{column: SI}`` (:func:`symmetry_index` of the left and
    right means) when both sides have cycles. ``cycles`` needs a ``side`` column."""
    out: dict[str, Any] = {"sides": {}, "symmetry_index_pct": {}}
    if not len(cycles) or "side" not in cycles.columns:
        return out
    sides = cycles["side"].fillna("none").astype(str)
    means: dict[str, Mapping[str, Any]] = {}
    for side in sorted(set(sides)):
        rows = cycles[sides == side]
        summ: dict[str, Any] = {
            col: _stats(rows[col].to_numpy(dtype=np.float64))
            for col in columns
            if col in rows.columns
        }
        summ["n_cycles"] = len(rows)
        out["sides"][side] = summ
        means[side] = summ
    if "left" in means and "right" in means:
        for col in SYMMETRY_COLUMNS:
            lm = means["left"].get(col, {}).get("mean")
            rm = means["right"].get(col, {}).get("mean")
            if lm is not None and rm is not None:
                si = symmetry_index(float(lm), float(rm))
                if np.isfinite(si):
                    out["symmetry_index_pct"][col] = si
    return out
