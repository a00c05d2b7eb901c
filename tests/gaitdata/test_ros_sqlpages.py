"""The sqlite messages table read from the file's b-tree pages against sqlite's own answers.

Every database is written by sqlite itself (page sizes 512 to 65536, deleted rows, id gaps, topic
ids and timestamps of every integer width, empty blobs and blobs that overflow their page); the
page reader plus the SQL path it hands over to must deliver exactly the rows, times and bytes
the SQL path alone delivers, topic by topic and in order. Files it does not understand (a
write-ahead log, another schema) are left to the SQL path from the start.
"""

from __future__ import annotations

import sqlite3
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gaitdata.sources.ros import _sqlite, _sqlpages
from gaitdata.sources.ros._sqlite import SqliteStorage
from gaitdata.sources.ros._sqlpages import open_pages

SCHEMA = """
CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL,
    serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL);
CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL,
    timestamp INTEGER NOT NULL, data BLOB NOT NULL);
CREATE INDEX timestamp_idx ON messages (timestamp ASC);
"""
TOPIC_IDS = [1, 2, 3, 300, 70_000]  # 1-, 2- and 3-byte integers in the records


def _db(
    path: Path,
    rows: Sequence[tuple[int | None, int, int, bytes]],
    *,
    page_size: int = 4096,
    delete_every: int = 0,
    schema: str = SCHEMA,
) -> Path:
    con = sqlite3.connect(path)
    con.execute(f"PRAGMA page_size={page_size}")
    con.executescript(schema)
    con.executemany(
        "INSERT INTO topics VALUES (?, ?, 'std_msgs/msg/String', 'cdr', '')",
        [(i, f"/t{i}") for i in TOPIC_IDS],
    )
    if rows:
        con.executemany("INSERT INTO messages VALUES (?, ?, ?, ?)", rows)
    if delete_every:
        con.execute("DELETE FROM messages WHERE id % ? = 0", (delete_every,))
    con.commit()
    con.close()
    return path


def _read(
    path: Path, topics: set[int], *, pages: bool, size: int, monkeypatch: pytest.MonkeyPatch
) -> dict[int, list[tuple[int, bytes]]]:
    monkeypatch.setattr(_sqlite, "PAGES", pages)
    store = SqliteStorage(path, path)
    out: dict[int, list[tuple[int, bytes]]] = {}
    try:
        for cid, frames in store.batches(topics, size):
            assert 0 < len(frames) <= size
            out.setdefault(cid, []).extend(zip(frames.t_log_ns.tolist(), frames.raws, strict=True))
    finally:
        store.close()
    return out


def _spy_sql(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """Count the SQL range scans (the page reader handing over)."""
    calls: list[int] = []
    original = SqliteStorage._ranges

    def spy(self: Any, query: str, ranges: Any, every: bool, ids: Any) -> Any:
        calls.append(len(ranges))
        return original(self, query, ranges, every, ids)

    monkeypatch.setattr(SqliteStorage, "_ranges", spy)
    return calls


ROWS = st.lists(
    st.tuples(
        st.sampled_from(TOPIC_IDS),
        st.one_of(
            st.sampled_from([0, 1, -1, 2**63 - 1, -(2**63)]), st.integers(-(2**63), 2**63 - 1)
        ),
        st.one_of(st.binary(max_size=300), st.binary(min_size=400, max_size=3000)),
    ),
    min_size=1,
    max_size=60,
)


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    rows=ROWS,
    page_size=st.sampled_from([512, 1024, 4096, 65536]),
    gaps=st.booleans(),
    delete_every=st.sampled_from([0, 0, 2, 3]),
    wanted=st.sets(st.sampled_from(TOPIC_IDS), min_size=1),
    size=st.sampled_from([1, 7, 1000]),
    parse_bytes=st.sampled_from([1, 2048, _sqlpages.PARSE_BYTES]),
)
def test_pages_deliver_what_sql_delivers(
    tmp_path_factory: pytest.TempPathFactory,
    monkeypatch: pytest.MonkeyPatch,
    rows: list[tuple[int, int, bytes]],
    page_size: int,
    gaps: bool,
    delete_every: int,
    wanted: set[int],
    size: int,
    parse_bytes: int,
) -> None:
    monkeypatch.setattr(_sqlpages, "PARSE_BYTES", parse_bytes)  # 1: one page per parse pass
    path = tmp_path_factory.mktemp("db") / "a.db3"
    ids = [(k * 7 + 3 if gaps else None) for k in range(len(rows))]
    _db(
        path,
        [(i, *r) for i, r in zip(ids, rows, strict=True)],
        page_size=page_size,
        delete_every=delete_every,
    )
    want = _read(path, wanted, pages=False, size=size, monkeypatch=monkeypatch)
    got = _read(path, wanted, pages=True, size=size, monkeypatch=monkeypatch)
    assert got == want


