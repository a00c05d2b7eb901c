"""Raw message bytes of the mapped topics, without deserialising, in bounded pieces."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import gaitdata.sources.ros._limits as _limits
from gaitdata.sources.ros._base import Backend
from gaitdata.sources.ros._frames import RawFrames

__all__ = ["Collected", "batches", "collect", "first_messages"]


@dataclass
class Collected:
    """Log times (int64 ns) and raw messages of one topic."""

    t_log_ns: list[int]
    raws: list[bytes]


def collect(backend: Backend, topics: set[str], *, limit: int) -> dict[str, Collected]:
    """All log times of ``topics`` and their first ``limit`` raw messages (for inspect)."""
    out = {t: Collected([], []) for t in topics}
    for topic, c in batches(backend, topics):
        o = out[topic]
        o.t_log_ns.extend(c.t_log_ns.tolist())
        if len(o.raws) < limit:
            o.raws.extend(c.raws[: limit - len(o.raws)])
    return out


def batches(backend: Backend, topics: set[str]) -> Iterator[tuple[str, RawFrames]]:
    """Raw messages of ``topics``, at most :data:`~._limits.BATCH` per topic at a time."""
    size = _limits.BATCH
    if backend.batches is not None:
        yield from backend.batches(topics, size)
        return
    pending = {t: Collected([], []) for t in topics}
    for topic, t, raw in backend.iterate(topics):
        c = pending[topic]
        c.t_log_ns.append(t)
        c.raws.append(raw)
        if len(c.raws) >= size:
            yield topic, RawFrames.from_raws(c.t_log_ns, c.raws)
            pending[topic] = Collected([], [])
    for topic, c in pending.items():
        if c.raws:
            yield topic, RawFrames.from_raws(c.t_log_ns, c.raws)


def first_messages(backend: Backend, topics: set[str]) -> dict[str, bytes]:
    """The first raw message of each of ``topics`` (those that have one)."""
    first: dict[str, bytes] = {}
    if not topics:
        return first
    for topic, _t, raw in backend.iterate(topics):
        first.setdefault(topic, raw)
        if len(first) == len(topics):
            break
    return first
