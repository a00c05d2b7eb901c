"""Plausibility of a cycle table: steps taken as strides, standing taken as a cycle.

- **Standing** (:func:`standing_cycles`): a "cycle" longer than :data:`MAX_STRIDE_S` or with more
  than :data:`MAX_STANCE_FRACTION` of it in stance is no walking stride (a standing period, a
  sensor that is not on the foot); :func:`gaitdata.gait.segment` leaves such cycles out and says so.
- **Steps** (:func:`steps_reason`): cycle boundaries from initial contacts that alternate left and
  right give cycles of one *step*, half a stride. Evidence, either of:

  1. the same-side joint curve alternates: over the normalised cycles c_k, the median RMS
     difference between consecutive cycles exceeds :data:`ALTERNATION_RATIO` × that between cycles
     two apart (a leg's swing falls in every other window only);
  2. the median cycle is shorter than :data:`MIN_STRIDE_S` (walking strides last about 0.9–1.3 s,
     steps half that).

Thresholds are physiological limits, not fitted to any test recording.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gaitdata.gait._orderstats import median, nanmedian

__all__ = [
    "ALTERNATION_RATIO",
    "MAX_STANCE_FRACTION",
    "MAX_STRIDE_S",
    "MIN_STRIDE_S",
    "alternation_ratio",
    "standing_cycles",
    "steps_reason",
]

MAX_STRIDE_S = 2.5
"""A cycle longer than this (s) is no walking stride (the slowest walking strides last ≈ 2 s)."""
MAX_STANCE_FRACTION = 0.9
"""More stance than this fraction of a cycle: standing, not walking (walking: ≈ 0.6; a force
plate the other foot also loads gives ≈ 0.85 on the gait-lab C3D trial: 0.85 is too low)."""
MIN_STRIDE_S = 0.75
"""A median cycle shorter than this (s) is a step, not a stride (walking strides ≥ ≈ 0.85 s)."""
ALTERNATION_RATIO = 2.0
"""Consecutive cycles this many times more different than cycles two apart: alternating steps."""


def standing_cycles(duration_s: ArrayLike, stance_fraction: ArrayLike) -> NDArray[np.bool_]:
    """Mask (c,) of cycles that look like standing (see the module docstring); NaN stance is no
    evidence."""
    d = np.asarray(duration_s, dtype=np.float64)
    st = np.asarray(stance_fraction, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        return np.asarray((d > MAX_STRIDE_S) | (np.isfinite(st) & (st > MAX_STANCE_FRACTION)))


def alternation_ratio(curves: ArrayLike) -> float:
    """Median RMS difference of consecutive normalised cycles over that of cycles two apart,
    ``curves`` (c, n); NaN with fewer than 4 cycles (or curves that never differ)."""
    c = np.asarray(curves, dtype=np.float64)
    if c.ndim != 2 or c.shape[0] < 4:
        return float("nan")
    with np.errstate(invalid="ignore"):
        d1 = np.sqrt(np.nanmean((c[1:] - c[:-1]) ** 2, axis=1))
        d2 = np.sqrt(np.nanmean((c[2:] - c[:-2]) ** 2, axis=1))
    m1, m2 = float(nanmedian(d1)), float(nanmedian(d2))
    if not (np.isfinite(m1) and np.isfinite(m2)) or m1 == 0:
        return float("nan")
    return m1 / m2 if m2 > 0 else float("inf")


def steps_reason(duration_s: ArrayLike, curves: ArrayLike | None = None,
                 curve_name: str = "the joint angle") -> str | None:
    """Why the cycles look like steps (alternating left / right contacts), or ``None``."""
    d = np.asarray(duration_s, dtype=np.float64)
    d = d[np.isfinite(d)]
    if curves is not None:
        r = alternation_ratio(curves)
        if np.isfinite(r) and r > ALTERNATION_RATIO:
            return (
                f"{curve_name} alternates between consecutive cycles ({r:.1f}× more different "
                "than cycles two apart): every other boundary is the other foot's contact"
            )
    if d.size and float(median(d)) < MIN_STRIDE_S:
        return (
            f"the median cycle lasts {float(median(d)):.3g} s, shorter than a walking stride "
            f"(≥ {MIN_STRIDE_S:g} s): about half a stride, i.e. a step"
        )
    return None
