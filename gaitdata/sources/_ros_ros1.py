"""ROS 1 bags at chunk level: message records cut from decompressed chunks at rosbags' index."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

from gaitdata.sources._ros_base import U32

__all__ = ["ros1_batches"]

_OP_MSGDATA = b"op=\x02"


def ros1_batches(
    reader: Any, names: set[str], size: int
) -> Iterator[tuple[str, list[int], list[bytes]]]:
    """Raw messages of a ROS 1 bag straight from its chunks, through rosbags' own index.

    rosbags' ``Reader.messages`` parses every record header with its generic ``Header`` class
    (~20 us per message); here each chunk is decompressed once and the message records are found at
    the index offsets: record = uint32 header length, header (must hold ``op=0x02``), uint32 data
    length, data. Anything unexpected at an offset (a connection record first) goes through the
    generic parse. Yields per-topic pieces of at most ``size`` messages, in chunk order.
    """
    import numpy as np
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
                yield topic, t_list, r_list
                pending[topic] = ([], [])
    for topic, (t_list, r_list) in pending.items():
        if r_list:
            yield topic, t_list, r_list


def _skip_to_msgdata(raw: bytes, off: int) -> int:
    """From a record offset, skip connection records to the next message-data record."""
    from rosbags.rosbag1.reader import ReaderError

    for _ in range(64):
        hlen = U32.unpack_from(raw, off)[0]
        header = raw[off + 4 : off + 4 + hlen]
        if _OP_MSGDATA in header:
            return off
        if b"op=\x07" not in header:
            raise ReaderError("expected a message data record at an index offset")
        dlen = U32.unpack_from(raw, off + 4 + hlen)[0]
        off = off + 8 + hlen + dlen
    raise ReaderError("expected a message data record at an index offset")
