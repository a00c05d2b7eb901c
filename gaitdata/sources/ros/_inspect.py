"""``inspect()``: topics, types, counts, rates, time spans, numeric fields, name keys, clock skew.

All log times of every topic are collected (raw, not deserialised); the fields, value ranges,
array lengths, name keys and clock skew come from the first :data:`~._limits.SAMPLE` messages.
"""

from __future__ import annotations

import json
import re
from typing import Any

import numpy as np

import gaitdata.sources.ros._limits as _limits
import gaitdata.sources.ros._raw as _raw
from gaitdata.errors import SourceError
from gaitdata.recording import FieldRef, Inspection, StreamInfo
from gaitdata.sources.ros._base import Backend
from gaitdata.sources.ros._context import Context
from gaitdata.sources.ros._decode import decode
from gaitdata.sources.ros._frames import RawFrames
from gaitdata.sources.ros._layout import Layout, LayoutError, walk
from gaitdata.sources.ros._msg import json_leaves
from gaitdata.sources.ros._raw import Collected
from gaitdata.sources.ros._select import KEY_LISTS, key_list_path
from gaitdata.sources.ros._types import has_header, list_fields

__all__ = ["inspect"]

_FLAT_ARRAY = re.compile(r"^([^\[\]]+)\[(\d+)\]$")
"""A leaf of a flat numeric array: ``data[2]`` -> (``data``, ``2``)."""


def inspect(ctx: Context, backend: Backend) -> Inspection:
    """Topics, types, counts, rates, time spans, numeric fields, name keys, clock skew."""
    data = _raw.collect(backend, set(backend.topics), limit=_limits.SAMPLE)
    streams: list[StreamInfo] = []
    notes = list(backend.warnings)
    for name in sorted(backend.topics):
        meta = backend.topics[name]
        c = data[name]
        info = StreamInfo(name=name, type=meta.msgtype, count=len(c.t_log_ns), fields=[])
        if c.t_log_ns:
            t = np.asarray(c.t_log_ns, dtype=np.int64)
            info.start_ns, info.end_ns = int(t.min()), int(t.max())
            if len(t) > 1 and info.end_ns > info.start_ns:
                info.rate_hz = (len(t) - 1) / ((info.end_ns - info.start_ns) * 1e-9)
        error = ctx.schema_error(backend, name)
        if error is not None:
            info.notes.append(f"cannot be mapped: {error}")
            streams.append(info)
            continue
        try:
            _inspect_fields(ctx, backend, meta.wire, name, c, info)
        except SourceError as err:
            info.notes.append(f"cannot be mapped: {err.problems[0]}")
        streams.append(info)
    total = sum(s.count for s in streams)
    if backend.claimed_count is not None and backend.claimed_count != total:
        notes.append(
            f"{ctx.path}: metadata.yaml claims {backend.claimed_count} messages, the storage "
            f"files hold {total}; the storage files were read directly"
        )
    return Inspection(path=ctx.path, format=backend.format, streams=streams, notes=notes)


def _inspect_fields(
    ctx: Context, backend: Backend, wire: str, name: str, c: Collected, info: StreamInfo
) -> None:
    meta = backend.topics[name]
    if wire == "json":
        if c.raws:
            info.fields = list(json_leaves(json.loads(c.raws[0])))
        return
    ts = ctx.typestore(backend, wire)[0]
    info.fields = list_fields(ts, meta.msgtype)
    _trajectory_notes(ts, meta.msgtype, info)
    if not c.raws:
        return
    layout = ctx.layout(backend, name, c.raws[0])
    _sample_ranges(ctx, backend, name, layout, c, info)
    _array_notes(layout, info)
    _key_notes(layout, info)
    if has_header(ts, meta.msgtype):
        _skew_note(ts, meta.msgtype, wire, c, info)


def _trajectory_notes(ts: Any, msgtype: str, info: StreamInfo) -> None:
    """Trajectories: points expand into samples by time_from_start."""
    for f in info.fields:
        arr = f[: -len("[i].time_from_start.sec")]
        if f.endswith("[i].time_from_start.sec") and any(
            g.startswith(f"{arr}[i].positions") for g in info.fields
        ):
            lst = key_list_path(ts, msgtype, f"{arr}[*].positions")
            key = f', key = "<one of {lst}>"' if lst else ""
            info.notes.append(
                f'trajectory: field = "{arr}[*].positions"{key} gives one sample per point, at '
                "the message stamp + its time_from_start"
            )


def _array_notes(layout: Layout, info: StreamInfo) -> None:
    """Arrays of numbers: how many elements [i] can address (in the first message)."""
    lengths: dict[str, int] = {}
    for leaf in layout.leaves:
        m = _FLAT_ARRAY.match(leaf)
        if m is not None:
            lengths[m.group(1)] = max(lengths.get(m.group(1), 0), int(m.group(2)) + 1)
    if lengths:
        info.notes.append(
            "array lengths in the first message: "
            + ", ".join(f"{a}[0..{n - 1}]" if n > 1 else f"{a}[0]"
                        for a, n in lengths.items())
        )


