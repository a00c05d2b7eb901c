"""``read()``: the mapped fields (or every numeric field) of a recording as :class:`Series`.

The mapping is validated first (:mod:`._validate`), before any message is read; then the raw
messages of the mapped topics are decoded batch by batch (:mod:`._decode`, trajectories by
:mod:`._expand`) and assembled per field (:mod:`._accumulate`).
"""

from __future__ import annotations

import json
import re
from collections.abc import Sequence

import gaitdata.sources.ros._limits as _limits
import gaitdata.sources.ros._raw as _raw
from gaitdata.errors import MappingError, SourceError
from gaitdata.profiling import phase, timed
from gaitdata.recording import EventSpec, FieldRef, Recording, TimeSpec
from gaitdata.sources.ros._accumulate import Accumulator
from gaitdata.sources.ros._base import Backend
from gaitdata.sources.ros._context import Context
from gaitdata.sources.ros._decode import decode
from gaitdata.sources.ros._expand import expand
from gaitdata.sources.ros._idents import ident_warnings
from gaitdata.sources.ros._msg import json_leaves
from gaitdata.sources.ros._select import EXPAND
from gaitdata.sources.ros._validate import validate

__all__ = ["read", "read_all"]


def read(
    ctx: Context,
    backend: Backend,
    fields: Sequence[FieldRef] | None,
    *,
    time: TimeSpec | None,
    events: Sequence[EventSpec],
) -> Recording:
    """Decode ``fields`` (every numeric field when None) into :class:`Series` (module doc)."""
    warnings = list(backend.warnings)
    if time is not None:  # ROS recordings carry their own clocks
        warnings.append(
            f"{ctx.path}: [time] ignored: ROS messages carry their own clocks; choose one "
            'with clock = "header" | "log"'
        )
    if events:
        raise MappingError(
            [
                f"{ctx.path}: [events] {e.name}: ROS recordings have no event table; "
                'declare it kind = "flag" on a logged field (rising edges are the events)'
                for e in events
            ]
        )
    if fields is None:
        return read_all(ctx, backend, warnings)
    refs = list(dict.fromkeys(fields))
    problems = validate(ctx, backend, refs)
    if any(": mapped topic " in p for p in problems):
        raise SourceError(
            problems
        )  # the file is at fault (unparseable schema), not the mapping
    if problems:
        raise MappingError(problems)
    topics = {r.topic for r in refs}
    for name in sorted(set(backend.topics) - topics):
        if (err := ctx.schema_error(backend, name)) is not None:
            warnings.append(f"{ctx.path}: skipped topic {name} (not mapped): {err}")
    expanded = [r for r in refs if EXPAND in r.field]
    by_topic = {t: [r for r in refs if r.topic == t and r not in expanded] for t in topics}
    exp_topic = {t: [r for r in expanded if r.topic == t] for t in topics}
    ctx.idents = {}
    ctx.elements = {}
    acc = Accumulator()
    exp = Accumulator()
    for topic, c in timed("read: raw bytes", _raw.batches(backend, topics)):
        with phase("read: decode"):
            acc.add(topic, decode(ctx, backend, topic, by_topic[topic], c), len(c))
            if exp_topic[topic]:
                exp.add(topic, expand(ctx, backend, topic, exp_topic[topic], c), len(c))
    empty = [t for t in sorted(topics) if acc.counts.get(t, 0) == 0]
    if empty:
        raise SourceError(
            [f"{ctx.path}: mapped topic {t} has no messages in this file" for t in empty]
        )
    with phase("read: sort"):
        series, problems = acc.finish(
            ctx.path, [r for r in refs if r not in expanded], warnings, ctx.elements
        )
        more, problems2 = exp.finish(ctx.path, expanded, warnings, ctx.elements)
    series.update(more)
    problems += problems2
    if problems:
        raise MappingError(problems)
    warnings.extend(ident_warnings(ctx.path, ctx.idents))
    return Recording(path=ctx.path, format=backend.format, series=series, warnings=warnings)


def read_all(ctx: Context, backend: Backend, warnings: list[str]) -> Recording:
    """Every numeric field of every decodable topic (``read(None)``)."""
    topics: set[str] = set()
    for name in backend.topics:
        err = ctx.schema_error(backend, name)
        if err is not None:
            warnings.append(f"{ctx.path}: skipped topic {name}: {err}")
        else:
            topics.add(name)
    acc = Accumulator()
    chosen: dict[str, list[FieldRef] | None] = {}
    for topic, c in _raw.batches(backend, topics):
        if topic not in chosen:
            chosen[topic] = _all_fields(ctx, backend, topic, c.raw(0), warnings)
        mine = chosen[topic]
        if mine:
            acc.add(topic, decode(ctx, backend, topic, mine, c), len(c))
    refs = [r for topic in sorted(chosen) for r in chosen[topic] or []]
    series, problems = acc.finish(ctx.path, refs, warnings)
    warnings.extend(problems)
    if not series:
        raise SourceError(f"{ctx.path}: no messages with numeric fields in this file")
    return Recording(path=ctx.path, format=backend.format, series=series, warnings=warnings)


def _all_fields(
    ctx: Context, backend: Backend, topic: str, first: bytes, warnings: list[str]
) -> list[FieldRef] | None:
    """Every numeric field of ``topic``'s first message (array elements up to MAX_ALL_INDEX)."""
    if backend.topics[topic].wire == "json":
        return [FieldRef(topic, leaf) for leaf in json_leaves(json.loads(first))]
    try:
        layout = ctx.layout(backend, topic, first)
    except SourceError as err:
        warnings.append(f"skipped: {err.problems[0]}")
        return None
    return [
        FieldRef(topic, leaf)
        for leaf in layout.leaves
        if all(int(i) <= _limits.MAX_ALL_INDEX for i in _indexes(leaf))
    ]


def _indexes(leaf: str) -> list[str]:
    return re.findall(r"\[(\d+)\]", leaf)
