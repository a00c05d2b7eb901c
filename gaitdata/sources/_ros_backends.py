"""Raw-message access to ROS 1 bags, ROS 2 bags (sqlite3, mcap) and plain MCAP files.

A backend lists the file's topics (:class:`TopicMeta`) and yields ``(topic, t_log_ns, raw bytes)``
for the topics asked for, without deserialising anything. Readers:

* ROS 1 ``.bag``: ``rosbags.rosbag1.Reader`` (uncompressed, lz4 and bz2 chunks);
* ROS 2 bag folders: their storage files are opened directly with ``rosbags.rosbag2.Reader`` (bare
  ``.db3`` / ``.mcap``), so a ``metadata.yaml`` whose QoS or counts disagree with the storage cannot
  hide the messages; file-compressed folders go through the folder reader;
* plain MCAP that is not a ros2/cdr file (ros1msg, json encodings, other profiles) and salvage of
  truncated MCAP: the ``mcap`` package.
"""

from __future__ import annotations

import contextlib
import operator
import shutil
import sqlite3
import struct
import tempfile
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gaitdata.errors import SourceError

__all__ = ["Backend", "TopicMeta", "open_backend"]

_U32 = struct.Struct("<I")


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
    #: optional fast path: ``batches(names, size)`` yields ``(topic, log times, raw messages)``
    #: pieces of at most ``size`` messages without a per-message Python loop
    batches: Callable[[set[str], int], Iterator[tuple[str, list[int], list[bytes]]]] | None = None


def _fail(path: Path, what: str, err: BaseException | None = None) -> SourceError:
    if err is None:
        detail = ""
    else:
        detail = f": {err}" if str(err) else f": {type(err).__name__} in the file's records"
    return SourceError(f"{path}: {what}{detail}")


def _rosbags_errors() -> tuple[type[BaseException], ...]:
    from rosbags.rosbag1 import ReaderError as R1Error
    from rosbags.rosbag2 import ReaderError as R2Error

    return (
        R1Error,
        R2Error,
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
        *_library_errors(),
    )


def _library_errors() -> tuple[type[BaseException], ...]:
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


def _merge_topics(conns: Iterable[Any], wire: str) -> dict[str, TopicMeta]:
    from rosbags.interfaces import MessageDefinitionFormat

    fmt = {MessageDefinitionFormat.MSG: "msg", MessageDefinitionFormat.IDL: "idl"}
    topics: dict[str, TopicMeta] = {}
    for c in conns:
        meta = topics.setdefault(c.topic, TopicMeta(c.topic, c.msgtype, 0, wire))
        meta.count = -1 if meta.count < 0 or c.msgcount < 0 else meta.count + int(c.msgcount)
        d = (fmt.get(c.msgdef.format, "none"), c.msgdef.data)
        if d not in meta.definitions:
            meta.definitions.append(d)
    return topics


def _rosbags_backend(path: Path, readers: list[Any], fmt: str, wire: str) -> Backend:
    errors = _rosbags_errors()
    conns = [c for r in readers for c in r.connections]
    topics = _merge_topics(conns, wire)

    def iterate(names: set[str]) -> Iterator[tuple[str, int, bytes]]:
        for r in readers:
            want = [c for c in r.connections if c.topic in names]
            if not want:
                continue
            try:
                for c, t, raw in r.messages(connections=want):
                    yield c.topic, t, raw
            except errors as err:
                raise _fail(path, "cannot read messages (file truncated or damaged?)", err) from err

    def close() -> None:
        for r in readers:
            with contextlib.suppress(Exception):  # a half-open reader must not mask errors
                r.close()

    batches = None
    if fmt == "ros1" and len(readers) == 1 and hasattr(readers[0], "indexes"):

        def batches(names: set[str], size: int) -> Iterator[tuple[str, list[int], list[bytes]]]:
            try:
                yield from _ros1_batches(readers[0], names, size)
            except errors as err:
                raise _fail(path, "cannot read messages (file truncated or damaged?)", err) from err

    if readers and all(isinstance(r, _SqliteStorage) for r in readers):

        def batches(names: set[str], size: int) -> Iterator[tuple[str, list[int], list[bytes]]]:
            for r in readers:
                ids = {c.id: c.topic for c in r.connections if c.topic in names}
                if ids:
                    for cid, t, raw in r.batches(set(ids), size):
                        yield ids[cid], t, raw

    return Backend(path, fmt, topics, iterate, close, batches=batches)


