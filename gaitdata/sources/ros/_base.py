"""What every raw-message backend shares: topic metadata, the backend record, error helpers."""

from __future__ import annotations

import functools
import struct
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from gaitdata.errors import SourceError
from gaitdata.sources.ros._frames import RawFrames

__all__ = ["U32", "Backend", "TopicMeta", "fail", "library_errors", "rosbags_errors"]

#: little-endian uint32 (ROS 1 and MCAP length fields)
U32 = struct.Struct("<I")


@dataclass
class TopicMeta:
    """One topic of a file. ``wire``: ``cdr`` (ROS 2), ``ros1`` or ``json``; ``definition``: the
    embedded message definition ``(format, text)`` with format ``msg``/``idl``/``none``."""

    name: str
    msgtype: str
    count: int
    wire: str
    definitions: list[tuple[str, str]] = field(default_factory=list)


@dataclass
class Backend:
    """The opened file: its topics and a raw-message iterator over a subset of them."""

    path: Path
    format: str  # "ros1" | "ros2" | "mcap"
    topics: dict[str, TopicMeta]
    iterate: Callable[[set[str]], Iterator[tuple[str, int, bytes]]]
    close: Callable[[], None]
    warnings: list[str] = field(default_factory=list)
    claimed_count: int | None = None
    #: optional fast path: ``batches(names, size)`` yields ``(topic, frames)`` pieces of at most
    #: ``size`` messages (slices of one buffer) without a per-message Python loop
    batches: Callable[[set[str], int], Iterator[tuple[str, RawFrames]]] | None = None


def fail(path: Path, what: str, err: BaseException | None = None) -> SourceError:
    if err is None:
        detail = ""
    else:
        text = " ".join(str(err).split())  # one line: a YAML error spans several
        detail = f": {text}" if text else f": {type(err).__name__} in the file's records"
    return SourceError(f"{path}: {what}{detail}")


def rosbags_errors() -> tuple[type[BaseException], ...]:
    """What a read of a damaged file raises: the ``ReaderError`` of ``rosbags.rosbag1`` /
    ``rosbags.rosbag2`` where that reader is imported (only its code raises it; importing
    ``rosbags.rosbag2`` costs ruamel.yaml, ~0.1 s, that a ROS 1 bag does not need), the
    libraries' errors and the built-in ones. Call it where the error is caught (``except
    rosbags_errors()``), after the reader ran."""
    loaded = tuple(
        m.ReaderError for name in ("rosbags.rosbag1", "rosbags.rosbag2")
        if (m := sys.modules.get(name)) is not None and hasattr(m, "ReaderError")
    )
    return loaded + _other_errors()


@functools.cache
def _other_errors() -> tuple[type[BaseException], ...]:
    import sqlite3  # here: a ROS 1 bag needs no sqlite3 (issue 31)

    return (
        OSError,
        EOFError,
        ValueError,
        KeyError,
        IndexError,
        RuntimeError,  # lz4
        OverflowError,
        MemoryError,  # a damaged length field asking for exabytes
        AssertionError,  # rosbags checks records with assert
        struct.error,
        sqlite3.Error,
        *library_errors(),
    )


def library_errors() -> tuple[type[BaseException], ...]:
    """Errors of zstd (rosbags' backports.zstd, mcap's zstandard) and apsw, where installed."""
    import importlib

    found: list[type[BaseException]] = []
    for name, attr in (
        ("compression.zstd", "ZstdError"),
        ("backports.zstd", "ZstdError"),
        ("zstandard", "ZstdError"),
        ("apsw", "Error"),  # rosbags' sqlite driver
    ):
        try:
            err = getattr(importlib.import_module(name), attr, None)
        except ImportError:
            continue
        if isinstance(err, type) and issubclass(err, BaseException):
            found.append(err)
    return tuple(found)
