"""ROS 1 bags at chunk level: message records cut from decompressed chunks at rosbags' index."""

from __future__ import annotations

import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.sources.ros._base import U32
from gaitdata.sources.ros._frames import Batcher, RawFrames, gather

__all__ = ["Ros1Index", "normalize_topic", "read_ros1_index", "ros1_batches", "ros1_index_batches"]

_OP_MSGDATA = b"op=\x02"


def ros1_batches(reader: Any, names: set[str], size: int) -> Iterator[tuple[str, RawFrames]]:
    """Raw messages of a ROS 1 bag straight from its chunks, through rosbags' own index.

    rosbags' ``Reader.messages`` parses every record header with its generic ``Header`` class
    (~20 us per message); here each chunk is decompressed once and the message records are found at
    the index offsets: record = uint32 header length, header (must hold ``op=0x02``), uint32 data
    length, data. Anything unexpected at an offset (a connection record first) goes through the
    generic parse. Yields per-topic pieces of at most ``size`` messages, in chunk order.
    """
    from rosbags.rosbag1.reader import ReaderError, read_bytes

    conns = [c for c in reader.connections if c.topic in names]
    if not conns:
        return
    cid_topic = {c.id: c.topic for c in conns}
    time_l: list[int] = []
    chunk_l: list[int] = []
    off_l: list[int] = []
    cid_l: list[int] = []
    for c in conns:
        for e in reader.indexes[c.id]:
            time_l.append(e.time)
            chunk_l.append(e.chunk_pos)
            off_l.append(e.offset)
            cid_l.append(c.id)
    chunk_a = np.asarray(chunk_l, dtype=np.int64)
    order = np.lexsort((np.asarray(off_l, dtype=np.int64), chunk_a))
    times = np.asarray(time_l, dtype=np.int64)[order]
    chunk_a = chunk_a[order]
    offs = np.asarray(off_l, dtype=np.int64)[order]
    cids = np.asarray(cid_l, dtype=np.int64)[order]
    del time_l, chunk_l, off_l, cid_l
    bounds = np.flatnonzero(np.diff(chunk_a)) + 1
    starts = np.r_[0, bounds]
    ends = np.r_[bounds, len(chunk_a)]
    pending: dict[str, tuple[list[int], list[bytes]]] = {
        t: ([], []) for t in set(cid_topic.values())
    }
    u32 = U32
    for lo, hi in zip(starts.tolist(), ends.tolist(), strict=True):
        if lo == hi:
            continue
        chunk = reader.chunks[int(chunk_a[lo])]
        reader.bio.seek(chunk.datapos)
        raw = chunk.decompressor(read_bytes(reader.bio, chunk.datasize))
        # Python ints once per chunk: numpy scalar indexing per message is the hot path's cost
        c_offs, c_times = offs[lo:hi].tolist(), times[lo:hi].tolist()
        c_topics = [cid_topic[c] for c in cids[lo:hi].tolist()]
        for k in range(hi - lo):
            off = c_offs[k]
            hlen = u32.unpack_from(raw, off)[0]
            hstart = off + 4
            if raw.find(_OP_MSGDATA, hstart, hstart + hlen) < 0:
                off = _skip_to_msgdata(raw, off)
                hlen = u32.unpack_from(raw, off)[0]
                hstart = off + 4
            dpos = hstart + hlen
            dlen = u32.unpack_from(raw, dpos)[0]
            if dpos + 4 + dlen > len(raw):
                raise ReaderError("message record runs past the end of its chunk")
            topic = c_topics[k]
            t_list, r_list = pending[topic]
            t_list.append(c_times[k])
            r_list.append(raw[dpos + 4 : dpos + 4 + dlen])
            if len(r_list) >= size:
                yield topic, RawFrames.from_raws(t_list, r_list)
                pending[topic] = ([], [])
    for topic, (t_list, r_list) in pending.items():
        if r_list:
            yield topic, RawFrames.from_raws(t_list, r_list)


def _skip_to_msgdata(raw: bytes | memoryview, off: int) -> int:
    """From a record offset, skip connection records to the next message-data record."""
    from rosbags.rosbag1.reader import ReaderError

    for _ in range(64):
        hlen = U32.unpack_from(raw, off)[0]
        header = bytes(raw[off + 4 : off + 4 + hlen])
        if _OP_MSGDATA in header:
            return off
        if b"op=\x07" not in header:
            raise ReaderError("expected a message data record at an index offset")
        dlen = U32.unpack_from(raw, off + 4 + hlen)[0]
        off = off + 8 + hlen + dlen
    raise ReaderError("expected a message data record at an index offset")


# ---------------------------------------------------------------------- the index read directly
_OP_FIELD = b"\x04\x00\x00\x00op=\x02"
Ints = NDArray[np.int64]
_IDX = np.dtype([("sec", "<u4"), ("nsec", "<u4"), ("off", "<u4")])


@dataclass
class Ros1Conn:
    """One connection record of the bag's index section."""

    id: int
    topic: str
    msgtype: str
    definition: str


