"""The knee's control points and target points (papers/offline-policy-iteration-knee-prosthesis.txt,
Fig. 1c, eq. 3): per FSM phase the extreme of the knee angle, and its distance to the target point.

Per phase the peak error ΔP (rad) and duration error ΔD (fraction of the cycle) are the vertical and
horizontal distances between the control point and the target point; here always *actual − target*.
The target points "resemble the corresponding points in normative knee kinematics measured in
able-bodied individuals": :func:`target_points` computes them on Winter's curve
(:func:`gaitdata.gait.targets.normative_knee_curve`).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gaitdata.gait.targets import NORMATIVE_TOE_OFF_FRAC, normative_knee_curve

__all__ = [
    "control_point_errors",
    "control_points",
    "default_target_points",
    "target_points",
    "target_points_from_cycle",
]

FloatArray = NDArray[np.float64]


def control_points(
    t_frac: NDArray[np.float64],
    knee_rad: NDArray[np.float64],
    toe_off_frac: float,
    phase: NDArray[np.int64] | None = None,
) -> NDArray[np.float64]:
    """The four control points of one gait cycle (paper Fig. 1c), shape (4, 2).

    Rows in :data:`~replay.systems.knee_fsm.problem.PHASES` order; columns ``(knee angle in rad,
    time as a fraction of the cycle)``.
    With ``phase`` (n,) — the FSM state of each sample, ``PHASE_STATE`` codes — each control
    point is the extreme inside its phase: maximum for STF and SWF, minimum for STE and SWE. Without
    it (a normative curve, a log without FSM state) the phases are found from the curve:

    - STF: maximum knee flexion in the first half of stance (``t < toe_off_frac / 2``);
    - STE: minimum knee angle between that peak and toe off;
    - SWF: maximum knee flexion in swing (``t >= toe_off_frac``);
    - SWE: minimum knee angle between the swing peak and the next heel strike.

    ``t_frac`` (n,) increasing in [0, 1); ``knee_rad`` (n,); extremes are taken on the samples as
    given (resample finely first for sub-sample resolution). A phase without samples gives NaN.
    """
    t = np.asarray(t_frac, dtype=np.float64)
    q = np.asarray(knee_rad, dtype=np.float64)
    out = np.full((4, 2), np.nan)

    def pick(mask: NDArray[np.bool_], fn: str) -> int | None:
        idx = np.flatnonzero(mask)
        if idx.size == 0:
            return None
        sub = q[idx]
        return int(idx[np.argmax(sub) if fn == "max" else np.argmin(sub)])

    if phase is not None:
        ph = np.asarray(phase)
        for k, fn in enumerate(("max", "min", "max", "min")):
            i = pick(ph == k, fn)
            if i is not None:
                out[k] = q[i], t[i]
        return out

    i_stf = pick(t < 0.5 * toe_off_frac, "max")
    if i_stf is not None:
        out[0] = q[i_stf], t[i_stf]
        i_ste = pick((t >= t[i_stf]) & (t < toe_off_frac), "min")
        if i_ste is not None:
            out[1] = q[i_ste], t[i_ste]
    i_swf = pick(t >= toe_off_frac, "max")
    if i_swf is not None:
        out[2] = q[i_swf], t[i_swf]
        i_swe = pick(t >= t[i_swf], "min")
        if i_swe is not None:
            out[3] = q[i_swe], t[i_swe]
    return out


def target_points(cadence: str = "natural", n: int = 1001) -> NDArray[np.float64]:
    """Normative target points, shape (4, 2): per phase (knee angle in rad, time fraction).

    Computed by :func:`control_points` on Winter's curve resampled to ``n`` points with a periodic
    cubic spline; for natural cadence about (21.7°, 14 %), (7.7°, 40 %), (64.9°, 72 %),
    (0.5°, 98 %).
    """
    from scipy.interpolate import CubicSpline

    t, q, _ = normative_knee_curve(cadence)
    q = q.copy()
    q[-1] = q[0]  # close the cycle for the periodic spline (100 % is the next heel strike)
    spline = CubicSpline(t, q, bc_type="periodic")
    tf = np.linspace(0.0, 1.0, n, endpoint=False)
    return control_points(tf, spline(tf), NORMATIVE_TOE_OFF_FRAC)


@lru_cache(maxsize=1)
def _default_target() -> FloatArray:
    out = target_points()
    out.setflags(write=False)
    return out


def default_target_points() -> FloatArray:
    """:func:`target_points` of natural cadence, computed once (a read-only (4, 2) array)."""
    return _default_target()


def target_points_from_cycle(
    t_frac: ArrayLike,
    values: ArrayLike,
    toe_off_frac: float = NORMATIVE_TOE_OFF_FRAC,
    n: int = 1001,
) -> FloatArray:
    """Target points (4, 2) — per phase (angle rad, time fraction) — of a normalised cycle.

    The cycle is resampled to ``n`` points (linear interpolation, periodic) and passed to
    :func:`control_points` (the same rule as :func:`target_points`).
    """
    t = np.asarray(t_frac, dtype=np.float64)
    q = np.asarray(values, dtype=np.float64)
    tf = np.linspace(0.0, 1.0, n, endpoint=False)
    return control_points(tf, np.interp(tf, t, q, period=1.0), toe_off_frac)


def control_point_errors(points: ArrayLike, target: ArrayLike) -> FloatArray:
    """(4, 2) errors per phase: column 0 ΔP = angle − target angle (rad), column 1 ΔD = time −
    target time (fraction of the cycle). Inputs (4, 2) as from :func:`control_points`.
    """
    return np.asarray(points, dtype=np.float64) - np.asarray(target, dtype=np.float64)
