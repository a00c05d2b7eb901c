"""rosbag2 sqlite3 storage read with the stdlib: bulk row fetches, crashed-recording recovery."""

from __future__ import annotations

import operator
import shutil
import sqlite3
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from gaitdata.sources._ros_base import fail

__all__ = ["SqliteStorage", "count_rows", "recover_sqlite", "sqlite_wal"]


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
            raise fail(
                self.path, "cannot read messages (database truncated or damaged?)", err
            ) from err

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