@dataclass
class Ros1Chunk:
    """One chunk: file offset of its record, end of its index data, messages per connection."""

    pos: int
    end: int
    counts: dict[int, int]


@dataclass
class Ros1Index:
    """The bag's connections and chunks, from its index section (ROS bag format 2.0)."""

    connections: list[Ros1Conn] = field(default_factory=list)
    chunks: list[Ros1Chunk] = field(default_factory=list)


def _fields(raw: bytes) -> dict[str, bytes]:
    """A record header: ``uint32 length, name=value`` fields."""
    out: dict[str, bytes] = {}
    pos = 0
    while pos < len(raw):
        n = U32.unpack_from(raw, pos)[0]
        name, sep, value = raw[pos + 4 : pos + 4 + n].partition(b"=")
        if not sep or pos + 4 + n > len(raw):
            raise ValueError("malformed record header")
        out[name.decode()] = value
        pos += 4 + n
    return out


def _record(buf: bytes, pos: int) -> tuple[dict[str, bytes], int, int]:
    """(header fields, data start, data end) of the record at ``pos``."""
    hlen = U32.unpack_from(buf, pos)[0]
    header = _fields(buf[pos + 4 : pos + 4 + hlen])
    dstart = pos + 8 + hlen
    dlen = U32.unpack_from(buf, dstart - 4)[0]
    if dstart + dlen > len(buf):
        raise ValueError("record runs past the end of its block")
    return header, dstart, dstart + dlen


def normalize_topic(name: str) -> str:
    """A topic name as ``rosbags.rosbag1.reader.normalize`` writes it (one leading ``/`` kept,
    empty parts dropped): here so that the index path does not import the rosbags reader, its
    writer and lz4 (issue 31)."""
    return ("/" if name[:1] == "/" else "") + "/".join(x for x in name.split("/") if x)


def read_ros1_index(path: Path) -> Ros1Index | None:
    """Connections and chunk infos of an indexed, unencrypted ROS 1 bag (one read of the index
    section at ``index_pos``, no per-message index objects), or None for anything else (the
    rosbags reader then opens the file and explains what is wrong with it)."""
    from rosbags.typesys.msg import normalize_msgtype

    try:
        with path.open("rb") as fh:
            if fh.read(13) != b"#ROSBAG V2.0\n":
                return None
            head = fh.read(4096 + 64)
            header, _, _ = _record(head, 0)
            if header.get("op") != b"\x03" or header.get("encryptor"):
                return None
            index_pos = struct.unpack("<Q", header["index_pos"])[0]
            n_conns = U32.unpack(header["conn_count"])[0]
            n_chunks = U32.unpack(header["chunk_count"])[0]
            if index_pos == 0 or n_chunks == 0:
                return None  # unindexed; or no messages (rosbags then lists no connections)
            fh.seek(index_pos)
            tail = fh.read()
        idx = Ros1Index()
        pos = 0
        for _ in range(n_conns):
            h, ds, de = _record(tail, pos)
            if h.get("op") != b"\x07":
                return None
            d = _fields(tail[ds:de])
            idx.connections.append(
                Ros1Conn(
                    U32.unpack(h["conn"])[0],
                    normalize_topic(h["topic"].decode()),
                    normalize_msgtype(d["type"].decode()),
                    d["message_definition"].decode(),
                )
            )
            pos = de
        starts: list[tuple[int, dict[int, int]]] = []
        for _ in range(n_chunks):
            h, ds, de = _record(tail, pos)
            if h.get("op") != b"\x06" or U32.unpack(h["ver"])[0] != 1:
                return None
            k = U32.unpack(h["count"])[0]
            pairs = np.frombuffer(tail, dtype="<u4", count=2 * k, offset=ds).reshape(k, 2)
            starts.append(
                (
                    struct.unpack("<Q", h["chunk_pos"])[0],
                    dict(zip(pairs[:, 0].tolist(), pairs[:, 1].tolist(), strict=True)),
                )
            )
            pos = de
    except (OSError, ValueError, KeyError, IndexError, struct.error, UnicodeDecodeError):
        return None
    starts.sort(key=lambda c: c[0])
    ends = [p for p, _ in starts[1:]] + [index_pos]
    idx.chunks = [Ros1Chunk(p, e, c) for (p, c), e in zip(starts, ends, strict=True)]
    return idx