def _key_notes(layout: Layout, info: StreamInfo) -> None:
    """String lists a ``key`` picks from (``name``, ``joint_names``, ``names``: every name) and
    the numeric arrays whose elements they name — beside them (``position``) or inside an array
    of messages beside them (a trajectory's ``points[*].positions``)."""
    for spath, (_s, _e, values) in layout.strings.items():
        last = spath.rsplit(".", 1)[-1]
        if last not in KEY_LISTS or not values:
            continue
        parent = spath[: -len(last)]
        flat: set[str] = set()
        nested: set[str] = set()
        for leaf in layout.leaves:
            rest = leaf[len(parent):] if leaf.startswith(parent) else ""
            if not rest.endswith("]") or "[" not in rest:
                continue
            array = rest[: rest.rindex("[")]
            if "." not in array and "[" not in array:
                flat.add(array)
            elif re.fullmatch(r"[A-Za-z_]\w*\[\d+\]\.[A-Za-z_]\w*", array):
                nested.add(re.sub(r"\[\d+\]", "[*]", array))
        arrays = sorted(flat) + sorted(nested)
        if not arrays:
            continue
        shown = ", ".join(parent + a for a in arrays)
        info.notes.append(
            f"{spath} keys {values} select elements of {shown}: "
            f'e.g. field = "{parent}{arrays[0]}", key = "{values[0]}"'
        )


def _skew_note(ts: Any, msgtype: str, wire: str, c: Collected, info: StreamInfo) -> None:
    """Median of log time - header.stamp over the sampled messages."""
    sec = []
    for raw in c.raws:
        try:
            lay = walk(ts, msgtype, raw, cdr=wire == "cdr")
        except LayoutError:
            continue
        s_off, s_dt = lay.leaves["header.stamp.sec"]
        n_off, n_dt = lay.leaves["header.stamp.nanosec"]
        s = int(np.frombuffer(raw, s_dt, 1, s_off)[0])
        ns = int(np.frombuffer(raw, n_dt, 1, n_off)[0])
        sec.append(s * 1_000_000_000 + ns)
    if sec:
        k = len(sec)
        skew = np.median(
            np.asarray(c.t_log_ns[:k], dtype=np.int64) - np.asarray(sec, dtype=np.int64)
        )
        info.notes.append(
            f"log time - header.stamp: median {skew * 1e-9:+.6f} s "
            f"over the first {k} messages"
        )


_MAX_RANGE_LEAVES = 4096
"""Numeric leaves whose ranges ``inspect`` measures per topic (every element of the arrays of a
trajectory of a few hundred points)."""
_MAX_LAYOUTS_SAMPLED = 16
"""Distinct message sizes whose layouts give the leaves (arrays of varying length)."""


def _sample_ranges(
    ctx: Context, backend: Backend, name: str, layout: Layout, c: Collected, info: StreamInfo
) -> None:
    """(min, max) of every numeric leaf over the sampled first messages (for the units): every
    element of every array, of every sampled message (the leaves of one message of each
    distinct size), and per array (``points[i].positions[i]``) over all its elements."""
    seen: dict[str, None] = dict.fromkeys(layout.leaves)
    sizes: dict[int, int] = {}
    for k, raw in enumerate(c.raws):
        sizes.setdefault(len(raw), k)
    for k in list(sizes.values())[1:_MAX_LAYOUTS_SAMPLED]:
        try:
            seen.update(dict.fromkeys(ctx.layout(backend, name, c.raws[k]).leaves))
        except SourceError:
            continue
    leaves = [lf for lf in seen if not lf.startswith("header.stamp")]
    capped = len(leaves) > _MAX_RANGE_LEAVES
    leaves = leaves[:_MAX_RANGE_LEAVES]
    if not leaves:
        return
    sample = RawFrames.from_raws(c.t_log_ns[: len(c.raws)], c.raws)
    try:
        pieces = decode(ctx, backend, name, [FieldRef(name, lf) for lf in leaves], sample)
    except SourceError:
        return
    per_leaf = set(leaves[: _limits.MAX_ALL_INDEX])  # keep --json short: arrays as [i]
    for ref, piece in pieces.items():
        v = np.asarray(piece.values)
        f = v[np.isfinite(v)] if v.dtype.kind == "f" else v
        if f.size and v.dtype.kind in "fiub":
            lo, hi = float(f.min()), float(f.max())
            if ref.field in per_leaf:
                info.ranges[ref.field] = (lo, hi)
            shown = re.sub(r"\[\d+\]", "[i]", ref.field)  # as `fields` lists arrays
            if shown != ref.field:
                a, b = info.ranges.get(shown, (lo, hi))
                info.ranges[shown] = (min(a, lo), max(b, hi))
    if info.ranges:
        cover = (f"; only the first {_MAX_RANGE_LEAVES} numeric leaves (later array elements "
                 "are not covered)" if capped else "; every element of each array")
        info.notes.append(f"min/max over the first {len(c.raws)} messages{cover}")