def test_pages_read_a_table_without_asking_sqlite(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    rows = [(None, TOPIC_IDS[k % 3], 10**18 + k, bytes([k % 251]) * (k % 200)) for k in range(5000)]
    path = _db(tmp_path / "a.db3", rows, delete_every=11)
    calls = _spy_sql(monkeypatch)
    got = _read(path, {1, 3}, pages=True, size=999, monkeypatch=monkeypatch)
    assert calls == []  # the whole table came from the pages
    assert got == _read(path, {1, 3}, pages=False, size=999, monkeypatch=monkeypatch)
    assert len(got[1]) == len([k for k in range(5000) if k % 3 == 0 and (k + 1) % 11])


def test_a_wanted_row_overflowing_its_page_hands_over_to_sql(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Camera-sized blobs of topic 2 in the middle: asking for topic 2 switches to the SQL path
    there (same rows); asking only for topic 1 skips them on the pages."""
    rows = [
        (None, 2 if 400 <= k < 410 else 1, k, bytes([k % 256]) * (5000 if 400 <= k < 410 else 40))
        for k in range(1000)
    ]
    path = _db(tmp_path / "a.db3", rows, page_size=1024)
    calls = _spy_sql(monkeypatch)
    got = _read(path, {1, 2}, pages=True, size=100, monkeypatch=monkeypatch)
    assert calls  # handed over
    assert got == _read(path, {1, 2}, pages=False, size=100, monkeypatch=monkeypatch)
    assert len(got[2]) == 10 and len(got[1]) == 990
    calls.clear()
    only = _read(path, {1}, pages=True, size=100, monkeypatch=monkeypatch)
    assert calls == [] and only == {1: got[1]}


def test_files_it_does_not_read_are_left_to_sql(tmp_path: Path) -> None:
    rows = [(None, 1, k, b"x" * 20) for k in range(50)]
    plain = _db(tmp_path / "plain.db3", rows)
    with sqlite3.connect(plain) as con:
        assert open_pages(plain, con) is not None
    extra = _db(
        tmp_path / "extra.db3", [],
        schema=SCHEMA.replace("data BLOB NOT NULL", "data BLOB NOT NULL, more INTEGER"),
    )
    no_rowid = _db(
        tmp_path / "norowid.db3", [],
        schema=SCHEMA.replace("data BLOB NOT NULL);", "data BLOB NOT NULL) WITHOUT ROWID;"),
    )
    for p in (extra, no_rowid):
        with sqlite3.connect(p) as con:
            assert open_pages(p, con) is None, p
    # a write-ahead log with committed rows not yet in the pages
    wal = tmp_path / "wal.db3"
    con = sqlite3.connect(wal)
    con.execute("PRAGMA journal_mode=WAL")
    con.execute("PRAGMA wal_autocheckpoint=0")
    con.executescript(SCHEMA)
    con.executemany("INSERT INTO messages VALUES (?, ?, ?, ?)", rows)
    con.commit()
    try:
        assert (tmp_path / "wal.db3-wal").stat().st_size > 0
        assert open_pages(wal, con) is None
    finally:
        con.close()


def _encode_varint(v: int) -> bytes:
    """SQLite's varint of unsigned 64-bit ``v`` (the file format's definition, written out)."""
    if v >= 1 << 56:  # nine bytes: eight 7-bit groups, then a full byte
        out = [v & 0xFF]
        v >>= 8
        for _ in range(8):
            out.append(0x80 | (v & 0x7F))
            v >>= 7
        return bytes(reversed(out))
    out = [v & 0x7F]
    v >>= 7
    while v:
        out.append(0x80 | (v & 0x7F))
        v >>= 7
    return bytes(reversed(out))


@settings(max_examples=60, deadline=None)
@given(
    values=st.lists(
        st.one_of(
            st.integers(0, 2**64 - 1),
            st.sampled_from([0, 127, 128, 2**14 - 1, 2**14, 2**21, 2**28 - 1, 2**28, 2**56,
                             2**63, 2**64 - 1]),
            st.integers(0, 2**28 - 1),
        ),
        min_size=1, max_size=40,
    ),
    gaps=st.lists(st.binary(max_size=3), min_size=41, max_size=41),
)
def test_varints_of_every_length_decode_to_their_values(
    values: list[int], gaps: list[bytes]
) -> None:
    """The word-wise decoder (lengths 1-4) and the byte-wise one (5-9, the buffer's end) against
    values encoded independently, at unaligned positions, the last one flush with the end."""
    import numpy as np

    from gaitdata.sources.ros._sqlpages import _varint, _varint_bytes

    buf = b""
    pos = []
    for v, gap in zip(values, gaps, strict=False):
        buf += gap
        pos.append(len(buf))
        buf += _encode_varint(v)
    b = np.frombuffer(buf, dtype=np.uint8)
    p = np.asarray(pos, dtype=np.int64)
    for decode in (_varint, _varint_bytes):
        val, ln = decode(b, p)
        assert val.view(np.uint64).tolist() == values
        assert ln.tolist() == [len(_encode_varint(v)) for v in values]


def test_rowids_of_every_varint_length_are_read_from_the_pages(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Row ids from 1 to 2**62 (one- to nine-byte varints in the cells) and payload sizes across
    the 1/2-byte boundary: the pages deliver what sqlite returns for the same query, without
    handing over (sqlite is asked directly: the SQL path scans id ranges, 2**62 / size of them)."""
    ids = sorted({*range(1, 300, 7), *(2**k + j for k in range(7, 63, 3) for j in range(3))})
    rows = [(i, TOPIC_IDS[n % 5], 10**18 + n, bytes([n % 251]) * (n % 260)) for n, i in
            enumerate(ids)]
    path = _db(tmp_path / "a.db3", rows, page_size=1024)
    calls = _spy_sql(monkeypatch)
    got = _read(path, set(TOPIC_IDS), pages=True, size=50, monkeypatch=monkeypatch)
    assert calls == []
    with sqlite3.connect(path) as con:
        want: dict[int, list[tuple[int, bytes]]] = {}
        for cid, t, data in con.execute("SELECT topic_id, timestamp, data FROM messages "
                                        "ORDER BY id"):
            want.setdefault(cid, []).append((t, bytes(data)))
    assert got == want
    assert sum(map(len, got.values())) == len(ids)


def test_a_group_parsed_in_slices_is_the_group_parsed_at_once(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Known answer for the sliced parse: 5,000 rows on 1 KiB pages (over 100 leaves) parsed
    one page, three pages and all pages per pass give the same arrays, and those are the rows
    sqlite returns (rowid, topic id, timestamp, the blob at start:start+size)."""
    import os

    import numpy as np

    rows = [(k + 1, TOPIC_IDS[k % 5], (k * 7919) % 100_003 - 50_000, bytes([k % 251]) * (k % 37))
            for k in range(5000)]
    path = _db(tmp_path / "a.db3", rows, page_size=1024)
    con = sqlite3.connect(path)
    scan = open_pages(path, con)
    con.close()
    assert scan is not None
    fd = os.open(path, os.O_RDONLY)
    try:
        leaves = scan.leaves(fd)
        assert leaves.shape[0] > 100
        buf, base = scan._read(fd, leaves)
        groups = []
        for parse_bytes in (1, 3 * 1024, 1 << 30):
            monkeypatch.setattr(_sqlpages, "PARSE_BYTES", parse_bytes)
            groups.append(scan._parse(buf, base))
    finally:
        os.close(fd)
    for g in groups:
        assert g.rowid.tolist() == [r[0] for r in rows]
        assert g.topic.tolist() == [r[1] for r in rows]
        assert g.t.tolist() == [r[2] for r in rows]
        assert not g.spill.any()
        assert [bytes(g.buf[a : a + n]) for a, n in zip(g.start, g.size, strict=True)] == [
            r[3] for r in rows]
        for name in ("rowid", "topic", "t", "start", "size"):
            assert np.array_equal(getattr(g, name), getattr(groups[0], name))
