"""The knee's cycle metrics: FSM phases from the knee curve and per-phase control-point errors.

Hooks (entry-point group ``gaitdata.hooks``) that :func:`gaitdata.gait.segment` loads for
``problem="knee-fsm"``:

- ``knee-fsm.fsm_phases`` — :func:`fsm_phases`: per-frame phase indices (STF=0 … SWE=3) from the
  knee angle and the events, for a log without the controller's state
  (papers/offline-policy-iteration-knee-prosthesis.txt, Sec. II: the FSM partitions a cycle into
  stance flexion, stance extension, swing flexion and swing extension; offline we use the extremes
  rather than the sign of a noisy velocity): stance = heel strike → toe off, STF up to the maximum
  knee flexion in the first half of stance, STE after it; swing = toe off → next heel strike, SWF up
  to the maximum knee flexion of the swing, SWE after. Frames outside complete cycles are -1.
- ``knee-fsm.cycle_metrics`` — :func:`cycle_metrics`: per phase P the control point
  ``P.peak_rad``, ``P.peak_t_frac`` and its errors against the target points ``P.peak_error_rad``
  (ΔP, rad) and ``P.duration_error`` (ΔD, fraction of the cycle), actual − target (Fig. 1c).
"""

from __future__ import annotations

import itertools

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gaitdata.errors import ConfigError
from gaitdata.gait.cycles import CycleWindow
from gaitdata.gait.fsm import UNKNOWN_PHASE
from gaitdata.gait.targets import NORMATIVE_TOE_OFF_FRAC
from replay.systems.knee_fsm.problem import PHASE_STATE, PHASES
from replay.systems.knee_fsm.targets import control_points, default_target_points

__all__ = ["cycle_metrics", "fsm_phases"]


def fsm_phases(
    knee_rad: ArrayLike,
    fps: float,
    heel_strike_s: ArrayLike,
    toe_off_s: ArrayLike,
) -> NDArray[np.int64]:
    """Per-frame FSM phase indices (n,) into PHASES from the knee angle (n,) in rad and the event
    times in s (see the module docstring).

    Frame ``k`` at ``k / fps`` belongs to the cycle [hs_j, hs_{j+1}); a cycle without a toe off
    between its heel strikes stays -1.
    """
    q = np.asarray(knee_rad, dtype=np.float64)
    if q.ndim != 1:
        raise ConfigError(f"knee angle: expected shape (n,), got {q.shape}")
    hs = np.sort(np.asarray(heel_strike_s, dtype=np.float64).ravel())
    to = np.sort(np.asarray(toe_off_s, dtype=np.float64).ravel())
    codes = np.full(q.size, UNKNOWN_PHASE, dtype=np.int64)
    frames = np.arange(q.size)
    t = frames / float(fps)
    for a_s, b_s in itertools.pairwise(hs):
        inside = to[(to > a_s) & (to < b_s)]
        if inside.size == 0:
            continue
        to_s = float(inside[0])
        st = np.flatnonzero((t >= a_s) & (t < to_s))
        sw = np.flatnonzero((t >= to_s) & (t < b_s))
        if st.size:
            half = st[: max(1, (st.size + 1) // 2)]
            finite = np.isfinite(q[half])
            pk = int(half[np.argmax(np.where(finite, q[half], -np.inf))])
            codes[st[st <= pk]] = PHASE_STATE["STF"]
            codes[st[st > pk]] = PHASE_STATE["STE"]
        if sw.size:
            finite = np.isfinite(q[sw])
            pk = int(sw[np.argmax(np.where(finite, q[sw], -np.inf))])
            codes[sw[sw <= pk]] = PHASE_STATE["SWF"]
            codes[sw[sw > pk]] = PHASE_STATE["SWE"]
    return codes


def _knee_phase(window: CycleWindow) -> NDArray[np.int64] | None:
    """The window's phase indices re-indexed to PHASES order; ``None`` when none of its phase names
    is a knee phase (then the control points come from the curve)."""
    if window.phase is None:
        return None
    remap = np.array(
        [PHASE_STATE.get(p, UNKNOWN_PHASE) for p in window.phases] + [UNKNOWN_PHASE],
        dtype=np.int64,
    )
    if not np.any(remap[:-1] >= 0):
        return None
    return remap[np.where(window.phase >= 0, window.phase, len(window.phases))]


def cycle_metrics(window: CycleWindow) -> dict[str, float]:
    """Per phase the control point and its errors against the target points (see the module
    docstring); ``window.target``: (4, 2) target points (default Winter's,
    :func:`replay.systems.knee_fsm.targets.target_points`). Nothing without a knee angle."""
    if window.knee_rad is None:
        return {}
    tgt = (
        default_target_points()
        if window.target is None
        else np.asarray(window.target, dtype=np.float64)
    )
    toe = window.stance_fraction if np.isfinite(window.stance_fraction) else NORMATIVE_TOE_OFF_FRAC
    pts = control_points(window.t_frac, window.knee_rad, toe, _knee_phase(window))
    err = pts - tgt
    row: dict[str, float] = {}
    for k, p in enumerate(PHASES):
        row[f"{p}.peak_rad"] = pts[k, 0]
        row[f"{p}.peak_t_frac"] = pts[k, 1]
        row[f"{p}.peak_error_rad"] = err[k, 0]
        row[f"{p}.duration_error"] = err[k, 1]
    return row
