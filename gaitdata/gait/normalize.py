"""Time normalisation of a signal to N points per gait cycle (therapist-taught-gmm-gmr-foot-drop:
cycles normalised by spline interpolation; default here 101 points, 0 … 100 % of the cycle)."""

from __future__ import annotations

import itertools

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gaitdata.errors import ConfigError

__all__ = ["normalize_cycle", "normalize_cycles"]


def normalize_cycle(
    t_s: ArrayLike,
    values: ArrayLike,
    start_s: float,
    end_s: float,
    n: int = 101,
    kind: str = "linear",
) -> NDArray[np.float64]:
    """``values`` (m,) or (m, k) sampled at ``t_s`` (m,), resampled at ``n`` points from
    ``start_s`` to ``end_s`` inclusive (0 … 100 % of the cycle); shape (n,) or (n, k).

    ``kind``: ``"linear"`` or ``"cubic"`` (a not-a-knot cubic spline). Samples slightly outside the
    cycle are used for interpolation; points outside the sampled range are NaN.
    """
    if kind not in ("linear", "cubic"):
        raise ConfigError(f"kind: expected 'linear' or 'cubic', got {kind!r}")
    if n < 2:
        raise ConfigError(f"n: expected at least 2 points per cycle, got {n!r}")
    t = np.asarray(t_s, dtype=np.float64).ravel()
    v = np.asarray(values, dtype=np.float64)
    squeeze = v.ndim == 1
    v2 = v.reshape(t.size, -1)
    tq = np.linspace(float(start_s), float(end_s), int(n))
    out = np.full((tq.size, v2.shape[1]), np.nan)
    if t.size < 2:
        return out[:, 0] if squeeze else out
    inside = (tq >= t[0] - 1e-12) & (tq <= t[-1] + 1e-12)
    if kind == "cubic" and t.size >= 4:
        from scipy.interpolate import CubicSpline

        out[inside] = CubicSpline(t, v2, axis=0)(tq[inside])
    else:
        for j in range(v2.shape[1]):
            out[inside, j] = np.interp(tq[inside], t, v2[:, j])
    return out[:, 0] if squeeze else out


def normalize_cycles(
    values: ArrayLike,
    fps: float,
    heel_strike_s: ArrayLike,
    n: int = 101,
    kind: str = "linear",
) -> NDArray[np.float64]:
    """Every complete cycle of ``values`` (frames,) or (frames, k) at ``fps``.

    Returns shape (cycles, n) or (cycles, n, k).

    Cycle j runs from heel strike j to heel strike j+1 (s from frame 0).
    """
    v = np.asarray(values, dtype=np.float64)
    t = np.arange(v.shape[0]) / float(fps)
    hs = np.sort(np.asarray(heel_strike_s, dtype=np.float64).ravel())
    out = []
    for a, b in itertools.pairwise(hs):
        sel = np.flatnonzero((t >= a - 1.0 / fps) & (t <= b + 1.0 / fps))
        out.append(normalize_cycle(t[sel], v[sel], a, b, n, kind))
    shape = (0, n) if v.ndim == 1 else (0, n, v.shape[1])
    return np.asarray(out) if out else np.zeros(shape)
