"""Truncated ROS 1 bags: tell a cut-off recording from a damaged one, and salvage its chunks.

A ROS 1 bag (format 2.0) is ``#ROSBAG V2.0\\n``, a bag-header record whose ``index_pos`` points to
the index section written when the recording is closed, then chunk records (``op`` 0x05, each
holding its own connection records ``op`` 0x07 and message records ``op`` 0x02, possibly lz4 or
bz2 compressed), each followed by index records (``op`` 0x04), then the index. A recording cut
off by a crash or a full disk has ``index_pos`` 0 (never updated) or pointing past the end.

:func:`truncation` says whether that is the case; :func:`salvage_ros1` scans the records from the
start, keeps every complete chunk (connections and messages) and reports what the cut-off chunk
held, as far as it can be decoded (at least that many messages and their time span were lost).
Every record is ``u32 header length, header (u32-length-prefixed name=value fields), u32 data
length, data``.
"""

from __future__ import annotations

import bz2
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from gaitdata.sources.ros._base import Backend, TopicMeta, fail

__all__ = ["Salvaged", "salvage_ros1", "salvaged_backend", "truncation"]

MAGIC = b"#ROSBAG V2.0\n"
_U32 = struct.Struct("<I")
_OP_MSG, _OP_HEADER, _OP_CHUNK, _OP_CONN = 0x02, 0x03, 0x05, 0x07


def _fields(h: bytes) -> dict[str, bytes]:
    out: dict[str, bytes] = {}
    i = 0
    while i + 4 <= len(h):
        (n,) = _U32.unpack_from(h, i)
        kv = h[i + 4 : i + 4 + n]
        if len(kv) < n or b"=" not in kv:
            raise ValueError("malformed record header")
        k, v = kv.split(b"=", 1)
        out[k.decode(errors="replace")] = v
        i += 4 + n
    return out


def _records(
    buf: bytes, start: int
) -> Iterator[tuple[int, dict[str, bytes], bytes, bool, int]]:
    """``(offset, header fields, data, complete, end offset)`` per record; the last may be
    incomplete."""
    pos = start
    while pos + 4 <= len(buf):
        (hl,) = _U32.unpack_from(buf, pos)
        if pos + 8 + hl > len(buf):
            return
        try:
            hdr = _fields(buf[pos + 4 : pos + 4 + hl])
        except ValueError:
            return
        (dl,) = _U32.unpack_from(buf, pos + 4 + hl)
        end = pos + 8 + hl + dl
        yield pos, hdr, buf[pos + 8 + hl : end], end <= len(buf), end
        if end > len(buf):
            return
        pos = end


def truncation(path: Path) -> str | None:
    """Why ``path`` looks like a recording cut off before it was closed, or ``None``."""
    try:
        with path.open("rb") as fh:
            head = fh.read(8192)
        size = path.stat().st_size
    except OSError:
        return None
    if not head.startswith(MAGIC):
        return None
    for _pos, hdr, _data, _ok, _end in _records(head, len(MAGIC)):
        if hdr.get("op", b"\0")[:1] != bytes([_OP_HEADER]) or len(hdr.get("index_pos", b"")) != 8:
            return None
        (index_pos,) = struct.unpack("<Q", hdr["index_pos"])
        if index_pos == 0:
            return f"its index was never written (the recording was not closed; {size} bytes)"
        if index_pos >= size:
            return (
                f"it ends at byte {size}, before its index at byte {index_pos} (the recording was "
                "cut off: a crash or a full disk?)"
            )
        return _index_cut(path, index_pos, size)
    return None


def _index_cut(path: Path, index_pos: int, size: int) -> str | None:
    """Why the index section (from ``index_pos`` to the end) is cut short, or ``None``."""
    try:
        with path.open("rb") as fh:
            fh.seek(index_pos)
            tail = fh.read()
    except OSError:
        return None
    pos = 0
    cut = False
    while pos < len(tail):  # well-formed records up to one that runs past the end of the file
        if pos + 4 > len(tail):
            cut = True
            break
        (hl,) = _U32.unpack_from(tail, pos)
        if pos + 8 + hl > len(tail):
            cut = hl < 1 << 20  # a plausible header length cut by the end of the file
            break
        try:
            _fields(tail[pos + 4 : pos + 4 + hl])
        except ValueError:
            return None  # a malformed record: damaged, not cut
        (dl,) = _U32.unpack_from(tail, pos + 4 + hl)
        if pos + 8 + hl + dl > len(tail):
            cut = True
            break
        pos += 8 + hl + dl
    if cut:
        return (
            f"it ends at byte {size} inside its index (from byte {index_pos}; the copy or "
            "recording was cut off)"
        )
    return None