def _chunk_messages(
    block: bytes, n_index: int, want: dict[int, str]
) -> tuple[NDArray[np.uint8], dict[str, tuple[Ints, Ints, Ints]]]:
    """Decompress one chunk (``block`` = chunk record + its index data records); per wanted topic
    the index entries of its messages (log times, record offsets in the chunk, connection ids), in
    offset order."""
    from rosbags.rosbag1.reader import ReaderError, decompressors

    h, ds, de = _record(block, 0)
    if h.get("op") != b"\x05":
        raise ReaderError("expected a chunk record at a chunk info's position")
    comp = h.get("compression", b"").decode()
    if comp not in decompressors:
        raise ReaderError(f"Compression {comp!r} is not supported.")
    by_topic: dict[str, list[tuple[int, NDArray[Any]]]] = {}
    pos = de
    for _ in range(n_index):
        ih, ids, ide = _record(block, pos)
        if ih.get("op") != b"\x04" or U32.unpack(ih["ver"])[0] != 1:
            raise ReaderError("expected an index data record after a chunk")
        conn = U32.unpack(ih["conn"])[0]
        count = U32.unpack(ih["count"])[0]
        if ide - ids != 12 * count:
            raise ReaderError("index data record size does not match its count")
        if conn in want and count:
            entries = np.frombuffer(block, dtype=_IDX, count=count, offset=ids)
            by_topic.setdefault(want[conn], []).append((conn, entries))
        pos = ide
    if comp == "none":  # the records in place (the block stays alive with the frames)
        buf = np.frombuffer(block, dtype=np.uint8, count=de - ds, offset=ds)
    else:
        buf = np.frombuffer(decompressors[comp](block[ds:de]), dtype=np.uint8)
    out: dict[str, tuple[Ints, Ints, Ints]] = {}
    for topic, parts in by_topic.items():
        entries = np.concatenate([e for _, e in parts])
        conns = np.concatenate([np.full(len(e), c, dtype=np.int64) for c, e in parts])
        offs = entries["off"].astype(np.int64)
        order = np.argsort(offs, kind="stable")
        t = entries["sec"].astype(np.int64)[order] * 1_000_000_000 + entries["nsec"][order]
        out[topic] = (t, offs[order], conns[order])
    return buf, out


def _locate(
    buf: NDArray[np.uint8], t: Ints, offs: Ints, conns: Ints, ends: Ints
) -> tuple[Ints, Ints, Ints]:
    """(log times, data offsets, data lengths) of the message data records at ``offs`` (index
    offsets; each record must end by ``ends``, its chunk's end). Records whose header is the usual
    3-field one (``op=0x02``, ``conn``, ``time``) at the same place as in the first such record are
    located with numpy; the others (a connection record first, another field order) one by one."""
    from rosbags.rosbag1.reader import ReaderError

    if offs.size and bool((offs + 4 > ends).any()):
        raise ReaderError("index offset outside its chunk")
    hlen = gather(buf, offs, "<u4").astype(np.int64)
    good = np.zeros(offs.size, dtype=bool)
    op_at = conn_at = h0 = -1
    for k in range(min(offs.size, 16)):  # the template: the first plain message data record
        first, h0 = int(offs[k]), int(hlen[k])
        if first + 8 + h0 > int(ends[k]):
            break
        header = buf[first + 4 : first + 4 + h0].tobytes()
        op_at, conn_at = header.find(_OP_FIELD), header.find(b"\x09\x00\x00\x00conn=")
        if op_at >= 0 and conn_at >= 0:
            break
    if op_at >= 0 and conn_at >= 0:
        good = (hlen == h0) & (offs + 4 + h0 + 4 <= ends)
        w = len(_OP_FIELD)
        rows = np.flatnonzero(good)
        win = np.lib.stride_tricks.as_strided(buf, shape=(buf.shape[0] - w + 1, w), strides=(1, 1))
        good[rows] = (win[offs[rows] + 4 + op_at] == np.frombuffer(_OP_FIELD, np.uint8)).all(1)
        rows = np.flatnonzero(good)
        good[rows] = gather(buf, offs[rows] + 4 + conn_at + 9, "<u4") == conns[rows]
    dpos = offs + 4 + hlen
    for k in np.flatnonzero(~good).tolist():
        chunk = buf[: int(ends[k])].data
        off = _skip_to_msgdata(chunk, int(offs[k]))
        dpos[k] = off + 4 + U32.unpack_from(chunk, off)[0]
    if dpos.size and bool((dpos + 4 > ends).any()):
        raise ReaderError("message record runs past the end of its chunk")
    size = gather(buf, dpos, "<u4").astype(np.int64)
    start = dpos + 4
    if start.size and bool((start + size > ends).any()):
        raise ReaderError("message record runs past the end of its chunk")
    return t, start, size


def ros1_index_batches(
    path: Path, index: Ros1Index, names: set[str], size: int
) -> Iterator[tuple[str, RawFrames]]:
    """Raw messages of ``names`` from the chunks that hold any of them (one read per chunk: the
    chunk and its index data; chunks without a wanted connection are not read). Consecutive chunks
    are decoded as one buffer (:class:`Batcher`); per-topic pieces hold at most ``size`` messages,
    in file order."""
    want = {c.id: c.topic for c in index.connections if c.topic in names}
    if not want:
        return
    chunks = [c for c in index.chunks if any(c.counts.get(k, 0) for k in want)]
    batcher = Batcher(size, _locate)
    with path.open("rb") as fh:
        for ch in chunks:
            fh.seek(ch.pos)
            block = fh.read(ch.end - ch.pos)
            buf, found = _chunk_messages(block, len(ch.counts), want)
            del block
            yield from batcher.add(buf, found)
    yield from batcher.flush()
