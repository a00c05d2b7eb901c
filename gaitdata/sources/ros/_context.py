"""What a :class:`~._reader.RosReader` keeps between calls: its path, the typestores built from the
file's definitions (one per wire format), and what validation and decoding learn on the way.

Every stage (inspection, validation, decoding, trajectories) takes the :class:`Context` and the
open :class:`~._base.Backend`; the typestores are built once, on first use.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gaitdata.errors import SourceError
from gaitdata.recording import FieldRef
from gaitdata.sources.ros._base import Backend
from gaitdata.sources.ros._layout import Layout, LayoutError, walk
from gaitdata.sources.ros._types import build_typestore

__all__ = ["Context"]


@dataclass
class Context:
    """One recording's typestores and decoding state (see the module doc)."""

    path: Path
    #: types from ``--msg-dir`` (``load_msg_dir``), added to every typestore
    extra: dict[str, Any] = field(default_factory=dict)
    #: wire ("cdr" / "ros1") -> (typestore, topic -> why its definition does not parse)
    types: dict[str, tuple[Any, dict[str, str]]] = field(default_factory=dict)
    #: (topic, field, identifying string path) -> values seen (positional element indexes)
    idents: dict[tuple[str, str, str], set[str]] = field(default_factory=dict)
    #: key ref -> path of its string list
    keylists: dict[FieldRef, str] = field(default_factory=dict)
    #: selector / key ref -> the element identities the messages hold (child_frame_id values,
    #: joint names), to list them when none matches
    elements: dict[FieldRef, set[str]] = field(default_factory=dict)

    def typestore(self, backend: Backend, wire: str) -> tuple[Any, dict[str, str]]:
        """The typestore of ``wire``'s topics and, per topic, why its definition does not parse."""
        if wire not in self.types:
            topics = {
                t.name: (t.msgtype, t.definitions)
                for t in backend.topics.values()
                if t.wire == wire
            }
            fallback = wire == "cdr" and any(
                all(fmt == "none" for fmt, _ in t.definitions)
                for t in backend.topics.values()
                if t.wire == wire
            )
            self.types[wire] = build_typestore(topics, ros2_fallback=fallback, extra=self.extra)
        return self.types[wire]

    def schema_error(self, backend: Backend, topic: str) -> str | None:
        """Why ``topic`` cannot be decoded (unsupported encoding, unparseable definition)."""
        meta = backend.topics[topic]
        if meta.wire == "json":
            return None
        if meta.wire not in ("cdr", "ros1"):
            enc = meta.wire.split(":", 1)[-1]
            return f"message encoding {enc!r} is not supported (cdr, ros1, json are)"
        return self.typestore(backend, meta.wire)[1].get(topic)

    def deserialize(self, backend: Backend, topic: str, raw: bytes) -> Any:
        """One message as a rosbags object (CDR, ROS 1) or a json document."""
        meta = backend.topics[topic]
        if meta.wire == "json":
            return json.loads(raw)
        ts = self.typestore(backend, meta.wire)[0]
        if meta.wire == "cdr":
            return ts.deserialize_cdr(raw, meta.msgtype)
        return ts.deserialize_ros1(raw, meta.msgtype)

    def layout(self, backend: Backend, topic: str, raw: bytes) -> Layout:
        """The byte layout of one message; a :class:`SourceError` when it does not fit its
        definition (the file carries a wrong one)."""
        meta = backend.topics[topic]
        ts = self.typestore(backend, meta.wire)[0]
        try:
            return walk(ts, meta.msgtype, raw, cdr=meta.wire == "cdr")
        except LayoutError as err:
            try:
                self.deserialize(backend, topic, raw)
            except Exception as err2:  # rosbags' own diagnosis, when it has one
                err = LayoutError(f"{err}; rosbags: {err2}")
            raise SourceError(
                f"{self.path}: topic {topic}: messages do not match the definition of "
                f"{meta.msgtype} "
                f"({err}); the file carries a wrong definition, pass the right one with --msg-dir"
            ) from err
