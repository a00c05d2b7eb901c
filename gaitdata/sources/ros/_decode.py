"""Decoding one batch of one topic into per-field pieces.

CDR / ROS 1 messages go to the vector decoder (:mod:`._vector`) for every message and field it
serves; the rest fall back to same-layout groups (:mod:`._columnar`) and then message by message
(:mod:`._per_message`, also the only path for ``json``). Header stamps ride along for types with a
``std_msgs/Header``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

import gaitdata.sources.ros._limits as _limits
from gaitdata.recording import FieldRef
from gaitdata.sources.ros._accumulate import Piece
from gaitdata.sources.ros._base import Backend
from gaitdata.sources.ros._columnar import columnar
from gaitdata.sources.ros._context import Context
from gaitdata.sources.ros._frames import RawFrames
from gaitdata.sources.ros._per_message import per_message
from gaitdata.sources.ros._types import has_header
from gaitdata.sources.ros._vector import decode_columns, vector_path

__all__ = ["HEADER", "decode", "fallback", "structured"]

#: the header stamp's fields, decoded with every batch of a type that has a header
HEADER = (FieldRef("", "header.stamp.sec"), FieldRef("", "header.stamp.nanosec"))


def decode(
    ctx: Context,
    backend: Backend,
    topic: str,
    refs: list[FieldRef],
    c: RawFrames,
) -> dict[FieldRef, Piece]:
    """Decode one batch of one topic: per ref, the (log times, values, header times) of the
    messages that have it, in message order."""
    meta = backend.topics[topic]
    n = len(c)
    t_log = c.t_log_ns
    header = False
    if meta.wire in ("cdr", "ros1"):
        ts = ctx.typestore(backend, meta.wire)[0]
        header = has_header(ts, meta.msgtype)
    wanted = list(refs) + (list(HEADER) if header else [])
    values: dict[FieldRef, NDArray[Any]] = {}
    ok: dict[FieldRef, NDArray[np.bool_]] = {r: np.zeros(n, dtype=bool) for r in wanted}
    if meta.wire in ("cdr", "ros1"):
        structured(ctx, backend, topic, wanted, c, values, ok)
    else:
        fallback(ctx, backend, topic, wanted, c, np.arange(n), values, ok)
    t_header: NDArray[np.int64] | None = None
    if header:
        hs, hn = (values.get(h) for h in HEADER)
        if hs is not None and hn is not None:
            t_header = hs.astype(np.int64) * 1_000_000_000 + hn.astype(np.int64)
    out: dict[FieldRef, Piece] = {}
    for ref in refs:
        good = ok[ref]
        if good.all():
            out[ref] = Piece(t_log, values[ref], t_header)
        elif good.any():
            out[ref] = Piece(
                t_log[good],
                values[ref][good],
                t_header[good] if t_header is not None else None,
            )
    return out


def structured(
    ctx: Context,
    backend: Backend,
    topic: str,
    wanted: list[FieldRef],
    c: RawFrames,
    values: dict[FieldRef, NDArray[Any]],
    ok: dict[FieldRef, NDArray[np.bool_]],
) -> None:
    """CDR / ROS 1: the vector decoder (:mod:`._vector`) for every message and field it
    serves; the same-layout groups and rosbags (:func:`fallback`) for the rest.
    ``MAX_LAYOUTS = 0`` turns both columnar decoders off (rosbags for every message)."""
    n = len(c)
    meta = backend.topics[topic]
    vec = [r for r in wanted if vector_path(r) is not None] if _limits.MAX_LAYOUTS > 0 else []
    rest = [r for r in wanted if r not in vec]
    if vec:
        ts = ctx.typestore(backend, meta.wire)[0]
        lists = {r: ctx.keylists[r] for r in vec if r in ctx.keylists}
        d = decode_columns(
            ts, meta.msgtype, c, vec, cdr=meta.wire == "cdr", key_lists=lists
        )
        for r in vec:
            if r in d.values:
                values[r] = d.values[r]
                ok[r] = d.present[r]
        for (fld, spath), seen in d.idents.items():  # positional refs' element identities
            ctx.idents.setdefault((topic, fld, spath), set()).update(seen)
        left = np.flatnonzero(~d.handled)
        if left.size:
            fallback(ctx, backend, topic, vec, c, left, values, ok)
    if rest:
        fallback(ctx, backend, topic, rest, c, np.arange(n), values, ok)


def fallback(
    ctx: Context,
    backend: Backend,
    topic: str,
    wanted: list[FieldRef],
    c: RawFrames,
    rows: NDArray[np.intp],
    values: dict[FieldRef, NDArray[Any]],
    ok: dict[FieldRef, NDArray[np.bool_]],
) -> None:
    """Messages ``rows``: same-layout groups with numpy, then rosbags / json per message."""
    n = len(c)
    sub = c.take(rows)
    raws = sub.raws
    sv: dict[FieldRef, NDArray[Any]] = {}
    sok: dict[FieldRef, NDArray[np.bool_]] = {r: np.zeros(len(rows), bool) for r in wanted}
    remaining = np.arange(len(rows))
    if backend.topics[topic].wire in ("cdr", "ros1"):
        remaining = columnar(ctx, backend, topic, wanted, raws, sv, sok)
    if remaining.size:
        per_message(ctx, backend, topic, wanted, raws, remaining, sv, sok)
    for r in wanted:
        if r not in sv:
            continue
        got = sv[r]
        have = values.get(r)
        if have is None:
            have = values[r] = np.zeros(n, dtype=got.dtype)
        elif got.dtype.kind == "f" and have.dtype.kind in "iub":
            have = values[r] = have.astype(got.dtype)
        have[rows] = got.astype(have.dtype, copy=False)
        ok[r][rows] = sok[r]
