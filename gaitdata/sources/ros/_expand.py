"""Trajectory fields (``points[*].positions``): one sample per point of every message, at the
message's time + the point's ``time_from_start``. Decoded message by message (rosbags / json)."""

from __future__ import annotations

from typing import Any

import numpy as np

from gaitdata.errors import SourceError
from gaitdata.recording import FieldRef
from gaitdata.sources.ros._accumulate import Piece
from gaitdata.sources.ros._base import Backend
from gaitdata.sources.ros._context import Context
from gaitdata.sources.ros._frames import RawFrames
from gaitdata.sources.ros._layout import parse_path
from gaitdata.sources.ros._msg import get
from gaitdata.sources.ros._select import duration_ns, split_expand

__all__ = ["expand"]

_MISSING = (AttributeError, KeyError, IndexError, TypeError, ValueError)


def expand(
    ctx: Context, backend: Backend, topic: str, refs: list[FieldRef], c: RawFrames
) -> dict[FieldRef, Piece]:
    """Trajectory fields (``points[*].positions``): one sample per point of every message, at
    the message's log time (and header stamp, where every message sets one) + the point's
    ``time_from_start``."""
    meta = backend.topics[topic]
    got: dict[FieldRef, tuple[list[int], list[int], list[Any]]] = {
        r: ([], [], []) for r in refs
    }
    stamped = {r: True for r in refs}
    for i, raw in enumerate(c.raws):
        try:
            msg = ctx.deserialize(backend, topic, raw)
        except Exception as err:  # rosbags / json raise many kinds
            raise SourceError(
                f"{ctx.path}: topic {topic}: message {i} cannot be decoded as "
                f"{meta.msgtype}: {err}"
            ) from err
        for r in refs:
            array, rest = split_expand(r.field)
            stamp = 0
            try:  # the header of the trajectory holding the points (moveit nests it)
                parent = array.rsplit(".", 1)[0] + "." if "." in array else ""
                stamp = duration_ns(get(msg, parse_path(parent + "header.stamp")))
            except _MISSING:
                pass
            stamped[r] = stamped[r] and stamp != 0
            try:
                points = get(msg, parse_path(array))
                names = (list(get(msg, parse_path(ctx.keylists[r])))
                         if r.key is not None else None)
                col = names.index(r.key) if names is not None and r.key in names else None
            except _MISSING:
                continue
            if r.key is not None and col is None:
                continue
            t_log, t_hdr, vals = got[r]
            for p in points:
                try:
                    v = get(p, parse_path(rest)) if rest else p
                    if col is not None:
                        v = v[col]
                except _MISSING:
                    continue
                if not isinstance(v, bool | int | float | np.generic):
                    continue
                dt = duration_ns(p.time_from_start)
                t_log.append(c.t_log_ns[i] + dt)
                t_hdr.append(stamp + dt)
                vals.append(v)
    out: dict[FieldRef, Piece] = {}
    for r, (t_log, t_hdr, vals) in got.items():
        if vals:
            out[r] = Piece(
                np.asarray(t_log, dtype=np.int64),
                np.asarray(vals),
                np.asarray(t_hdr, dtype=np.int64) if stamped[r] else None,
            )
    return out