_OP_MSGDATA = b"op=\x02"


def _ros1_batches(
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
    u32 = _U32
    for lo, hi in zip(starts.tolist(), ends.tolist(), strict=True):
        if lo == hi:
            continue
        chunk = reader.chunks[int(chunk_a[lo])]
        reader.bio.seek(chunk.datapos)
        raw = chunk.decompressor(read_bytes(reader.bio, chunk.datasize))
        for k in range(lo, hi):
            off = int(offs[k])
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
            topic = cid_topic[int(cids[k])]
            t_list, r_list = pending[topic]
            t_list.append(int(times[k]))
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
        hlen = _U32.unpack_from(raw, off)[0]
        header = raw[off + 4 : off + 4 + hlen]
        if _OP_MSGDATA in header:
            return off
        if b"op=\x07" not in header:
            raise ReaderError("expected a message data record at an index offset")
        dlen = _U32.unpack_from(raw, off + 4 + hlen)[0]
        off = off + 8 + hlen + dlen
    raise ReaderError("expected a message data record at an index offset")


def _open_rosbags(cls: Any, p: Path, shown: Path) -> Any:
    errors = _rosbags_errors()
    try:
        r = cls(p)
        r.open()
    except errors as err:
        text = str(err)
        if "seems to be empty" in text or (p.is_file() and p.stat().st_size == 0):
            raise _fail(
                shown, "empty file (0 bytes); expected a ROS bag or MCAP recording"
            ) from err
        if "index looks damaged" in text.lower():
            raise _fail(
                shown, f"cannot read ROS 1 bag: {text}; the file was edited or damaged"
            ) from err
        raise _fail(shown, "cannot open recording (truncated or damaged?)", err) from err
    return r


def _ros1(path: Path) -> Backend:
    from rosbags.rosbag1 import Reader

    return _rosbags_backend(path, [_open_rosbags(Reader, path, path)], "ros1", "ros1")


def _storage_files(folder: Path) -> tuple[list[Path], int, str | None]:
    """Storage files, claimed message count and compression mode from a folder's metadata.yaml."""
    from ruamel.yaml import YAML
    from ruamel.yaml.error import YAMLError

    yml = folder / "metadata.yaml"
    try:
        doc = YAML(typ="safe").load(yml.read_text())
        info = doc["rosbag2_bagfile_information"]
        names = [Path(str(x)).name for x in info.get("relative_file_paths", [])]
        claimed = int(info.get("message_count", 0))
        mode = info.get("compression_mode") or None
    except (OSError, YAMLError, KeyError, TypeError, ValueError, AttributeError) as err:
        raise _fail(yml, "cannot read ROS 2 bag metadata", err) from err
    files = [folder / n for n in names]
    if missing := [str(f) for f in files if not f.exists()]:
        raise _fail(
            folder, f"storage files listed in metadata.yaml are missing: {', '.join(missing)}"
        )
    if not files:
        files = sorted([*folder.glob("*.db3"), *folder.glob("*.mcap")])
    return files, claimed, (str(mode) if mode else None)


def _ros2_folder(path: Path, *, salvage: bool) -> Backend:
    from rosbags.rosbag2 import Reader

    if not (path / "metadata.yaml").exists():
        files = sorted([*path.glob("*.db3"), *path.glob("*.mcap")])
        if not files:
            raise _fail(
                path, "not a ROS 2 bag folder: no metadata.yaml and no .db3/.mcap storage files"
            )
        backend = _bare_files(path, files, salvage=salvage)
        backend.warnings.append(
            f"{path}: no metadata.yaml (recording not closed cleanly?); read the storage files"
        )
        return backend
    files, claimed, mode = _storage_files(path)
    if mode is not None:
        # compressed bag: only the folder reader can decompress it
        return _rosbags_backend(path, [_open_rosbags(Reader, path, path)], "ros2", "cdr")
    backend = _bare_files(path, files, salvage=salvage)
    backend.claimed_count = claimed
    return backend


def _sqlite_wal(p: Path) -> Path | None:
    wal = p.with_name(p.name + "-wal")
    return wal if wal.exists() and wal.stat().st_size > 0 else None


def _recover_sqlite(p: Path, tmp: Path) -> Path:
    """Copy a crashed recording (db3 + its write-ahead log); sqlite replays the committed rows."""
    dst = tmp / p.name
    shutil.copyfile(p, dst)
    wal = _sqlite_wal(p)
    if wal is not None:
        shutil.copyfile(wal, tmp / wal.name)
    con = sqlite3.connect(dst)
    try:
        con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
        con.execute("PRAGMA journal_mode=DELETE")
    finally:
        con.close()
    return dst


def _bare_files(shown: Path, files: list[Path], *, salvage: bool) -> Backend:
    from rosbags.rosbag2 import Reader

    readers: list[Any] = []
    warnings: list[str] = []
    tmpdirs: list[tempfile.TemporaryDirectory[str]] = []
    mcap_plain: list[Path] = []
    try:
        for f in files:
            if f.suffix == ".db3" and _sqlite_wal(f) is not None:
                if not salvage:
                    raise _fail(
                        f,
                        "sqlite recording was not closed cleanly (its -wal file holds rows not "
                        "yet in the database); re-run with --salvage to recover every committed "
                        "row",
                    )
                tmp = tempfile.TemporaryDirectory(prefix="gaitdata-salvage-")
                tmpdirs.append(tmp)
                before = _count_rows(f)
                rec = _recover_sqlite(f, Path(tmp.name))
                after = _count_rows(rec)
                warnings.append(
                    f"{f}: salvaged a crashed sqlite recording: {after} committed messages "
                    f"({after - before} recovered from the write-ahead log)"
                )
                readers.append(_SqliteStorage(rec, f))
                continue
            if f.suffix == ".db3":
                readers.append(_SqliteStorage(f, f))
                continue
            if f.suffix == ".mcap" and not _is_ros2_mcap(f):
                mcap_plain.append(f)
                continue
            readers.append(_open_rosbags(Reader, f, f))
    except BaseException:
        for r in readers:
            r.close()
        for t in tmpdirs:
            t.cleanup()
        raise
    if mcap_plain:
        if readers or len(mcap_plain) > 1:
            for r in readers:
                r.close()
            raise _fail(
                shown, "mixes ROS 2 storage with non-ROS 2 MCAP files; ingest them separately"
            )
        return _mcap_backend(mcap_plain[0], salvage=salvage)
    backend = _rosbags_backend(shown, readers, "ros2", "cdr")
    backend.warnings.extend(warnings)
    if files and all(f.suffix == ".mcap" for f in files):
        backend.batches = _mcap_files_batches(files)
    inner_close = backend.close

    def close() -> None:
        inner_close()
        for t in tmpdirs:
            t.cleanup()

    backend.close = close
    return backend


class _SqliteStorage:
    """A rosbag2 sqlite3 storage file read with the stdlib (no per-topic COUNT at open, no ORDER BY:
    the reader sorts by time itself). Same ``connections`` / ``messages`` surface as rosbags'
    readers; ``msgcount`` is -1 (unknown until iterated)."""

    def __init__(self, path: Path, shown: Path) -> None:
        from rosbags.interfaces import (
            Connection,
            ConnectionExtRosbag2,
            MessageDefinition,
            MessageDefinitionFormat,
        )

        self.path = path
        try:
            self.db = sqlite3.connect(f"file:{path}?immutable=1", uri=True)
            tables = {
                r[0] for r in self.db.execute("SELECT name FROM sqlite_master WHERE type='table'")
            }
            if not {"messages", "topics"} <= tables:
                raise sqlite3.DatabaseError("the tables 'messages' and 'topics' are missing")
            defs: dict[str, tuple[str, str]] = {}
            if "message_definitions" in tables:
                for name, enc, text in self.db.execute(
                    "SELECT topic_type, encoding, encoded_message_definition "
                    "FROM message_definitions"
                ):
                    defs[name] = (enc, text)
            rows = self.db.execute(
                "SELECT id, name, type, serialization_format FROM topics ORDER BY id"
            ).fetchall()
        except sqlite3.Error as err:
            raise _fail(
                shown, "not a readable rosbag2 sqlite3 database (truncated or damaged?)", err
            ) from err
        fmt = {"ros2msg": MessageDefinitionFormat.MSG, "ros2idl": MessageDefinitionFormat.IDL}
        self.connections = []
        for cid, topic, msgtype, serfmt in rows:
            enc, text = defs.get(msgtype, ("", ""))
            mdef = MessageDefinition(
                fmt.get(enc, MessageDefinitionFormat.NONE), text if enc in fmt else ""
            )
            self.connections.append(
                Connection(
                    int(cid), topic, msgtype, mdef, "", -1, ConnectionExtRosbag2(serfmt, []), self
                )
            )
        if bad := sorted({str(r[3]) for r in rows} - {"cdr"}):
            self.close()
            raise _fail(shown, f"serialization format {', '.join(bad)} is not supported (cdr is)")

    def messages(self, connections: Iterable[Any] = ()) -> Iterator[tuple[Any, int, bytes]]:
        by_id = {c.id: c for c in connections} or {c.id: c for c in self.connections}
        marks = ",".join("?" * len(by_id))
        cur = self.db.execute(
            f"SELECT topic_id, timestamp, data FROM messages WHERE topic_id IN ({marks})",
            tuple(by_id),
        )
        try:
            for cid, t, data in cur:
                yield by_id[cid], t, data
        except sqlite3.Error as err:
            raise _fail(
                self.path, "cannot read messages (database truncated or damaged?)", err
            ) from err

    def batches(
        self, topic_ids: set[int], size: int
    ) -> Iterator[tuple[int, list[int], list[bytes]]]:
        """``(topic id, timestamps, raw messages)`` pieces of at most ``size`` rows: one scan of the
        table, rows split by topic with numpy (no per-row Python loop)."""
        import numpy as np

        marks = ",".join("?" * len(topic_ids))
        try:
            cur = self.db.execute(
                f"SELECT topic_id, timestamp, data FROM messages WHERE topic_id IN ({marks})",
                tuple(topic_ids),
            )
            while rows := cur.fetchmany(size):
                cids, times, raws = zip(*rows, strict=True)
                del rows
                if len(topic_ids) == 1:
                    yield cids[0], list(times), list(raws)
                    continue
                ids = np.asarray(cids, dtype=np.int64)
                t_all = np.asarray(times, dtype=np.int64)
                for cid in topic_ids:
                    idx = np.flatnonzero(ids == cid)
                    if idx.size == 0:
                        continue
                    if idx.size == 1:
                        picked: tuple[bytes, ...] = (raws[int(idx[0])],)
                    else:
                        picked = operator.itemgetter(*idx.tolist())(raws)
                    yield cid, t_all[idx].tolist(), list(picked)
        except sqlite3.Error as err:
            raise _fail(
                self.path, "cannot read messages (database truncated or damaged?)", err
            ) from err

    def close(self) -> None:
        self.db.close()


def _count_rows(p: Path) -> int:
    try:
        con = sqlite3.connect(f"file:{p}?immutable=1", uri=True)
        try:
            return int(con.execute("SELECT COUNT(*) FROM messages").fetchone()[0])
        finally:
            con.close()
    except sqlite3.Error:
        return 0


def _mcap_errors() -> tuple[type[BaseException], ...]:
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
        *_library_errors(),
    )


