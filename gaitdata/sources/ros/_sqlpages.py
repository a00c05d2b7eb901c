"""The rosbag2 ``messages`` table read straight from the SQLite file's b-tree pages with numpy.

Why: asking sqlite for 1,000,000 rows costs ~0.7 s of CPU even when it concatenates the blobs
itself (``group_concat`` of blobs, and of the lengths, topic ids and timestamps as text), while
the rows sit in the file as cells of table b-tree leaf pages. Here the leaf pages are read in
groups of :data:`GROUP_BYTES` (coalesced into contiguous reads), and every cell of a group is
parsed at once: cell pointers, varints (payload size, rowid, record header), serial types and
big-endian integers as vector operations. A message's bytes are then a slice of the group buffer
(:class:`~._frames.RawFrames`), never copied.

Format (https://www.sqlite.org/fileformat2.html): page size at header offset 16 (1 = 65536),
reserved bytes per page at 20 (usable size ``U``); a table interior page (type 5) has a 12-byte
header, cell pointers and cells of (4-byte child page, varint key), and its right-most child in
the header; a table leaf page (type 13) has an 8-byte header and cells of (varint payload size,
varint rowid, payload); a payload of more than ``U - 35`` bytes spills into overflow pages. The
payload is a record: a varint header size, one varint serial type per column, the values.

Only what is certainly understood is read this way; everything else goes to the SQL path
(:class:`~._sqlite.SqliteStorage`), which raises or reads as before:

* :func:`open_pages` returns ``None`` (the SQL path reads the whole table) unless the file has the
  SQLite header, a whole number of pages, no hot journal and no non-empty write-ahead log (a WAL
  file's rows are not in the pages yet), and ``messages`` is a rowid table whose columns are
  exactly ``id INTEGER PRIMARY KEY, topic_id, timestamp, data``;
* :meth:`PageScan.batches` stops at the first group holding anything else — a page that is not a
  table leaf, a cell outside its page, a record that is not (NULL rowid alias, integer, integer,
  blob), rowids not strictly increasing, a row of a wanted topic whose payload overflows — and
  returns the rowid up to which every row was delivered: the SQL path reads the rest (rows are
  delivered in rowid order on both paths, so each topic's messages keep the file's order).
  Overflowing rows of topics not asked for (camera images beside the joint states) are skipped.
"""

from __future__ import annotations

import concurrent.futures
import itertools
import os
import sqlite3
from collections import deque
from collections.abc import Generator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from gaitdata.sources.ros._frames import RawFrames, gather

__all__ = ["GROUP_BYTES", "PARSE_BYTES", "PREFETCH", "PageScan", "open_pages"]

#: leaf-page bytes parsed at a time (bounded memory; like the chunk batches of the other formats)
GROUP_BYTES = 16 << 20
#: groups read and parsed ahead by a worker thread while the caller decodes (0: in its thread;
#: file reads and most numpy loops release the GIL)
PREFETCH = 1
#: a group's cells are parsed this many page bytes at a time: each of the parse's ~30 vector
#: passes then runs over cells whose pages are still in the core's cache (parsing the 43,651
#: leaf pages of a 1 M-message file: 0.34 s of CPU in 16 MB passes, 0.24 s in 2 MB ones)
PARSE_BYTES = 2 << 20

Ints = NDArray[np.int64]
Bools = NDArray[np.bool_]

_COLUMNS = ["id", "topic_id", "timestamp", "data"]
_LEAF, _INTERIOR = 13, 5
# integer serial types -> value width in bytes (8: the constant 0, 9: the constant 1)
_INT_WIDTH = {1: 1, 2: 2, 3: 3, 4: 4, 5: 6, 6: 8, 8: 0, 9: 0}


_WIDTH = np.full(16, -1, dtype=np.int64)
for _st, _w in _INT_WIDTH.items():
    _WIDTH[_st] = _w


def _width(stype: Ints) -> Ints:
    """Value widths of integer serial types (raises :class:`_Bad` for any other type)."""
    w = _WIDTH[np.clip(stype, 0, 15)]
    if (w < 0).any() or (stype > 15).any():
        raise _Bad("a value that is not an integer where the schema has one")
    return w


