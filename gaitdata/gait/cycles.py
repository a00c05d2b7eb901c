"""The cycle table: one row per complete gait cycle (heel strike → next heel strike) per episode.

Columns (times in s from the episode's first frame, frames are episode-local indices):

    episode, cycle, start_frame, end_frame (exclusive), start_s, end_s, heel_strike_s, toe_off_s,
    duration_s, stance_fraction,
    per phase P in PHASES: P.peak_rad, P.peak_t_frac, P.peak_error_rad (ΔP), P.duration_error (ΔD),
    action.<name> for each action dimension (the value in force), action_changed (bool).

ΔP / ΔD are actual − target (papers/offline-policy-iteration-knee-prosthesis.txt, Fig. 1c).
The action in force is its value 2 frames after the cycle's first frame; it *changed inside* the
cycle when it differs between two frames j−1, j with start+2 < j < end−2 (a change within ±2 frames
of a cycle boundary belongs to the boundary).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike

from gaitdata.knee import NORMATIVE_TOE_OFF_FRAC, PHASES, control_points, target_points

__all__ = ["BOUNDARY_FRAMES", "cycle_table"]

BOUNDARY_FRAMES = 2
"""A change of the action within this many frames of a cycle start counts as at the boundary."""


def cycle_table(
    fps: float,
    n_frames: int,
    heel_strike_s: ArrayLike,
    toe_off_s: ArrayLike | None = None,
    *,
    knee_rad: ArrayLike | None = None,
    fsm: ArrayLike | None = None,
    action: ArrayLike | None = None,
    action_names: Sequence[str] = (),
    target: ArrayLike | None = None,
    episode: int = 0,
) -> pd.DataFrame:
    """Cycle table of one episode from arrays (see the module docstring for the columns).

    ``heel_strike_s`` / ``toe_off_s`` event times in s; ``knee_rad`` (n_frames,) knee flexion, rad;
    ``fsm`` (n_frames,) FSM codes (STF=0 … SWE=3, -1 unknown) or ``None`` (phases from the curve);
    ``action`` (n_frames, k) with ``action_names`` (k,); ``target`` (4, 2) target points, default
    :func:`gaitdata.knee.target_points`.
    """
    hs = np.sort(np.asarray(heel_strike_s, dtype=np.float64).ravel())
    to = np.sort(np.asarray(toe_off_s if toe_off_s is not None else [], dtype=np.float64).ravel())
    q = None if knee_rad is None else np.asarray(knee_rad, dtype=np.float64)
    ph = None if fsm is None else np.asarray(fsm, dtype=np.int64)
    act = None if action is None else np.asarray(action, dtype=np.float64).reshape(n_frames, -1)
    tgt = target_points() if target is None else np.asarray(target, dtype=np.float64)
    rows: list[dict[str, Any]] = []
    for c, (a_s, b_s) in enumerate(itertools.pairwise(hs)):
        start = int(np.ceil(a_s * fps - 1e-9))
        end = min(int(np.ceil(b_s * fps - 1e-9)), n_frames)
        if end <= start:
            continue
        dur = b_s - a_s
        inside = to[(to > a_s) & (to < b_s)]
        to_s = float(inside[0]) if inside.size else float("nan")
        row: dict[str, Any] = {
            "episode": int(episode),
            "cycle": c,
            "start_frame": start,
            "end_frame": end,
            "start_s": float(a_s),
            "end_s": float(b_s),
            "heel_strike_s": float(a_s),
            "toe_off_s": to_s,
            "duration_s": float(dur),
            "stance_fraction": (to_s - a_s) / dur,
        }
        if q is not None:
            frames = np.arange(start, end)
            tf = (frames / fps - a_s) / dur
            toe = (
                row["stance_fraction"]
                if np.isfinite(row["stance_fraction"])
                else NORMATIVE_TOE_OFF_FRAC
            )
            pts = control_points(tf, q[start:end], toe, None if ph is None else ph[start:end])
            err = pts - tgt
            for k, p in enumerate(PHASES):
                row[f"{p}.peak_rad"] = pts[k, 0]
                row[f"{p}.peak_t_frac"] = pts[k, 1]
                row[f"{p}.peak_error_rad"] = err[k, 0]
                row[f"{p}.duration_error"] = err[k, 1]
        if act is not None:
            i_force = min(start + BOUNDARY_FRAMES, end - 1)
            for j, name in enumerate(action_names):
                row[f"action.{name}"] = act[i_force, j]
            lo, hi = start + BOUNDARY_FRAMES + 1, end - BOUNDARY_FRAMES  # change at j in (lo-1, hi)
            seg = act[max(lo - 1, 0) : max(hi, lo - 1)]
            row["action_changed"] = bool(seg.shape[0] > 1 and np.any(seg[1:] != seg[:-1]))
        rows.append(row)
    return pd.DataFrame(rows)