def _is_ros2_mcap(p: Path) -> bool:
    """True when rosbags can read the MCAP (profile ros2, all channels cdr, intact summary)."""
    from mcap.reader import make_reader

    try:
        with p.open("rb") as fh:
            reader = make_reader(fh)
            header = reader.get_header()
            summary = reader.get_summary()
    except _mcap_errors():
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


def _mcap_backend(path: Path, *, salvage: bool) -> Backend:
    """Plain MCAP through the ``mcap`` package; ``salvage`` streams records up to the damage."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader
    from mcap.records import Channel, Chunk, Message, Schema
    from mcap.stream_reader import StreamReader, breakup_chunk

    bad = _mcap_errors()
    if path.stat().st_size == 0:
        raise _fail(path, "empty file (0 bytes); expected an MCAP recording")
    warnings: list[str] = []
    schemas: dict[int, Any] = {}
    channels: dict[int, Any] = {}
    counts: dict[int, int] = {}
    salvaged: list[tuple[int, int, bytes]] | None = None
    try:
        with path.open("rb") as fh:
            reader = make_reader(fh)
            summary = reader.get_summary()
            if summary is None:
                raise McapError("the file has no summary section (truncated?)")
            schemas = dict(summary.schemas)
            channels = dict(summary.channels)
            if summary.statistics is not None:
                counts = dict(summary.statistics.channel_message_counts)
    except bad as err:
        if not salvage:
            raise _fail(
                path,
                "cannot read MCAP (truncated or damaged); re-run with --salvage to ingest every "
                "complete chunk",
                err,
            ) from err
        salvaged = []
        nchunks = 0
        try:
            with path.open("rb") as fh:
                for rec in StreamReader(fh, skip_magic=False).records:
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
                raise _fail(
                    path, "cannot read MCAP and nothing could be salvaged (no complete chunk)", err2
                ) from err2
            warnings.append(
                f"{path}: salvaged {len(salvaged)} messages from {nchunks} complete chunks; "
                f"the rest of the file is lost ({err2 or type(err2).__name__})"
            )
    topics: dict[str, TopicMeta] = {}
    chan_topic: dict[int, str] = {}

    def wire_of(ch: Any) -> str:
        sc = schemas.get(ch.schema_id)
        return _mcap_wire(ch.message_encoding, sc.encoding if sc is not None else "")

    for cid, ch in channels.items():
        sc = schemas.get(ch.schema_id)
        sname = sc.name if sc is not None else ""
        if sname.count("/") == 1 and wire_of(ch) in ("cdr", "ros1"):
            sname = sname.replace("/", "/msg/")  # ROS 1 style "pkg/Type"
        senc = sc.encoding if sc is not None else ""
        wire = _mcap_wire(ch.message_encoding, senc)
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
            raise _fail(path, "cannot read MCAP messages (truncated or damaged?)", err) from err

    backend = Backend(path, "mcap", topics, iterate, lambda: None, warnings)
    if salvaged is None:
        backend.batches = _mcap_files_batches([path])
    return backend


_MCAP_RECORD = struct.Struct("<BQ")  # opcode, content length
_MCAP_MESSAGE = struct.Struct("<HIQ")  # channel id, sequence, log time (publish time follows)
_MCAP_CHUNK = struct.Struct("<QQQI")  # start, end, uncompressed size, uncompressed crc


def _mcap_files_batches(
    files: list[Path],
) -> Callable[[set[str], int], Iterator[tuple[str, list[int], list[bytes]]]]:
    def batches(names: set[str], size: int) -> Iterator[tuple[str, list[int], list[bytes]]]:
        for f in files:
            try:
                yield from _mcap_chunk_batches(f, names, size)
            except _mcap_errors() as err:
                raise _fail(f, "cannot read MCAP messages (truncated or damaged?)", err) from err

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


def _mcap_chunk_batches(
    path: Path, names: set[str], size: int
) -> Iterator[tuple[str, list[int], list[bytes]]]:
    """Raw messages of an indexed MCAP file straight from its chunks (MCAP spec: Chunk record =
    start, end, uncompressed size, crc, compression string, records; Message record = channel id
    u16, sequence u32, log time u64, publish time u64, data). One ``struct`` unpack per record
    instead of the readers' per-message objects. Counts are checked against the summary."""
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
        pending: dict[str, tuple[list[int], list[bytes]]] = {t: ([], []) for t in want.values()}
        for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            if not set(ci.message_index_offsets) & set(want):
                continue
            fh.seek(ci.chunk_start_offset)
            rec = fh.read(ci.chunk_length)
            op, length = _MCAP_RECORD.unpack_from(rec, 0)
            if op != 0x06 or 9 + length > len(rec):
                raise ValueError(f"no complete chunk record at offset {ci.chunk_start_offset}")
            _s, _e, usize, _crc = _MCAP_CHUNK.unpack_from(rec, 9)
            clen = _U32.unpack_from(rec, 37)[0]
            compression = rec[41 : 41 + clen].decode()
            rpos = 41 + clen
            rlen = struct.unpack_from("<Q", rec, rpos)[0]
            buf = _decompress(compression, rec[rpos + 8 : rpos + 8 + rlen], usize)
            pos, end = 0, len(buf)
            while pos + 9 <= end:
                op, length = _MCAP_RECORD.unpack_from(buf, pos)
                if op == 0x05:
                    cid, _seq, t = _MCAP_MESSAGE.unpack_from(buf, pos + 9)
                    topic = want.get(cid)
                    if topic is not None:
                        t_list, r_list = pending[topic]
                        t_list.append(t)
                        r_list.append(buf[pos + 31 : pos + 9 + length])
                        seen[cid] += 1
                        if len(r_list) >= size:
                            yield topic, t_list, r_list
                            pending[topic] = ([], [])
                pos += 9 + length
            if pos != end:
                raise ValueError(f"chunk at offset {ci.chunk_start_offset} ends inside a record")
    if seen != expected:
        raise ValueError(f"chunks hold {seen} messages per channel, the summary claims {expected}")
    for topic, (t_list, r_list) in pending.items():
        if r_list:
            yield topic, t_list, r_list


def open_backend(path: Path, *, salvage: bool = False) -> Backend:
    """Open ``path`` (``.bag``, ``.db3``, ``.mcap``, a ROS 2 folder); raises SourceError."""
    if not path.exists():
        raise SourceError(f"{path}: no such file or folder")
    if path.is_dir():
        return _ros2_folder(path, salvage=salvage)
    if path.stat().st_size == 0:
        raise _fail(path, "empty file (0 bytes); expected a ROS bag or MCAP recording")
    suffix = path.suffix.lower()
    if suffix == ".bag":
        return _ros1(path)
    if suffix == ".db3":
        backend = _bare_files(path, [path], salvage=salvage)
        backend.format = "ros2"
        return backend
    if suffix == ".mcap":
        if _is_ros2_mcap(path):
            backend = _bare_files(path, [path], salvage=salvage)
            backend.format = "mcap"
            return backend
        return _mcap_backend(path, salvage=salvage)
    raise SourceError(
        f"{path}: not a ROS recording (expected .bag, .db3, .mcap or a ROS 2 bag folder)"
    )
