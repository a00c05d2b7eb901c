"""MCAP files through the ``mcap`` package: non-ROS-2 encodings, salvage, and chunk-level reads."""

from __future__ import annotations

import struct
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.sources.ros._base import U32, Backend, TopicMeta, fail, library_errors
from gaitdata.sources.ros._frames import Batcher, RawFrames, gather

__all__ = ["is_ros2_mcap", "mcap_backend", "mcap_errors", "mcap_files_batches"]


def mcap_errors() -> tuple[type[BaseException], ...]:
    from mcap.exceptions import McapError

    return (
        McapError,
        OSError,
        ValueError,
        EOFError,
        KeyError,
        IndexError,
        AssertionError,
        OverflowError,
        MemoryError,  # a damaged length field asking for exabytes
        RuntimeError,
        struct.error,
        *library_errors(),
    )


def is_ros2_mcap(p: Path) -> bool:
    """True when rosbags can read the MCAP (profile ros2, all channels cdr, intact summary)."""
    from mcap.reader import make_reader

    try:
        with p.open("rb") as fh:
            reader = make_reader(fh)
            header = reader.get_header()
            summary = reader.get_summary()
    except mcap_errors():
        return False  # damaged: the mcap-package path reports it (or salvages it)
    if summary is None:
        return header.profile == "ros2"
    encodings = {c.message_encoding for c in summary.channels.values()}
    return header.profile == "ros2" and encodings <= {"cdr"}


def _mcap_wire(message_encoding: str, schema_encoding: str) -> str:
    if message_encoding == "cdr":
        return "cdr"
    if message_encoding == "ros1":
        return "ros1"
    if message_encoding == "json":
        return "json"
    return f"unsupported:{message_encoding or schema_encoding}"


def mcap_backend(path: Path, *, salvage: bool) -> Backend:
    """Plain MCAP through the ``mcap`` package; ``salvage`` streams records up to the damage."""
    from mcap.reader import make_reader

    bad = mcap_errors()
    if path.stat().st_size == 0:
        raise fail(path, "empty file (0 bytes); expected an MCAP recording")
    warnings: list[str] = []
    schemas: dict[int, Any] = {}
    channels: dict[int, Any] = {}
    counts: dict[int, int] = {}
    salvaged: list[tuple[int, int, bytes]] | None = None
    try:
        _read_summary(path, schemas, channels, counts)
    except bad as err:
        if not salvage:
            raise fail(
                path,
                "cannot read MCAP (truncated or damaged); `gait ingest --salvage` ingests every "
                "complete chunk",
                err,
            ) from err
        salvaged = _salvage_records(path, bad, schemas, channels, counts, warnings)
    topics, chan_topic = _mcap_topics(schemas, channels, counts)

    def iterate(names: set[str]) -> Iterator[tuple[str, int, bytes]]:
        if salvaged is not None:
            for cid, t, raw in salvaged:
                topic = chan_topic.get(cid)
                if topic in names:
                    yield topic, t, raw
            return
        try:
            with path.open("rb") as fh:
                for _sc, ch, msg in make_reader(fh).iter_messages(
                    topics=sorted(names), log_time_order=False
                ):
                    yield ch.topic, msg.log_time, msg.data
        except bad as err:
            raise fail(path, "cannot read MCAP messages (truncated or damaged?)", err) from err

    backend = Backend(path, "mcap", topics, iterate, lambda: None, warnings)
    if salvaged is None:
        backend.batches = mcap_files_batches([path])
    return backend


