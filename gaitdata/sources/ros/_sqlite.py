"""rosbag2 sqlite3 storage read with the stdlib: bulk row fetches, crashed-recording recovery."""

from __future__ import annotations

import itertools
import shutil
import sqlite3
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from gaitdata.sources.ros._base import fail
from gaitdata.sources.ros._frames import RawFrames
from gaitdata.sources.ros._sqlpages import open_pages

__all__ = [
    "PAGES",
    "QUERY_THREADS",
    "SqliteStorage",
    "count_rows",
    "recover_sqlite",
    "sqlite_wal",
]

#: read the messages table from the file's b-tree pages where it can (:mod:`._sqlpages`);
#: False: always ask sqlite (the two paths deliver the same rows, tested)
PAGES = True

#: worker threads (each with its own connection) querying row ranges ahead of the decoder; 0: the
#: queries run in the reading thread (measured under full load of both cores: no difference)
QUERY_THREADS = 2


def sqlite_wal(p: Path) -> Path | None:
    wal = p.with_name(p.name + "-wal")
    return wal if wal.exists() and wal.stat().st_size > 0 else None


def recover_sqlite(p: Path, tmp: Path) -> Path:
    """Copy a crashed recording (db3 + its write-ahead log); sqlite replays the committed rows."""
    dst = tmp / p.name
    shutil.copyfile(p, dst)
    wal = sqlite_wal(p)
    if wal is not None:
        shutil.copyfile(wal, tmp / wal.name)
    con = sqlite3.connect(dst)
    try:
        con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
        con.execute("PRAGMA journal_mode=DELETE")
    finally:
        con.close()
    return dst