def _decompress(kind: str, data: bytes, size: int) -> tuple[bytes, bool]:
    """``(decompressed bytes, complete)``; a cut-off stream gives what it can."""
    if kind == "none":
        return data, len(data) >= size
    if kind == "bz2":
        d = bz2.BZ2Decompressor()
        try:
            out = d.decompress(data)
        except (OSError, ValueError):
            return b"", False
        return out, d.eof
    if kind == "lz4":
        import lz4.frame

        dec = lz4.frame.LZ4FrameDecompressor()
        try:
            out = dec.decompress(data)
        except RuntimeError:
            return b"", False
        return out, bool(dec.eof)
    return b"", False


@dataclass
class Salvaged:
    """What a scan kept and lost. Times are int ns (log time).

    ``lost``/``lost_span``: messages (and their time span) of a cut-off chunk, as far as they
    could be decoded; ``lost_bytes``: the recording bytes lost before the index (``None`` when
    unknown: a bag that was never closed does not say where its index would have been);
    ``index_only``: the cut fell inside the index, every message was kept. ``chunk_count``: the
    chunks the bag header lists (written when the bag is closed; ``None`` when it was never
    closed): when every one of them was kept, the bytes missing before the index are the index
    records that follow each chunk, not data.
    """

    chunks: int = 0
    messages: list[tuple[int, int, bytes]] = field(default_factory=list)  # (conn, t, raw)
    conns: dict[int, tuple[str, str, str]] = field(default_factory=dict)  # topic, type, def
    lost: int = 0
    lost_span: tuple[int, int] | None = None
    lost_bytes: int | None = None
    index_only: bool = False
    cut_chunk: bool = False
    kept_bytes: int = 0  # bytes of the complete chunk records (for a lost-duration estimate)
    chunk_count: int | None = None


def _scan_chunk(raw: bytes, out: Salvaged, keep: bool) -> list[int]:
    """Connections (always) and messages (kept, or counted as lost) of one chunk's records."""
    times: list[int] = []
    for _pos, hdr, data, ok, _end in _records(raw, 0):
        op = hdr.get("op", b"\0")[:1]
        if not ok:
            break
        if op == bytes([_OP_CONN]) and len(hdr.get("conn", b"")) == 4:
            try:
                inner = _fields(data)
            except ValueError:
                continue
            (cid,) = _U32.unpack(hdr["conn"])
            out.conns.setdefault(cid, (
                hdr.get("topic", b"").decode(errors="replace"),
                inner.get("type", b"").decode(errors="replace"),
                inner.get("message_definition", b"").decode(errors="replace"),
            ))
        elif op == bytes([_OP_MSG]) and len(hdr.get("conn", b"")) == 4 and len(
                hdr.get("time", b"")) == 8:
            (cid,) = _U32.unpack(hdr["conn"])
            sec, nsec = struct.unpack("<II", hdr["time"])
            t = sec * 1_000_000_000 + nsec
            times.append(t)
            if keep:
                out.messages.append((cid, t, bytes(data)))
    return times


def salvage_ros1(path: Path) -> Salvaged:
    """Scan ``path`` record by record; keep every complete chunk (see the module docstring)."""
    buf = path.read_bytes()
    out = Salvaged()
    if not buf.startswith(MAGIC):
        return out
    index_pos = 0
    end = len(MAGIC)  # the end of the last complete record
    for pos, hdr, data, ok, rec_end in _records(buf, len(MAGIC)):
        op = hdr.get("op", b"\0")[:1]
        if op == bytes([_OP_HEADER]) and len(hdr.get("index_pos", b"")) == 8:
            (index_pos,) = struct.unpack("<Q", hdr["index_pos"])
            if index_pos and len(hdr.get("chunk_count", b"")) == 4:
                (out.chunk_count,) = _U32.unpack(hdr["chunk_count"])
        elif op == bytes([_OP_CONN]) and ok and len(hdr.get("conn", b"")) == 4:
            try:
                inner = _fields(data)
                (cid,) = _U32.unpack(hdr["conn"])
                out.conns.setdefault(cid, (
                    hdr.get("topic", b"").decode(errors="replace"),
                    inner.get("type", b"").decode(errors="replace"),
                    inner.get("message_definition", b"").decode(errors="replace"),
                ))
            except (ValueError, struct.error):
                pass
        elif op == bytes([_OP_CHUNK]):
            kind = hdr.get("compression", b"none").decode(errors="replace")
            size = _U32.unpack(hdr["size"])[0] if len(hdr.get("size", b"")) == 4 else 0
            raw, complete = _decompress(kind, data, size)
            complete = complete and ok and len(raw) == size
            times = _scan_chunk(raw, out, keep=complete)
            if not complete:
                out.cut_chunk = True
                out.lost += len(times)
                if times:
                    out.lost_span = (min(times), max(times))
                break
            out.chunks += 1
            out.kept_bytes += rec_end - pos
        elif op == b"\x04" and ok:  # index records of the kept chunks: part of the data rate
            out.kept_bytes += rec_end - pos
        if not ok:
            break
        end = rec_end
    if 0 < index_pos <= end:
        out.index_only = out.lost == 0
    elif index_pos > end:
        out.lost_bytes = index_pos - end
    return out


