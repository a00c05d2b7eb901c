"""Vectorised decoding of many raw ROS messages at once, whatever their byte layouts.

:func:`decode_columns` walks a message type's definition once for a whole :class:`RawFrames`
batch, with one byte position *per message* (an int64 vector) instead of one message at a time.
It mirrors :class:`gaitdata.sources.ros._layout._Walker` (itself a mirror of rosbags'
deserialisers, CDR alignment and ROS 1 packing) operation for operation:

* a string or sequence length prefix is read for every message (:func:`gather`), and each
  message advances by its own length, so strings of different lengths (``frame_id``, ``name``
  lists), numeric
  sequences of different counts (``Float64MultiArray.data``) and sequences of messages of
  different counts (``TFMessage.transforms``) are decoded without per-message Python;
* a sequence of strings or of messages loops over its element index (up to the longest sequence in
  the batch) with a mask of the messages that have that element;
* a ``key`` (JointState-style name selection) is resolved per message by comparing the bytes of
  every name of its string list (``name`` beside the array, or the list the reader found for it,
  e.g. a trajectory's ``joint_names``) with the key's bytes;
* a positional index into identified elements is watched as the same-layout path watches it: the
  distinct values of each identifying string of the indexed element (``transforms[1].
  child_frame_id``, :data:`~._select.IDENTIFYING`) and of a parallel list's entry
  (``name[1]`` beside ``position[1]``, :data:`~._select.KEY_LISTS`) are collected for all
  messages at once (:attr:`Decoded.idents`), so the reader warns when the element changes;
* a requested numeric leaf is gathered for every message that has it (a ``position[3]`` of a
  message with two positions is absent in that message, as in per-message decoding).

A message that does not fit its definition (a length prefix or value past its end, a missing CDR
string terminator, a walk not ending at the message end as rosbags requires, a non little-endian CDR
encapsulation) is *not handled*: the caller decodes it the old way (rosbags per message), which
reports the problem exactly as before. The bytes inside strings are not checked to be UTF-8 (only
numbers are decoded; the layout walk of :mod:`._layout` decodes them with ``errors="replace"``
too), so a ``frame_id`` with a stray byte does not send a message to rosbags, which rejects it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from rosbags.interfaces import Nodetype

from gaitdata.recording import FieldRef
from gaitdata.sources.ros._frames import RawFrames, gather
from gaitdata.sources.ros._layout import (
    NUMERIC,
    field_align,
    field_align_after,
    msg_fields,
    parse_path,
)
from gaitdata.sources.ros._select import FLAT_INDEX, IDENTIFYING, KEY_LISTS, element_prefixes

__all__ = ["LOOP_LIMIT", "MATRIX_MAX_BYTES", "Decoded", "decode_columns", "vector_path"]

#: messages whose sequence of strings / messages is longer than this go the per-message way
LOOP_LIMIT = 1024

_SIZE: dict[str, int] = {k: np.dtype(v).itemsize for k, v in NUMERIC.items()}
_SIZE["float128"] = 16

Bools = NDArray[np.bool_]
Ints = NDArray[np.int64]


def vector_path(ref: FieldRef) -> str | None:
    """The canonical leaf path (``a.b[2].c``) of ``ref`` when the vector decoder can serve it."""
    try:
        tokens = parse_path(ref.field)
    except ValueError:
        return None
    if ref.key is not None and tokens[-1][1]:
        return None
    path = ".".join(name + "".join(f"[{i}]" for i in idx) for name, idx in tokens)
    # only plain dotted names with [i] indexes; any other syntax (element selectors) goes the
    # per-message way
    return path if path == ref.field else None


@dataclass
class Decoded:
    """Result of :func:`decode_columns` over ``N`` messages.

    ``handled`` (N,) bool: the message fits its definition (its values below are final; the others
    must be decoded another way). ``values[ref]`` (N,) in the field's numpy dtype and
    ``present[ref]`` (N,) bool: the handled messages that have the field. ``idents[(ref.field,
    spath)]``: the distinct values, over the handled messages, of a string that identifies the
    element a positional ``ref`` indexes (``spath`` as the same-layout path names it:
    ``transforms[1].child_frame_id``, or ``name#1`` for entry 1 of a parallel list).
    """

    handled: Bools
    values: dict[FieldRef, NDArray[Any]] = field(default_factory=dict)
    present: dict[FieldRef, Bools] = field(default_factory=dict)
    idents: dict[tuple[str, str], set[str]] = field(default_factory=dict)


class _Walk:
    """One vectorised pass; ``pos`` vectors are offsets from each message's data start (after the
    4-byte CDR encapsulation header, as CDR alignment is relative to it)."""

    def __init__(
        self,
        ts: Any,
        frames: RawFrames,
        cdr: bool,
        leaves: dict[str, list[FieldRef]],
        arrays: set[str],
        names: dict[str, set[str]],
        watched: set[str] | None = None,
        entries: dict[str, set[int]] | None = None,
    ) -> None:
        self.ts = ts
        self.cdr = cdr
        self.base = 4 if cdr else 0
        self.size = frames.size
        self.dlen = frames.size - self.base
        self.n = len(frames)
        if not frames.buf.flags.c_contiguous:  # the byte windows below assume a stride of 1
            frames = RawFrames(frames.t_log_ns, np.ascontiguousarray(frames.buf), frames.start,
                               frames.size)
        self.mat = _matrix(frames)
        if self.mat is not None:  # message k = row k: a value at one offset in all rows is a column
            self.width = self.mat.shape[1]
            self.buf = self.mat.reshape(-1)
            self.abs0 = np.arange(self.n, dtype=np.int64) * self.width + self.base
        else:
            self.width = 0
            self.buf = frames.buf
            self.abs0 = frames.start + self.base
        self.ok: Bools = self.dlen >= 0
        if cdr:
            enc = self.read(np.full(self.n, -4, dtype=np.int64), "<u2", self.ok)
            self.ok &= enc == 0x0100
        self.want_leaves = leaves
        self.want_arrays = arrays
        self.want_names = names
        self.want_ranges = watched or set()
        self.want_entries = entries or {}
        self.leaf_values: dict[str, tuple[NDArray[Any], Bools]] = {}
        self.array_info: dict[str, tuple[Ints, Ints, str, Bools]] = {}
        self.key_index: dict[tuple[str, str], Ints] = {}
        # watched string paths: (start, end, rows), the byte range the same-layout path records
        self.ranges: dict[str, tuple[Ints, Ints, Bools]] = {}
        self.visited: dict[str, Bools] = {}  # string lists with watched entries: rows that have it
        self.entry: dict[tuple[str, int], tuple[Ints, Ints, Bools]] = {}  # (text pos, len, rows)

    # -- primitives ------------------------------------------------------------------------
    def read(self, pos: Ints, dtype: str, act: Bools) -> NDArray[Any]:
        """``dtype`` at ``pos`` for the rows ``act & ok`` (others 0); a read past a message's end
        makes that message unhandled."""
        w = np.dtype(dtype).itemsize
        need = act & self.ok
        inside = (pos >= -self.base) & (pos + w <= self.dlen)
        self.ok &= ~need | inside
        good = need & inside
        if self.mat is not None and self.n:
            col = int(pos[0]) + self.base
            if col >= 0 and col + w <= self.width and bool((pos == pos[0]).all()):
                # the column as a strided view of the dtype (unaligned), copied in one pass
                vals = np.ndarray(
                    shape=(self.n,), dtype=dtype, buffer=self.mat, offset=col,
                    strides=(self.width,),
                ).copy()
                if not vals.dtype.isnative:
                    vals = vals.astype(vals.dtype.newbyteorder("="))
                if not good.all():
                    vals[~good] = 0
                return vals
        if self.buf.shape[0] < w:
            self.ok &= ~good
            return np.zeros(self.n, dtype=np.dtype(dtype).newbyteorder("="))
        where = np.where(good, self.abs0 + pos, 0)
        vals = gather(self.buf, where, dtype)
        if not good.all():
            vals[~good] = 0
        return vals

    def pad(self, pos: Ints, a: int) -> Ints:
        return (pos + (a - 1)) & -a if self.cdr else pos

    def align(self, desc: Any) -> int:
        return field_align(self.ts, desc)

    def align_after(self, desc: Any) -> int:
        return field_align_after(self.ts, desc)

    def count(self, pos: Ints, act: Bools) -> Ints:
        """A uint32 length prefix; a count longer than the message makes it unhandled."""
        c = self.read(pos, "<u4", act).astype(np.int64)
        self.ok &= ~act | (c <= self.dlen)
        return c

    def loop_bound(self, c: Ints, act: Bools) -> int:
        """Longest sequence among the live rows; longer than :data:`LOOP_LIMIT` -> unhandled."""
        live = act & self.ok
        self.ok &= ~live | (c <= LOOP_LIMIT)
        live &= self.ok
        return int(c[live].max()) if live.any() else 0

    def string(self, pos: Ints, act: Bools) -> tuple[Ints, Ints]:
        """(text offsets, byte lengths with terminator) of a string; returns the new position."""
        n = self.count(pos, act)
        end = pos + 4 + n
        self.ok &= ~act | ((n >= int(self.cdr)) & (end <= self.dlen))
        if self.cdr:
            term = self.read(end - 1, "u1", act)
            self.ok &= ~act | (term == 0)
        return end, n

    def leaf(self, path: str, pos: Ints, t: str, act: Bools) -> None:
        if path in self.want_leaves and t in NUMERIC:
            self.leaf_values[path] = (self.read(pos, NUMERIC[t], act), act.copy())

    def numbers(self, path: str, pos: Ints, c: Ints, t: str, act: Bools) -> None:
        """A fixed array / sequence of numbers: its wanted ``[i]`` leaves and key targets."""
        if t not in NUMERIC:
            return
        w = _SIZE[t]
        for i in self.want_indices(path):
            has = act & (c > i)
            self.leaf_values[f"{path}[{i}]"] = (self.read(pos + i * w, NUMERIC[t], has), has)
        if path in self.want_arrays:
            self.array_info[path] = (pos.copy(), c.copy(), t, act.copy())

    def want_indices(self, path: str) -> list[int]:
        out = []
        p = path + "["
        for leaf in self.want_leaves:
            if leaf.startswith(p) and leaf.endswith("]") and leaf[len(p) : -1].isdigit():
                out.append(int(leaf[len(p) : -1]))
        return out

    def texts(self, pos: Ints, length: Ints, rows: Bools) -> set[str]:
        """The distinct strings of bytes [pos, pos + length) of ``rows`` (trailing NULs dropped,
        as :func:`._idents.strings_in` does; an empty range gives no value)."""
        out: set[str] = set()
        sel = np.flatnonzero(rows & self.ok & (length > 0))
        if not sel.size:
            return out
        lens = length[sel]
        for width in _distinct(lens).tolist():
            mine = sel[lens == width]
            win = np.lib.stride_tricks.as_strided(
                self.buf, shape=(self.buf.shape[0] - width + 1, width), strides=(1, 1)
            )
            part = win[self.abs0[mine] + pos[mine]]
            other = part[~(part == part[0]).all(axis=1)]
            distinct = [part[0].tobytes()]
            if other.size:
                flat = np.ascontiguousarray(other).view(np.dtype((np.void, width))).ravel()
                distinct += [bytes(v) for v in _distinct(flat)]
            out.update(b.rstrip(b"\0").decode(errors="replace") for b in distinct)
        return out

    def strings(self, path: str, pos: Ints, c: Ints, act: Bools, first_pad: bool) -> Ints:
        """A list of ``c`` strings (per row); records the index of each wanted key (and, for a
        watched path or entry, the byte ranges)."""
        keys = self.want_names.get(path, set())
        found = {k: np.full(self.n, -1, dtype=np.int64) for k in keys}
        start = pos
        entries = self.want_entries.get(path, set())
        if entries:
            self.visited[path] = act.copy()
        for idx in range(self.loop_bound(c, act)):
            a = act & (c > idx)
            p = self.pad(pos, 4) if (first_pad or idx) else pos
            end, ln = self.string(p, a)
            if idx in entries:
                self.entry[(path, idx)] = (p + 4, ln, a)
            for k, kidx in found.items():
                kb = k.encode()
                m = a & self.ok & (ln - int(self.cdr) == len(kb)) & (kidx < 0)
                if kb and m.any():
                    rows = np.flatnonzero(m)
                    win = np.lib.stride_tricks.as_strided(
                        self.buf, shape=(self.buf.shape[0] - len(kb) + 1, len(kb)), strides=(1, 1)
                    )
                    same = (win[self.abs0[rows] + p[rows] + 4] == np.frombuffer(kb, np.uint8)).all(
                        axis=1
                    )
                    m[rows] = same
                kidx[m] = idx
            pos = np.where(a, end, pos)
        for k, kidx in found.items():
            self.key_index[(path, k)] = kidx
        if path in self.want_ranges:
            self.ranges[path] = (start, pos, act.copy())
        return pos

    # -- the walk (same control flow as _layout._Walker.message) -----------------------
    def message(self, typename: str, pos: Ints, prefix: str, act: Bools) -> Ints:
        fields = msg_fields(self.ts, typename)
        aligned = 8
        for i, (fname, desc) in enumerate(fields):
            path = f"{prefix}{fname}"
            kind = desc[0]
            if kind == Nodetype.NAME:
                pos = self.message(desc[1], pos, path + ".", act)
                aligned = self.align_after(desc)
            elif kind == Nodetype.BASE:
                t = desc[1][0]
                if t == "string":
                    end, ln = self.string(pos, act)
                    if path in self.want_ranges:
                        self.ranges[path] = (pos, end, act.copy())
                    if path in self.want_entries:  # a lone string is a list of one
                        self.visited[path] = act.copy()
                        if 0 in self.want_entries[path]:
                            self.entry[(path, 0)] = (pos + 4, ln, act.copy())
                    pos = end
                    aligned = 1
                else:
                    self.leaf(path, pos, t, act)
                    pos = pos + _SIZE[t]
                    aligned = _SIZE[t]
            elif kind == Nodetype.ARRAY:
                sub, length = desc[1]
                if sub[0] == Nodetype.BASE:
                    t = sub[1][0]
                    if t == "string":
                        pos = self.strings(path, pos, np.full(self.n, length), act, False)
                        aligned = 1
                    else:
                        self.numbers(path, pos, np.full(self.n, length), t, act)
                        pos = pos + length * _SIZE[t]
                        aligned = _SIZE[t]
                else:
                    before, after = self.align(sub), self.align_after(sub)
                    for idx in range(length):
                        if before > after:
                            pos = self.pad(pos, before)
                        pos = self.message(sub[1], pos, f"{path}[{idx}].", act)
                    aligned = after
            else:  # SEQUENCE
                c = self.count(pos, act)
                pos = pos + 4
                aligned = 4
                sub = desc[1][0]
                if sub[0] == Nodetype.BASE:
                    t = sub[1][0]
                    if t == "string":
                        pos = self.strings(path, pos, c, act, True)
                        aligned = 1
                    else:
                        before = self.align(sub)
                        if aligned < before:
                            pos = np.where(c > 0, self.pad(pos, before), pos)
                        self.numbers(path, pos, c, t, act)
                        pos = pos + c * _SIZE.get(t, 0)
                        aligned = before
                else:
                    before = self.align(sub)
                    for idx in range(self.loop_bound(c, act)):
                        a = act & (c > idx)
                        p = self.pad(pos, before)
                        pos = np.where(a, self.message(sub[1], p, f"{path}[{idx}].", a), pos)
                    aligned = self.align_after(sub)
                aligned = min(4, aligned)
            if i + 1 < len(fields) and aligned < (nxt := self.align(fields[i + 1][1])):
                pos = self.pad(pos, nxt)
                aligned = nxt
        return pos


#: messages up to this many bytes are first copied into one (N, longest) byte matrix
MATRIX_MAX_BYTES = 4096


def _matrix(frames: RawFrames) -> NDArray[np.uint8] | None:
    """The messages as rows of an (N, longest message) uint8 matrix (zero padded), or None for
    long messages (images, point clouds: their few fields are gathered from the buffer)."""
    n = len(frames)
    if n == 0:
        return None
    width = int(frames.size.max())
    if width == 0 or width > MATRIX_MAX_BYTES:
        return None
    buf = frames.buf
    if buf.shape[0] < width:
        mat = np.zeros((n, width), dtype=np.uint8)
        for k in range(n):
            s, z = int(frames.start[k]), int(frames.size[k])
            mat[k, :z] = buf[s : s + z]
        return mat
    # rows as items of ``width`` bytes starting at every byte (``buf`` is contiguous: _Walk)
    items = np.ndarray(
        shape=(buf.shape[0] - width + 1,), dtype=np.dtype((np.void, width)), buffer=buf,
        strides=(1,),
    )

    def rows(at: NDArray[np.int64]) -> NDArray[np.uint8]:
        return items[at].view(np.uint8).reshape(-1, width)

    fits = frames.start + width <= buf.shape[0]
    if fits.all():
        return rows(frames.start)
    mat = np.zeros((n, width), dtype=np.uint8)
    mat[fits] = rows(frames.start[fits])
    for k in np.flatnonzero(~fits).tolist():  # the last messages of the buffer only
        s, z = int(frames.start[k]), int(frames.size[k])
        mat[k, :z] = buf[s : s + z]
    return mat


def _key_list(ref: FieldRef, path: str, key_lists: Mapping[FieldRef, str]) -> str:
    """The string list ``ref``'s key is looked up in: the reader's choice, else ``name`` beside."""
    last = path.rsplit(".", 1)[-1]
    return key_lists.get(ref, path[: len(path) - len(last)] + "name")


def decode_columns(
    ts: Any,
    msgtype: str,
    frames: RawFrames,
    refs: list[FieldRef],
    *,
    cdr: bool,
    key_lists: Mapping[FieldRef, str] | None = None,
) -> Decoded:
    """Decode ``refs`` (served by :func:`vector_path`) of every message in ``frames`` (module doc).

    ``key_lists``: per key ref, the path of the string list its key is looked up in (default:
    ``name`` beside the array). Positional refs into identified elements fill
    :attr:`Decoded.idents`. Raises ``KeyError`` / ``IndexError`` only for a type store that does
    not know ``msgtype``.
    """
    lists = key_lists or {}
    leaves: dict[str, list[FieldRef]] = {}
    arrays: set[str] = set()
    names: dict[str, set[str]] = {}
    paths: dict[FieldRef, str] = {}
    watched: set[str] = set()
    entries: dict[str, set[int]] = {}
    for r in refs:
        path = vector_path(r)
        if path is None:
            raise ValueError(f"{r}: not served by the vector decoder")
        paths[r] = path
        if r.key is None:
            leaves.setdefault(path, []).append(r)
            watched.update(p + k for p in element_prefixes(path) for k in IDENTIFYING)
            if (m := FLAT_INDEX.match(path)) is not None:
                for cand in KEY_LISTS:
                    entries.setdefault(m.group(1) + cand, set()).add(int(m.group(3)))
        else:
            arrays.add(path)
            names.setdefault(_key_list(r, path, lists), set()).add(r.key)
    w = _Walk(ts, frames, cdr, leaves, arrays, names, watched, entries)
    n = w.n
    end = w.message(msgtype, np.zeros(n, dtype=np.int64), "", np.ones(n, dtype=bool))
    total = end + w.base
    fits = total <= w.size
    fits &= (total + 3 >= w.size) if cdr else (total == w.size)
    w.ok &= fits
    out = Decoded(handled=w.ok)
    for r, path in paths.items():
        if r.key is None:
            got = w.leaf_values.get(path)
            if got is not None:
                out.values[r], out.present[r] = got[0], got[1] & w.ok
            _watch(w, r, path, out.idents)
            continue
        info = w.array_info.get(path)
        kidx = w.key_index.get((_key_list(r, path, lists), r.key or ""))
        if info is None or kidx is None:
            continue
        pos, c, t, act = info
        has = act & w.ok & (kidx >= 0) & (kidx < c)
        vals = w.read(pos + np.where(has, kidx, 0) * _SIZE[t], NUMERIC[t], has)
        out.values[r], out.present[r] = vals, has & w.ok
    return out


def _watch(w: _Walk, ref: FieldRef, path: str, idents: dict[tuple[str, str], set[str]]) -> None:
    """The identifying strings of the element(s) positional ``ref`` indexes, as the same-layout
    path collects them (:func:`._idents.identifying` / ``listed``): the byte range
    of each :data:`IDENTIFYING` string of an indexed element; for ``a[i]``, entry ``i`` of the
    first :data:`KEY_LISTS` list beside ``a`` that a message has (a message whose list is
    shorter gives no value)."""
    for prefix in element_prefixes(path):
        for k in IDENTIFYING:
            got = w.ranges.get(prefix + k)
            if got is not None:
                start, end, rows = got
                seen = idents.setdefault((ref.field, prefix + k), set())
                seen.update(w.texts(start + 4, end - start - 4, rows))
    m = FLAT_INDEX.match(path)
    if m is None:
        return
    parent, i = m.group(1), int(m.group(3))
    taken = np.zeros(w.n, dtype=bool)
    for cand in KEY_LISTS:
        visited = w.visited.get(parent + cand)
        if visited is None:
            continue
        mine = visited & ~taken
        taken |= visited
        got = w.entry.get((parent + cand, i))
        if got is not None and (rows := mine & got[2] & w.ok).any():
            seen = idents.setdefault((ref.field, f"{parent}{cand}#{i}"), set())
            seen.update(w.texts(got[0], got[1], rows))


def _distinct(a: NDArray[Any]) -> NDArray[Any]:
    """``np.unique(a)`` of a 1-D array without NaN (ints, byte strings), by a sort: ``np.unique``
    imports ``numpy.ma`` (~15 ms of ``gait inspect``'s start, issue 31)."""
    s = np.sort(a)
    keep = np.ones(len(s), dtype=bool)
    keep[1:] = s[1:] != s[:-1]
    return s[keep]