class SqliteStorage:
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
            # read by the prefetch thread of the reader (never by two threads at once)
            self.db = sqlite3.connect(
                f"file:{path}?immutable=1", uri=True, check_same_thread=False
            )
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
            raise fail(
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
            raise fail(shown, f"serialization format {', '.join(bad)} is not supported (cdr is)")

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
            raise fail(
                self.path, "cannot read messages (database truncated or damaged?)", err
            ) from err

    def batches(self, topic_ids: set[int], size: int) -> Iterator[tuple[int, RawFrames]]:
        """``(topic id, frames)`` pieces of at most ``size`` rows per topic, in rowid order.

        The table's leaf pages parsed with numpy (:mod:`._sqlpages`), as far as that reader
        understands the file; the rest (all of it, when :data:`PAGES` is off or the file is not
        one it reads) in SQL: one scan of the table in ranges of ``size`` row ids; per range,
        sqlite itself concatenates the blobs, their lengths, topic ids and timestamps
        (``group_concat`` over the same rows, so the four lists line up) and numpy splits them by
        topic: no Python object per row. A database whose text encoding is not UTF-8 (where
        blobs would be transcoded) is read row by row.
        """
        import numpy as np

        marks = ",".join("?" * len(topic_ids))
        ids = tuple(sorted(topic_ids))
        try:
            lo_hi = self.db.execute(  # one min() or max() per query: no table scan
                "SELECT (SELECT min(id) FROM messages), (SELECT max(id) FROM messages)"
            ).fetchone()
            utf8 = str(self.db.execute("PRAGMA encoding").fetchone()[0]).upper() == "UTF-8"
            if lo_hi is None or lo_hi[0] is None:
                return
            lo, hi = int(lo_hi[0]) - 1, int(lo_hi[1])
            every = {int(r[0]) for r in self.db.execute("SELECT id FROM topics")} <= topic_ids
            pages = open_pages(self.path, self.db) if PAGES else None
            if pages is not None:
                resume = yield from pages.batches(ids, every, size, lo, hi)
                if resume is None:
                    return
                lo = resume
            query = (
                "SELECT CAST(group_concat(data, x'') AS BLOB), "
                "group_concat(length(CAST(data AS BLOB))), group_concat(topic_id), "
                "group_concat(timestamp) FROM messages WHERE id > ? AND id <= ?"
                + ("" if every else f" AND topic_id IN ({marks})")
            )
            ranges = [(a, min(a + size, hi)) for a in range(lo, hi, size)]
            for (a, b), got in zip(ranges, self._ranges(query, ranges, every, ids), strict=True):
                if got is None:
                    continue
                blob, size_a, tid_a, t_a = got
                if not utf8 or int(size_a.sum()) != len(blob) or not (
                    size_a.size == tid_a.size == t_a.size
                ):
                    yield from self._rows(ids, a, b, size)
                    continue
                buf = np.frombuffer(blob, dtype=np.uint8)
                start = np.zeros(size_a.size, dtype=np.int64)
                np.cumsum(size_a[:-1], out=start[1:])
                for cid in ids:
                    if len(ids) == 1:
                        yield cid, RawFrames(t_a, buf, start, size_a)
                        continue
                    idx = np.flatnonzero(tid_a == cid)
                    if idx.size:
                        yield cid, RawFrames(t_a[idx], buf, start[idx], size_a[idx])
        except sqlite3.Error as err:
            raise fail(
                self.path, "cannot read messages (database truncated or damaged?)", err
            ) from err

    def _ranges(
        self, query: str, ranges: list[tuple[int, int]], every: bool, ids: tuple[int, ...]
    ) -> Iterator[tuple[bytes, Any, Any, Any] | None]:
        """The concatenated (blobs, lengths, topic ids, timestamps) of each row-id range, in order;
        :data:`QUERY_THREADS` connections run the next ranges while this one is decoded (sqlite
        releases the GIL while it steps)."""
        import concurrent.futures
        import threading
        from collections import deque

        import numpy as np

        local = threading.local()
        opened: list[sqlite3.Connection] = []

        def run(a: int, b: int) -> tuple[bytes, Any, Any, Any] | None:
            con = getattr(local, "con", None)
            if con is None:
                con = local.con = sqlite3.connect(
                    f"file:{self.path}?immutable=1", uri=True, check_same_thread=False
                )
                opened.append(con)
            args = (a, b) if every else (a, b, *ids)
            blob, lens, tids, times = con.execute(query, args).fetchone()
            if blob is None:
                return None
            return (
                blob,
                np.fromstring(lens, dtype=np.int64, sep=","),
                np.fromstring(tids, dtype=np.int64, sep=","),
                np.fromstring(times, dtype=np.int64, sep=","),
            )

        if QUERY_THREADS < 1:  # in this thread
            try:
                for a, b in ranges:
                    yield run(a, b)
            finally:
                for con in opened:
                    con.close()
            return
        pool = concurrent.futures.ThreadPoolExecutor(QUERY_THREADS, "gaitdata-sqlite")
        pending: deque[concurrent.futures.Future[tuple[bytes, Any, Any, Any] | None]] = deque()
        todo = iter(ranges)
        try:
            for a, b in itertools.islice(todo, QUERY_THREADS):
                pending.append(pool.submit(run, a, b))
            while pending:
                got = pending.popleft().result()
                nxt = next(todo, None)
                if nxt is not None:
                    pending.append(pool.submit(run, *nxt))
                yield got
        finally:
            for fut in pending:
                fut.cancel()
            pool.shutdown(wait=True)
            for con in opened:
                con.close()

    def _rows(
        self, ids: tuple[int, ...], lo: int, hi: int, size: int
    ) -> Iterator[tuple[int, RawFrames]]:
        """Rows of ids (lo, hi] fetched one by one (the general path)."""
        marks = ",".join("?" * len(ids))
        rows = self.db.execute(
            f"SELECT topic_id, timestamp, data FROM messages WHERE id > ? AND id <= ? "
            f"AND topic_id IN ({marks})",
            (lo, hi, *ids),
        ).fetchall()
        for cid in ids:
            mine = [(t, bytes(d)) for c, t, d in rows if c == cid]
            for k in range(0, len(mine), size):
                part = mine[k : k + size]
                yield cid, RawFrames.from_raws([t for t, _ in part], [d for _, d in part])

    def close(self) -> None:
        self.db.close()


def count_rows(p: Path) -> int:
    try:
        con = sqlite3.connect(f"file:{p}?immutable=1", uri=True)
        try:
            return int(con.execute("SELECT COUNT(*) FROM messages").fetchone()[0])
        finally:
            con.close()
    except sqlite3.Error:
        return 0