def salvaged_backend(path: Path, why: str | None) -> Backend:
    """A :class:`Backend` over the complete chunks of ``path``, with a warning of what was lost;
    raises :class:`SourceError` when no complete chunk is left."""
    s = salvage_ros1(path)
    if not s.messages:
        raise fail(path, "cannot read ROS 1 bag and nothing could be salvaged: no complete chunk"
                   + (f" ({why})" if why else ""))
    topics: dict[str, TopicMeta] = {}
    conn_topic: dict[int, str] = {}
    for cid, (topic, mtype, definition) in s.conns.items():
        msgtype = mtype if "/msg/" in mtype or mtype.count("/") != 1 else mtype.replace(
            "/", "/msg/")
        meta = topics.setdefault(topic, TopicMeta(topic, msgtype, 0, "ros1"))
        if ("msg", definition) not in meta.definitions:
            meta.definitions.append(("msg", definition))
        conn_topic[cid] = topic
    for cid, _t, _raw in s.messages:
        if cid in conn_topic:
            topics[conn_topic[cid]].count += 1
    kept_t = [t for _c, t, _r in s.messages]
    first, last = min(kept_t), max(kept_t)
    kept = f"{len(s.messages)} messages, t = {first / 1e9:.3f} to {last / 1e9:.3f} s"
    every_chunk = (s.chunk_count is not None and not s.cut_chunk
                   and s.chunks >= s.chunk_count)
    if s.index_only:
        lost = "no message was lost (only the index was cut off)"
    elif every_chunk:
        lost = (f"every message was recovered: all {s.chunk_count} chunk(s) the bag header "
                f"lists are complete; no recorded data was lost, only index bytes "
                f"({s.lost_bytes} byte(s) of the per-chunk index records and the index)")
    else:
        parts = []
        if s.lost:
            span = ""
            if s.lost_span is not None:
                span = (f", t = {s.lost_span[0] / 1e9:.3f} to {s.lost_span[1] / 1e9:.3f} s "
                        f"({(s.lost_span[1] - last) / 1e9:.3f} s after the last kept message)")
            parts.append(f"at least {s.lost} message(s) of the cut-off chunk{span}")
        elif s.cut_chunk:
            parts.append("the cut-off chunk (too little of it left to count its messages)")
        if s.lost_bytes is not None:
            est = ""
            if s.kept_bytes and last > first:  # at the data rate of what was kept
                lost_s = s.lost_bytes / s.kept_bytes * (last - first) / 1e9
                est = f" (≈ {lost_s:.1f} s of recording)"
            of = (f" in {s.chunk_count - s.chunks} of the {s.chunk_count} chunk(s) the bag "
                  "header lists" if s.chunk_count is not None and s.chunk_count > s.chunks
                  else "")
            parts.append(f"{s.lost_bytes} bytes of recorded chunks and their index "
                         f"records{of}{est}")
        else:
            parts.append("the bag was never closed: how long it went on is unknown")
        lost = "lost " + "; ".join(parts)
    warning = (
        f"{path}: salvaged {kept} from {s.chunks} complete chunk(s) of a truncated bag; {lost}"
    )

    def iterate(names: set[str]) -> Iterator[tuple[str, int, bytes]]:
        for cid, t, raw in s.messages:
            topic = conn_topic.get(cid)
            if topic in names:
                yield topic, t, raw

    return Backend(path, "ros1", topics, iterate, lambda: None, [warning])