def _read_summary(
    path: Path, schemas: dict[int, Any], channels: dict[int, Any], counts: dict[int, int]
) -> None:
    """Schemas, channels and message counts per channel from the summary section (filled in
    place); raises one of :func:`mcap_errors` when the file has no readable summary."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    with path.open("rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        if summary is None:
            raise McapError("the file has no summary section (truncated?)")
        schemas.update(summary.schemas)
        channels.update(summary.channels)
        if summary.statistics is not None:
            counts.update(summary.statistics.channel_message_counts)


def _salvage_records(
    path: Path,
    bad: tuple[type[BaseException], ...],
    schemas: dict[int, Any],
    channels: dict[int, Any],
    counts: dict[int, int],
    warnings: list[str],
) -> list[tuple[int, int, bytes]]:
    """Every message (channel id, log time, data) of a damaged MCAP, streamed record by record up
    to the damage; schemas, channels and counts are filled in place, the loss is a warning."""
    from mcap.records import Channel, Chunk, DataEnd, Message, Schema
    from mcap.stream_reader import StreamReader, breakup_chunk

    salvaged: list[tuple[int, int, bytes]] = []
    nchunks = 0
    data_end = False  # the data section was read to its end: only the summary is cut off
    try:
        with path.open("rb") as fh:
            for rec in StreamReader(fh, skip_magic=False, emit_chunks=True).records:
                data_end = data_end or isinstance(rec, DataEnd)
                recs = breakup_chunk(rec) if isinstance(rec, Chunk) else [rec]
                if isinstance(rec, Chunk):
                    nchunks += 1
                for r in recs:
                    if isinstance(r, Schema):
                        schemas[r.id] = r
                    elif isinstance(r, Channel):
                        channels[r.id] = r
                    elif isinstance(r, Message):
                        salvaged.append((r.channel_id, r.log_time, bytes(r.data)))
                        counts[r.channel_id] = counts.get(r.channel_id, 0) + 1
    except bad as err2:
        if not salvaged:
            raise fail(
                path, "cannot read MCAP and nothing could be salvaged (no complete chunk)", err2
            ) from err2
        where = f"{nchunks} complete chunks" if nchunks else "the unchunked data section"
        lost = (
            "no message was lost (only the summary section was cut off)" if data_end
            else f"the rest of the file is lost ({err2 or type(err2).__name__})"
        )
        warnings.append(f"{path}: salvaged {len(salvaged)} messages from {where}; {lost}")
    return salvaged


def _mcap_topics(
    schemas: dict[int, Any], channels: dict[int, Any], counts: dict[int, int]
) -> tuple[dict[str, TopicMeta], dict[int, str]]:
    """Topics (channels of one topic merged: counts summed, distinct definitions kept) and the
    topic of each channel id."""
    topics: dict[str, TopicMeta] = {}
    chan_topic: dict[int, str] = {}
    for cid, ch in channels.items():
        sc = schemas.get(ch.schema_id)
        sname = sc.name if sc is not None else ""
        senc = sc.encoding if sc is not None else ""
        wire = _mcap_wire(ch.message_encoding, senc)
        if sname.count("/") == 1 and wire in ("cdr", "ros1"):
            sname = sname.replace("/", "/msg/")  # ROS 1 style "pkg/Type"
        meta = topics.setdefault(ch.topic, TopicMeta(ch.topic, sname, 0, wire))
        meta.count += counts.get(cid, 0)
        chan_topic[cid] = ch.topic
        if sc is not None:
            kind = {
                "ros2msg": "msg",
                "ros2idl": "idl",
                "ros1msg": "msg",
                "jsonschema": "jsonschema",
            }.get(senc, "none")
            d = (kind, sc.data.decode(errors="replace"))
            if d not in meta.definitions:
                meta.definitions.append(d)
    return topics, chan_topic


_MCAP_RECORD = struct.Struct("<BQ")  # opcode, content length
_MCAP_CHUNK = struct.Struct("<QQQI")  # start, end, uncompressed size, uncompressed crc


def mcap_files_batches(
    files: list[Path],
) -> Callable[[set[str], int], Iterator[tuple[str, RawFrames]]]:
    def batches(names: set[str], size: int) -> Iterator[tuple[str, RawFrames]]:
        for f in files:
            try:
                yield from _mcap_chunk_batches(f, names, size)
            except mcap_errors() as err:
                raise fail(f, "cannot read MCAP messages (truncated or damaged?)", err) from err

    return batches


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard

        out: bytes = zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
        return out
    if compression == "lz4":
        import lz4.frame

        out = lz4.frame.decompress(data)
        return out
    raise ValueError(f"unsupported chunk compression {compression!r}")


Ints = NDArray[np.int64]
_INDEX_ENTRY = np.dtype([("t", "<u8"), ("off", "<u8")])


def _chunk_messages(
    block: bytes, ci: Any, want: dict[int, str]
) -> tuple[NDArray[np.uint8], dict[str, tuple[Ints, Ints, Ints]], dict[int, int]]:
    """One chunk record and its message index records (``block``, read from the chunk's start):
    the decompressed records, per wanted topic the index entries of its messages (log times,
    record offsets, channel ids) in offset order, and the count per channel (MCAP spec:
    MessageIndex = channel id u16, u32 byte length, (log time u64, offset u64)*)."""
    base = ci.chunk_start_offset
    op, length = _MCAP_RECORD.unpack_from(block, 0)
    if op != 0x06 or 9 + length > len(block):
        raise ValueError(f"no complete chunk record at offset {base}")
    _s, _e, usize, _crc = _MCAP_CHUNK.unpack_from(block, 9)
    clen = U32.unpack_from(block, 37)[0]
    compression = block[41 : 41 + clen].decode()
    rpos = 41 + clen
    rlen = struct.unpack_from("<Q", block, rpos)[0]
    if compression == "":  # the records in place (the block stays alive with the frames)
        buf = np.frombuffer(block, dtype=np.uint8, count=rlen, offset=rpos + 8)
    else:
        raw = _decompress(compression, block[rpos + 8 : rpos + 8 + rlen], usize)
        buf = np.frombuffer(raw, dtype=np.uint8)
    per_topic: dict[str, list[tuple[int, NDArray[Any]]]] = {}
    seen: dict[int, int] = {}
    for cid, at in ci.message_index_offsets.items():
        if cid not in want:
            continue
        p = at - base
        op, length = _MCAP_RECORD.unpack_from(block, p)
        ch, nbytes = struct.unpack_from("<HI", block, p + 9)
        if op != 0x07 or ch != cid or nbytes % 16 or 15 + nbytes > 9 + length:
            raise ValueError(f"no message index record for channel {cid} at offset {at}")
        entries = np.frombuffer(block, dtype=_INDEX_ENTRY, count=nbytes // 16, offset=p + 15)
        per_topic.setdefault(want[cid], []).append((cid, entries))
        seen[cid] = len(entries)
    out: dict[str, tuple[Ints, Ints, Ints]] = {}
    for topic, parts in per_topic.items():
        offs = np.concatenate([e["off"] for _, e in parts]).astype(np.int64)
        cids = np.concatenate([np.full(len(e), c, dtype=np.int64) for c, e in parts])
        order = np.argsort(offs, kind="stable")
        t = np.concatenate([e["t"] for _, e in parts]).astype(np.int64)[order]
        out[topic] = (t, offs[order], cids[order])
    return buf, out, seen


def _locate(
    buf: NDArray[np.uint8], t: Ints, offs: Ints, cids: Ints, ends: Ints
) -> tuple[Ints, Ints, Ints]:
    """(log times, data offsets, data lengths) of the Message records at ``offs`` (MCAP spec:
    opcode 0x05, u64 length, channel id u16, sequence u32, log time u64, publish time u64, data),
    each inside its chunk (``ends``); the log time is the record's own."""
    del t  # the index's copy of the log time
    if offs.size and bool(((offs < 0) | (offs + 31 > ends)).any()):
        raise ValueError("a message index points outside its chunk")
    ops = buf[offs]
    lens = gather(buf, offs + 1, "<u8").astype(np.int64)
    chans = gather(buf, offs + 9, "<u2").astype(np.int64)
    if bool((ops != 0x05).any() or (chans != cids).any() or (lens < 22).any()):
        raise ValueError("a message index does not point at its channel's message records")
    if bool((offs + 9 + lens > ends).any()):
        raise ValueError("a chunk ends inside a message record")
    return gather(buf, offs + 15, "<u8").astype(np.int64), offs + 31, lens - 22


def _mcap_chunk_batches(path: Path, names: set[str], size: int) -> Iterator[tuple[str, RawFrames]]:
    """Raw messages of an indexed MCAP file straight from the chunks that hold a wanted channel
    (one read per chunk: the chunk and its message indexes, which follow it), located with numpy
    (:func:`_chunk_messages`). Counts are checked against the summary."""
    from mcap.reader import make_reader

    with path.open("rb") as fh:
        summary = make_reader(fh).get_summary()
        if summary is None or summary.statistics is None:
            raise ValueError("MCAP file has no summary statistics")
        want = {cid: ch.topic for cid, ch in summary.channels.items() if ch.topic in names}
        expected = {cid: summary.statistics.channel_message_counts.get(cid, 0) for cid in want}
        if sum(expected.values()) and not summary.chunk_indexes:
            raise ValueError("MCAP messages are not chunked; cannot read them by chunk")
        seen = dict.fromkeys(want, 0)
        batcher = Batcher(size, _locate)
        for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            if not set(ci.message_index_offsets) & set(want):
                continue
            fh.seek(ci.chunk_start_offset)
            block = fh.read(ci.chunk_length + ci.message_index_length)
            buf, found, counts = _chunk_messages(block, ci, want)
            del block
            for cid, k in counts.items():
                seen[cid] += k
            yield from batcher.add(buf, found)
    if seen != expected:
        raise ValueError(f"chunks hold {seen} messages per channel, the summary claims {expected}")
    yield from batcher.flush()
