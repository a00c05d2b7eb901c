"""The cycle table: one row per complete gait cycle (heel strike → next heel strike) per episode.

Columns (times in s from the episode's first frame, frames are episode-local indices):

    episode, side (of the events: left / right / None), cycle, start_frame, end_frame
    (exclusive), start_s, end_s, heel_strike_s, toe_off_s,
    duration_s, stance_fraction,
    per FSM phase P (any names, in the controller's order): P.start_s (the first frame in P, NaN
    when the cycle has none), P.fraction (the fraction of the cycle's frames in P),
    action.<name> for each action dimension (the value in force), action_changed (bool),
    and the columns a system's metrics add (a :data:`CycleMetrics` function, e.g. the hook
    ``<problem>.cycle_metrics`` that :func:`gaitdata.gait.segment` loads for ``problem=``).

The action in force is its value 2 frames after the cycle's first frame; it *changed inside* the
cycle when it differs between two frames j−1, j with start+2 < j < end−2 (a change within ±2 frames
of a cycle boundary belongs to the boundary).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["BOUNDARY_FRAMES", "CycleMetrics", "CycleWindow", "cycle_rows", "cycle_table"]

BOUNDARY_FRAMES = 2
"""A change of the action within this many frames of a cycle start counts as at the boundary."""


@dataclass(frozen=True)
class CycleWindow:
    """One cycle's signals, handed to a system's :data:`CycleMetrics`.

    ``t_frac`` (m,): the cycle's frames (``start_frame`` … ``end_frame − 1``) as fractions of the
    cycle from its heel strike; ``knee_rad`` (m,) the knee angle there (rad) or ``None``;
    ``phase`` (m,) indices into ``phases`` (-1: none) or ``None`` (no FSM known);
    ``stance_fraction`` (toe off − heel strike) / duration, NaN without a toe off; ``target``:
    whatever the caller passed as the system's target (``None``: the system's default).
    """

    fps: float
    start_frame: int
    end_frame: int
    heel_strike_s: float
    duration_s: float
    stance_fraction: float
    t_frac: NDArray[np.float64]
    knee_rad: NDArray[np.float64] | None
    phase: NDArray[np.int64] | None
    phases: tuple[str, ...]
    target: Any = None


CycleMetrics = Callable[[CycleWindow], Mapping[str, float]]
"""A system's per-cycle metrics: the columns it adds to a cycle's row (e.g. per-phase errors)."""


def cycle_rows(
    fps: float,
    n_frames: int,
    heel_strike_s: ArrayLike,
    toe_off_s: ArrayLike | None = None,
    *,
    knee_rad: ArrayLike | None = None,
    fsm: ArrayLike | None = None,
    phases: Sequence[str] = (),
    action: ArrayLike | None = None,
    action_names: Sequence[str] = (),
    target: Any = None,
    metrics: CycleMetrics | None = None,
    episode: int = 0,
    side: str | None = None,
) -> list[dict[str, Any]]:
    """The rows of :func:`cycle_table`, one dict per cycle (the same arguments), built without
    pandas (what ``gait info`` counts)."""
    hs = np.sort(np.asarray(heel_strike_s, dtype=np.float64).ravel())
    to = np.sort(np.asarray(toe_off_s if toe_off_s is not None else [], dtype=np.float64).ravel())
    q = None if knee_rad is None else np.asarray(knee_rad, dtype=np.float64)
    ph = None if fsm is None else np.asarray(fsm, dtype=np.int64)
    act = None if action is None else np.asarray(action, dtype=np.float64).reshape(n_frames, -1)
    names = tuple(str(p) for p in phases)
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
            "side": side,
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
        if ph is not None:
            seg_ph = ph[start:end]
            for k, p in enumerate(names):
                where = np.flatnonzero(seg_ph == k)
                row[f"{p}.start_s"] = float((start + where[0]) / fps) if where.size else np.nan
                row[f"{p}.fraction"] = float(where.size / (end - start))
        if metrics is not None:
            frames = np.arange(start, end)
            row.update(
                metrics(
                    CycleWindow(
                        fps=float(fps),
                        start_frame=start,
                        end_frame=end,
                        heel_strike_s=float(a_s),
                        duration_s=float(dur),
                        stance_fraction=float(row["stance_fraction"]),
                        t_frac=(frames / fps - a_s) / dur,
                        knee_rad=None if q is None else q[start:end],
                        phase=None if ph is None else ph[start:end],
                        phases=names,
                        target=target,
                    )
                )
            )
        if act is not None:
            i_force = min(start + BOUNDARY_FRAMES, end - 1)
            for j, name in enumerate(action_names):
                row[f"action.{name}"] = act[i_force, j]
            lo, hi = start + BOUNDARY_FRAMES + 1, end - BOUNDARY_FRAMES  # change at j in (lo-1, hi)
            seg = act[max(lo - 1, 0) : max(hi, lo - 1)]
            row["action_changed"] = bool(seg.shape[0] > 1 and np.any(seg[1:] != seg[:-1]))
        rows.append(row)
    return rows


def cycle_table(
    fps: float,
    n_frames: int,
    heel_strike_s: ArrayLike,
    toe_off_s: ArrayLike | None = None,
    *,
    knee_rad: ArrayLike | None = None,
    fsm: ArrayLike | None = None,
    phases: Sequence[str] = (),
    action: ArrayLike | None = None,
    action_names: Sequence[str] = (),
    target: Any = None,
    metrics: CycleMetrics | None = None,
    episode: int = 0,
    side: str | None = None,
) -> pd.DataFrame:
    """Cycle table of one episode from arrays (see the module docstring for the columns).

    ``heel_strike_s`` / ``toe_off_s`` event times in s; ``knee_rad`` (n_frames,) knee flexion, rad;
    ``fsm`` (n_frames,) phase indices into ``phases`` (-1 none) or ``None``; ``action``
    (n_frames, k) with ``action_names`` (k,); ``metrics``: a system's per-cycle columns, called
    with each cycle's :class:`CycleWindow` (``target`` is passed on to it); ``side`` the side of
    the events (``"left"`` / ``"right"`` / ``None``), the ``side`` column.
    """
    import pandas as pd

    return pd.DataFrame(
        cycle_rows(
            fps,
            n_frames,
            heel_strike_s,
            toe_off_s,
            knee_rad=knee_rad,
            fsm=fsm,
            phases=phases,
            action=action,
            action_names=action_names,
            target=target,
            metrics=metrics,
            episode=episode,
            side=side,
        )
    )