def _buffer(nbytes: int) -> memoryview:
    """``nbytes`` of memory, allocated in whole units of :data:`_UNIT` (groups then take
    blocks of equal size, which malloc reuses: blocks of every size would fragment the heap and
    peak memory would grow from file to file)."""
    units = -(-max(nbytes, 1) // _UNIT)
    return memoryview(np.empty(units * _UNIT, dtype=np.uint8).data)[:nbytes]


_UNIT = 4 << 20


class _Bad(Exception):
    """Something this reader does not understand (the SQL path takes over)."""


def _u16(b: NDArray[np.uint8], pos: Ints) -> Ints:
    return (b[pos].astype(np.int64) << 8) | b[pos + 1]


def _varint(b: NDArray[np.uint8], pos: Ints) -> tuple[Ints, Ints]:
    """SQLite varints (big-endian 7-bit groups, high bit: more; the 9th byte has 8 bits) at
    ``pos``: (values, byte lengths). Bytes past the buffer read as 0 (callers bound-check).

    The four bytes at every position are read as one big-endian word: a varint of up to four
    bytes (every payload size and rowid below 2**28) is its 7-bit groups packed together and
    shifted right by the groups it does not use, its length one plus the run of continuation
    bits; the rest (longer varints, positions near the buffer's end) are read byte by byte
    (:func:`_varint_bytes`, the same values)."""
    n = pos.shape[0]
    if n == 0 or int(pos.min()) < 0 or int(pos.max()) + 4 > b.shape[0]:
        return _varint_bytes(b, pos)
    word = gather(b, pos, ">u4")  # uint32
    c0 = word >> 31
    c01 = c0 & (word >> 23)
    c012 = c01 & (word >> 15)
    longer = c012 & (word >> 7) & 1  # four continuation bits: five bytes or more
    ln = (1 + c0 + (c01 & 1) + (c012 & 1)).astype(np.int64)
    packed = (
        ((word & 0x7F000000) >> 3) | ((word & 0x7F0000) >> 2) | ((word & 0x7F00) >> 1)
        | (word & 0x7F)
    )
    val = (packed >> (7 * (4 - ln)).astype(np.uint32)).astype(np.int64)
    if longer.any():
        other = np.flatnonzero(longer)
        val[other], ln[other] = _varint_bytes(b, pos[other])
    return val, ln


def _varint_bytes(b: NDArray[np.uint8], pos: Ints) -> tuple[Ints, Ints]:
    """:func:`_varint`, byte by byte (any length, any position)."""
    last = b.shape[0] - 1
    byte = b[np.minimum(pos, last)].astype(np.int64)
    val = byte & 0x7F
    ln = np.ones(pos.shape[0], dtype=np.int64)
    live = byte >= 0x80
    for k in range(1, 9):
        if not live.any():  # usually after one to three bytes
            break
        at = pos + k
        byte = np.where(at <= last, b[np.minimum(at, last)], 0).astype(np.int64)
        if k < 8:
            val = np.where(live, (val << 7) | (byte & 0x7F), val)
        else:
            val = np.where(live, (val << 8) | byte, val)
        ln += live
        live &= (byte >= 0x80) & (k < 8)
    return val, ln


def _ints(b: NDArray[np.uint8], pos: Ints, stype: Ints) -> Ints:
    """Big-endian two's-complement integers of serial types ``stype`` at ``pos``."""
    out = np.zeros(pos.shape[0], dtype=np.int64)
    out[stype == 9] = 1
    for st in np.flatnonzero(np.bincount(stype, minlength=10)).tolist():
        w = _INT_WIDTH[int(st)]
        if w == 0:
            continue
        if st == stype[0] and (stype == st).all():
            rows = np.arange(stype.shape[0])
            if w in (1, 2, 4, 8):
                return gather(b, pos, f">i{w}").astype(np.int64)
        else:
            rows = np.flatnonzero(stype == st)
        if w in (1, 2, 4, 8):
            out[rows] = gather(b, pos[rows], f">i{w}").astype(np.int64)
            continue
        v = np.zeros(rows.size, dtype=np.int64)
        for k in range(w):
            v = (v << 8) | b[pos[rows] + k]
        out[rows] = np.where(v >= 1 << (8 * w - 1), v - (1 << (8 * w)), v)
    return out


@dataclass
class _Group:
    """The rows of one group of leaf pages: rowids, topic ids, timestamps, data offsets and
    lengths in ``buf``; ``spill`` marks rows whose payload overflows (topic id only)."""

    buf: NDArray[np.uint8]
    rowid: Ints
    topic: Ints
    t: Ints
    start: Ints
    size: Ints
    spill: Bools


class PageScan:
    """The ``messages`` table of a file, located (:func:`open_pages`); :meth:`batches` reads it."""

    def __init__(self, path: Path, page_size: int, usable: int, pages: int, root: int) -> None:
        self.path = path
        self.page_size = page_size
        self.usable = usable
        self.pages = pages
        self.root = root

    # ------------------------------------------------------------------ pages
    def _read(self, fd: int, pgnos: Ints) -> tuple[NDArray[np.uint8], Ints]:
        """Pages ``pgnos`` (1-based): a buffer and each page's offset in it. The span from the
        lowest to the highest page in one read when it is at most twice their bytes (leaf pages
        are mostly ascending, with index pages between them), else page runs one by one."""
        ps = self.page_size
        lo, hi = int(pgnos.min()), int(pgnos.max())
        if hi - lo + 1 <= 2 * pgnos.shape[0]:
            view = _buffer((hi - lo + 1) * ps)
            if os.preadv(fd, [view], (lo - 1) * ps) != len(view):
                raise _Bad("short read")
            return np.frombuffer(view, dtype=np.uint8), (pgnos - lo) * ps
        view = _buffer(pgnos.shape[0] * ps)
        cut = np.flatnonzero(np.diff(pgnos) != 1) + 1
        bounds = [0, *cut.tolist(), pgnos.shape[0]]
        for a, z in itertools.pairwise(bounds):
            got = os.preadv(fd, [view[a * ps : z * ps]], (int(pgnos[a]) - 1) * ps)
            if got != (z - a) * ps:
                raise _Bad("short read")
        return np.frombuffer(view, dtype=np.uint8), np.arange(pgnos.shape[0], dtype=np.int64) * ps

    def leaves(self, fd: int) -> Ints:
        """The leaf pages of the table in key order (interior pages walked level by level; a
        level whose first page is a leaf is the leaf level, :meth:`_parse` checks the others)."""
        level = np.asarray([self.root], dtype=np.int64)
        seen = 0
        for _depth in range(40):
            if level.min() < 1 or level.max() > self.pages:
                raise _Bad("page number outside the file")
            seen += level.shape[0]
            if seen > self.pages:
                raise _Bad("b-tree loops")
            buf, base = self._read(fd, level)
            page0 = base.copy()
            base[level == 1] += 100  # page 1 starts with the database header
            kind = buf[base]
            if (kind == _LEAF).all():
                return level
            if not (kind == _INTERIOR).all():
                raise _Bad("not a table b-tree page")
            nc = _u16(buf, base + 3)
            if ((12 + 2 * nc + base - page0) > self.usable).any():
                raise _Bad("cell pointers outside the page")
            owner = np.repeat(np.arange(level.shape[0]), nc)
            first = np.cumsum(nc) - nc
            j = np.arange(owner.shape[0], dtype=np.int64) - first[owner]
            ptr = _u16(buf, base[owner] + 12 + 2 * j)
            if ((ptr < 12) | (ptr + 4 > self.usable)).any():
                raise _Bad("cell outside the page")
            child = gather(buf, page0[owner] + ptr, ">u4").astype(np.int64)
            right = gather(buf, base + 8, ">u4").astype(np.int64)
            # children in key order: each page's cells' left children, then its right-most child
            order = np.concatenate([owner * 2, np.arange(level.shape[0]) * 2 + 1])
            kids = np.concatenate([child, right])
            level = kids[np.argsort(order, kind="stable")]
            if level.size and level[0] != 1 and 1 <= level[0] <= self.pages:
                head, _ = self._read(fd, level[:1])
                if head[0] == _LEAF:
                    return level
        raise _Bad("b-tree deeper than 40 levels")

    def _parse(self, buf: NDArray[np.uint8], base: Ints) -> _Group:
        """Every cell of the leaf pages at offsets ``base`` of ``buf`` (raises :class:`_Bad`),
        :data:`PARSE_BYTES` of pages at a time (the same rows, in the same order: every cell is
        parsed on its own)."""
        per = max(1, PARSE_BYTES // self.page_size)
        if base.shape[0] <= per:
            return self._parse_pages(buf, base)
        parts = [self._parse_pages(buf, base[k : k + per]) for k in range(0, base.shape[0], per)]
        return _Group(
            buf,
            *(np.concatenate([getattr(p, name) for p in parts])
              for name in ("rowid", "topic", "t", "start", "size", "spill")),
        )

    def _parse_pages(self, buf: NDArray[np.uint8], base: Ints) -> _Group:
        """:meth:`_parse` of the pages at ``base``, all at once."""
        us = self.usable
        n_pages = base.shape[0]
        if not (buf[base] == _LEAF).all():
            raise _Bad("a leaf-level page is not a table leaf")
        nc = _u16(buf, base + 3)
        if ((8 + 2 * nc) > us).any():
            raise _Bad("cell pointers outside the page")
        owner = np.repeat(np.arange(n_pages), nc)
        first = np.cumsum(nc) - nc
        j = np.arange(owner.shape[0], dtype=np.int64) - first[owner]
        page0 = base[owner]
        ptr = _u16(buf, page0 + 8 + 2 * j)
        if ((ptr < 8 + 2 * nc[owner]) | (ptr >= us)).any():
            raise _Bad("cell outside the page")
        cell = page0 + ptr
        plen, l1 = _varint(buf, cell)
        rowid, l2 = _varint(buf, cell + l1)
        pay = cell + l1 + l2
        top = us - 35  # the most payload a leaf cell keeps on its page
        spill = plen > top
        local = plen.copy()
        if spill.any():
            least = ((us - 12) * 32) // 255 - 23
            keep = least + (plen - least) % (us - 4)
            local = np.where(spill, np.where(keep <= top, keep, least), plen)
        end = pay + local + np.where(spill, 4, 0)  # an overflowing cell ends with a page number
        if (end > page0 + us).any() or (plen < 1).any():
            raise _Bad("cell runs past its page")
        # the record header: its size, then the serial types of id (0: NULL, the rowid alias),
        # topic_id and timestamp (integers: types below 10, one byte each), data (a varint); a
        # first byte of 0x80 or more in any of the four single-byte places is a header this
        # reader does not read (a longer header, or a type that is not an integer)
        if int(pay.max()) + 4 >= buf.shape[0]:
            raise _Bad("a record header outside the group")
        hsize = buf[pay].astype(np.int64)
        s_id, t_topic, t_t = buf[pay + 1], buf[pay + 2], buf[pay + 3]
        if ((hsize | s_id | t_topic | t_t) >= 0x80).any():
            raise _Bad("a record that is not (id, topic_id, timestamp, data)")
        s_data, ln = _varint(buf, pay + 4)
        if ((4 + ln) != hsize).any() or (hsize > local).any():
            raise _Bad("a record that is not (id, topic_id, timestamp, data)")
        if s_id.any():
            raise _Bad("the id is not the rowid alias")
        s_topic: Ints = t_topic.astype(np.int64)
        s_t: Ints = t_t.astype(np.int64)
        width = _width(s_topic)
        body = pay + hsize
        if (hsize + width > local).any():
            raise _Bad("a topic id outside the cell")
        topic = _ints(buf, body, s_topic)
        n = topic.shape[0]
        if spill.any():  # only the topic id of an overflowing row is read
            w: Ints | slice = np.flatnonzero(~spill)
            t = np.zeros(n, dtype=np.int64)
            start = np.zeros(n, dtype=np.int64)
            size = np.zeros(n, dtype=np.int64)
        else:
            w = slice(None)
        tw = _width(s_t[w])
        sd = s_data[w]
        if ((sd < 12) | (sd % 2 != 0)).any():
            raise _Bad("data that is not a blob")
        at = body[w] + width[w]
        tv = _ints(buf, at, s_t[w])
        sv = (sd - 12) // 2
        if (hsize[w] + width[w] + tw + sv != plen[w]).any():
            raise _Bad("record values do not fill the payload")
        if isinstance(w, slice):
            t, start, size = tv, at + tw, sv
        else:
            t[w], start[w], size[w] = tv, at + tw, sv
        return _Group(buf, rowid, topic, t, start, size, spill)

    # ------------------------------------------------------------------ rows
    def batches(
        self, ids: tuple[int, ...], every: bool, size: int, after: int, last: int
    ) -> Generator[tuple[int, RawFrames], None, int | None]:
        """``(topic id, frames)`` pieces of at most ``size`` rows of topics ``ids`` (all rows when
        ``every``), in rowid order; ``after``: the rowid before the first row (the table's
        smallest id - 1), ``last``: its largest id. Returns ``None`` when the whole table was
        read, else the rowid up to which every row was delivered (the SQL path reads the rows
        after it)."""
        want = np.asarray(ids, dtype=np.int64)
        done = after
        fd = os.open(self.path, os.O_RDONLY)

        def load(pg: Ints) -> tuple[_Group, Bools] | None:
            try:
                g = self._parse(*self._read(fd, pg))
            except _Bad:
                return None
            if g.rowid.size > 1 and (np.diff(g.rowid) <= 0).any():
                return None  # keys out of order: not a b-tree this reader understands
            mine = np.ones(g.topic.shape[0], bool) if every else np.isin(g.topic, want)
            return g, mine

        pool = concurrent.futures.ThreadPoolExecutor(1, "gaitdata-sqlpages") if PREFETCH else None
        pending: deque[concurrent.futures.Future[tuple[_Group, Bools] | None]] = deque()
        try:
            try:
                leaves = self.leaves(fd)
            except _Bad:
                return done
            per = max(1, GROUP_BYTES // self.page_size)
            groups = (leaves[k : k + per] for k in range(0, leaves.shape[0], per))
            if pool is not None:
                pending.extend(pool.submit(load, pg) for pg in itertools.islice(groups, PREFETCH))
            while True:
                if pool is None:
                    pg = next(groups, None)
                    if pg is None:
                        break
                    got = load(pg)
                else:
                    if not pending:
                        break
                    got = pending.popleft().result()
                    pending.extend(pool.submit(load, pg) for pg in itertools.islice(groups, 1))
                if got is None:
                    return done
                g, mine = got
                if g.rowid.size == 0:
                    continue
                if g.rowid[0] <= done:
                    return done
                if (mine & g.spill).any():
                    return done  # a wanted row overflows its page: the SQL path reads it
                for cid in ids:
                    idx = np.flatnonzero(mine & (g.topic == cid))
                    for a in range(0, idx.size, size):
                        sl = idx[a : a + size]
                        yield cid, RawFrames(g.t[sl], g.buf, g.start[sl], g.size[sl])
                done = int(g.rowid[-1])
        finally:
            for fut in pending:
                fut.cancel()
            if pool is not None:
                pool.shutdown(wait=True)
            os.close(fd)
        return None if done == last else done


def open_pages(path: Path, db: sqlite3.Connection) -> PageScan | None:
    """The page reader for ``path`` (``db``: an open connection to it), or ``None`` when the
    file or its ``messages`` table is not one it reads (module doc)."""
    try:
        for extra in ("-wal", "-journal"):
            side = path.with_name(path.name + extra)
            if side.exists() and side.stat().st_size > 0:
                return None
        with path.open("rb") as fh:
            head = fh.read(100)
        total = path.stat().st_size
    except OSError:
        return None
    if len(head) < 100 or head[:16] != b"SQLite format 3\x00":
        return None
    page_size = int.from_bytes(head[16:18], "big")
    page_size = 65536 if page_size == 1 else page_size
    usable = page_size - head[20]
    if page_size < 512 or page_size & (page_size - 1) or usable < 480 or total % page_size:
        return None
    try:
        row = db.execute(
            "SELECT rootpage, sql FROM sqlite_master WHERE type = 'table' AND name = 'messages'"
        ).fetchone()
        cols = db.execute("PRAGMA table_info(messages)").fetchall()
    except sqlite3.Error:
        return None
    if row is None or not isinstance(row[0], int) or "WITHOUT ROWID" in str(row[1]).upper():
        return None
    # (cid, name, type, notnull, default, pk): id must be the rowid alias (INTEGER PRIMARY KEY)
    if [c[1] for c in cols] != _COLUMNS or str(cols[0][2]).upper() != "INTEGER" or cols[0][5] != 1:
        return None
    if any(c[5] for c in cols[1:]):
        return None
    return PageScan(path, page_size, usable, total // page_size, int(row[0]))
