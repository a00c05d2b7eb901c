"""Byte layout of one serialised ROS message, and columnar decoding over many of them.

A ROS message on the wire is either CDR (ROS 2: a 4-byte encapsulation header, then fields aligned
to their size relative to the end of that header) or the ROS 1 format (packed little-endian, no
alignment). :func:`walk` mirrors rosbags' generated deserialisers (``rosbags/serde/cdr.py``,
``rosbags/serde/ros1.py``) field by field on one raw message and records

* ``leaves``: every numeric primitive as ``path -> (byte offset, numpy dtype)``, with dotted paths
  and ``[i]`` indexes (``wrench.force.z``, ``position[2]``,
  ``transforms[0].transform.translation.x``);
* ``prefixes``: the byte offset and value of every uint32 string length and sequence count;
* ``strings``: the decoded string (sequence) values with their byte range (for ``name`` lists).

Messages of one topic whose byte length equals the sample's and whose uint32 prefixes carry the same
values have, by induction over the fields, exactly the sample's layout: every requested value is
then read for all messages at once with a strided numpy view over the concatenated bytes
(:func:`column`). Everything else falls back to per-message deserialisation by the caller.
"""

from __future__ import annotations

import keyword
import re
import struct
import weakref
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from rosbags.interfaces import Nodetype

__all__ = [
    "NUMERIC",
    "Layout",
    "LayoutError",
    "column",
    "conforming_mask",
    "msg_fields",
    "parse_path",
    "walk",
]

#: numpy dtype (little-endian) of every numeric ROS primitive (``string``, ``float128`` are not).
NUMERIC: dict[str, str] = {
    "bool": "?",
    "byte": "i1",
    "char": "u1",
    "int8": "i1",
    "uint8": "u1",
    "int16": "<i2",
    "uint16": "<u2",
    "int32": "<i4",
    "uint32": "<u4",
    "int64": "<i8",
    "uint64": "<u8",
    "float32": "<f4",
    "float64": "<f8",
}
_SIZE: dict[str, int] = {k: np.dtype(v).itemsize for k, v in NUMERIC.items()}
_SIZE["float128"] = 16
_U32 = struct.Struct("<I")
_TOKEN = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)$")


def msg_fields(ts: Any, typename: str) -> list[tuple[str, Any]]:
    """``ts.get_msgdef(typename).fields`` of a rosbags typestore: (name, field description) per
    field, names normalised as rosbags does (a Python keyword gets a trailing ``_``), without
    generating the type's thirteen (de)serialisers as ``get_msgdef`` does on first use (most of
    ``gait inspect``'s time, issue 31). Kept per typestore; a ``KeyError`` for a type the store
    lacks, as ``get_msgdef``."""
    known = _FIELDS.get(ts)
    if known is None:
        known = _FIELDS[ts] = {}
    fields = known.get(typename)
    if fields is None:
        done = ts.cache.get(typename)
        fields = known[typename] = list(done.fields) if done is not None else [
            (f"{n}_" if keyword.iskeyword(n) else n, d) for n, d in ts.fielddefs[typename][1]
        ]
    return fields


_FIELDS: weakref.WeakKeyDictionary[Any, dict[str, list[tuple[str, Any]]]] = (
    weakref.WeakKeyDictionary()
)


class LayoutError(ValueError):
    """A raw message does not fit its type definition (bounds, terminator or size mismatch)."""


def parse_path(path: str) -> list[tuple[str, list[int]]]:
    """``"a.b[2].c"`` -> ``[("a", []), ("b", [2]), ("c", [])]``; ValueError when malformed."""
    out: list[tuple[str, list[int]]] = []
    for part in path.split("."):
        m = _TOKEN.match(part)
        if m is None:
            if "[i]" in part:  # copied from `gait inspect`, where [i] stands for an index
                raise ValueError(
                    f"{path!r}: [i] stands for an array index in `gait inspect` output; write "
                    f"a number ({path.replace('[i]', '[0]', 1)}), or for a JointState-style "
                    'array, field = "<array>" with key = "<name>"'
                )
            raise ValueError(
                f"malformed field path {path!r} (expected dotted names with [i] indexes)"
            )
        idx = [int(x) for x in re.findall(r"\[(\d+)\]", m.group(2))]
        out.append((m.group(1), idx))
    return out


@dataclass
class Layout:
    """Where everything sits in one serialised message (offsets from the start of the raw bytes)."""

    size: int
    leaves: dict[str, tuple[int, str]] = field(default_factory=dict)
    prefixes: list[tuple[int, int]] = field(default_factory=list)
    strings: dict[str, tuple[int, int, list[str]]] = field(default_factory=dict)


def _basesize(t: str) -> int:
    return _SIZE[t] if t != "string" else 4


def field_align(ts: Any, desc: Any) -> int:
    """The CDR alignment of a field with rosbags' type descriptor ``desc`` (its first scalar's
    size; 4 for strings and sequence lengths)."""
    if desc[0] == Nodetype.BASE:
        return _basesize(desc[1][0])
    if desc[0] == Nodetype.NAME:
        return field_align(ts, msg_fields(ts, desc[1])[0][1])
    if desc[0] == Nodetype.ARRAY:
        return field_align(ts, desc[1][0])
    return 4


def field_align_after(ts: Any, desc: Any) -> int:
    """The alignment the stream is left at after a field (its last scalar's size; 1 after a
    string), as rosbags' deserialiser tracks it."""
    if desc[0] == Nodetype.BASE:
        return 1 if desc[1][0] == "string" else _SIZE[desc[1][0]]
    if desc[0] == Nodetype.NAME:
        return field_align_after(ts, msg_fields(ts, desc[1])[-1][1])
    if desc[0] == Nodetype.ARRAY:
        return field_align_after(ts, desc[1][0])
    return min(4, field_align_after(ts, desc[1][0]))


class _Walker:
    """One pass over one raw message, mirroring rosbags' deserialiser control flow exactly."""

    def __init__(self, typestore: Any, raw: bytes | memoryview, *, cdr: bool) -> None:
        self.ts = typestore
        self.cdr = cdr
        self.base = 4 if cdr else 0
        self.data = memoryview(raw)[self.base :]
        self.layout = Layout(size=len(raw))

    # -- alignment helpers, as rosbags.serde.utils.align / align_after (CDR only) --
    def align(self, desc: Any) -> int:
        return field_align(self.ts, desc)

    def align_after(self, desc: Any) -> int:
        return field_align_after(self.ts, desc)

    def _pad(self, pos: int, a: int) -> int:
        return (pos + a - 1) & -a if self.cdr else pos

    def u32(self, pos: int) -> int:
        if pos < 0 or pos + 4 > len(self.data):
            raise LayoutError(
                f"length prefix at offset {pos + self.base} runs past the message end"
            )
        value: int = _U32.unpack_from(self.data, pos)[0]
        self.layout.prefixes.append((pos + self.base, value))
        return value

    def string(self, pos: int) -> tuple[str, int]:
        n = self.u32(pos)
        end = pos + 4 + n
        if n < int(self.cdr) or end > len(self.data):
            raise LayoutError(f"invalid string length {n} at offset {pos + self.base}")
        if self.cdr:
            if self.data[end - 1] != 0:
                raise LayoutError(f"missing string terminator at offset {end - 1 + self.base}")
            text = bytes(self.data[pos + 4 : end - 1])
        else:
            text = bytes(self.data[pos + 4 : end])
        return text.decode(errors="replace"), end

    def leaf(self, path: str, pos: int, t: str) -> None:
        if pos + _SIZE[t] > len(self.data):
            raise LayoutError(f"field {path} at offset {pos + self.base} runs past the message end")
        if t in NUMERIC:
            self.layout.leaves[path] = (pos + self.base, NUMERIC[t])

    def strings(self, path: str, start: int, end: int, values: list[str]) -> None:
        self.layout.strings[path] = (start + self.base, end + self.base, values)

    def message(self, typename: str, pos: int, prefix: str) -> int:
        fields = msg_fields(self.ts, typename)
        aligned = 8
        for i, (fname, desc) in enumerate(fields):
            path = f"{prefix}{fname}"
            kind = desc[0]
            if kind == Nodetype.NAME:
                pos = self.message(desc[1], pos, path + ".")
                aligned = self.align_after(desc)
            elif kind == Nodetype.BASE:
                t = desc[1][0]
                if t == "string":
                    start = pos
                    text, pos = self.string(pos)
                    self.strings(path, start, pos, [text])
                    aligned = 1
                else:
                    self.leaf(path, pos, t)
                    pos += _SIZE[t]
                    aligned = _SIZE[t]
            elif kind == Nodetype.ARRAY:
                sub, length = desc[1]
                if sub[0] == Nodetype.BASE:
                    t = sub[1][0]
                    if t == "string":
                        start, values = pos, []
                        for idx in range(length):
                            if idx:
                                pos = self._pad(pos, 4)
                            text, pos = self.string(pos)
                            values.append(text)
                        self.strings(path, start, pos, values)
                        aligned = 1
                    else:
                        for idx in range(length):
                            self.leaf(f"{path}[{idx}]", pos + idx * _SIZE[t], t)
                        pos += length * _SIZE[t]
                        aligned = _SIZE[t]
                else:
                    before, after = self.align(sub), self.align_after(sub)
                    for idx in range(length):
                        if before > after:
                            pos = self._pad(pos, before)
                        pos = self.message(sub[1], pos, f"{path}[{idx}].")
                    aligned = after
            else:  # SEQUENCE
                size = self.u32(pos)
                pos += 4
                aligned = 4
                sub = desc[1][0]
                if size > len(self.data):
                    raise LayoutError(
                        f"invalid sequence length {size} at offset {pos - 4 + self.base}"
                    )
                if sub[0] == Nodetype.BASE:
                    t = sub[1][0]
                    if t == "string":
                        start, values = pos, []
                        for _ in range(size):
                            pos = self._pad(pos, 4)
                            text, pos = self.string(pos)
                            values.append(text)
                        self.strings(path, start, pos, values)
                        aligned = 1
                    else:
                        before = self.align(sub)
                        if aligned < before and size:
                            pos = self._pad(pos, before)
                        for idx in range(size):
                            self.leaf(f"{path}[{idx}]", pos + idx * _SIZE[t], t)
                        pos += size * _SIZE[t]
                        aligned = before
                else:
                    before = self.align(sub)
                    for idx in range(size):
                        pos = self._pad(pos, before)
                        pos = self.message(sub[1], pos, f"{path}[{idx}].")
                    aligned = self.align_after(sub)
                aligned = min(4, aligned)
            if i + 1 < len(fields) and aligned < (nxt := self.align(fields[i + 1][1])):
                pos = self._pad(pos, nxt)
                aligned = nxt
        return pos


def walk(typestore: Any, typename: str, raw: bytes | memoryview, *, cdr: bool) -> Layout:
    """Layout of ``raw`` (one serialised ``typename``), checked like rosbags checks it.

    CDR: the encapsulation must be little-endian CDR (``00 01``) and the walk must end within 3
    padding bytes of the message end ("CDR message size mismatch"); ROS 1: it must end exactly at
    the end.
    Raises :class:`LayoutError` otherwise.
    """
    if cdr and (len(raw) < 4 or bytes(raw[:2]) != b"\x00\x01"):
        raise LayoutError("not little-endian CDR (encapsulation header is not 00 01)")
    w = _Walker(typestore, raw, cdr=cdr)
    try:
        end = w.message(typename, 0, "")
    except (struct.error, IndexError) as err:
        raise LayoutError(f"message shorter than its definition: {err}") from err
    total = end + w.base
    if total > len(raw) or (cdr and total + 3 < len(raw)) or (not cdr and total != len(raw)):
        raise LayoutError(
            f"message size mismatch: definition covers {total} bytes, message has {len(raw)}"
        )
    return w.layout


def _strided(buf: bytes, n: int, stride: int, offset: int, dtype: str) -> NDArray[Any]:
    return np.ndarray(
        shape=(n,), dtype=np.dtype(dtype), buffer=buf, offset=offset, strides=(stride,)
    )


def conforming_mask(
    layout: Layout, buf: bytes, n: int, *, cdr: bool, exact: tuple[int, int] | None = None
) -> NDArray[np.bool_]:
    """Which of ``n`` messages of length ``layout.size`` concatenated in ``buf`` share ``layout``.

    Checks every uint32 prefix value at its offset (and, for CDR, the little-endian encapsulation
    ``00 01``); ``exact`` is a byte range that must equal the first message's (a ``name`` list whose
    entries select array elements by key). Shape (n,) bool.
    """
    mask = np.ones(n, dtype=bool)
    if n == 0:
        return mask
    stride = layout.size
    if cdr:
        mask &= _strided(buf, n, stride, 0, "<u2") == 0x0100
    for off, value in layout.prefixes:
        mask &= _strided(buf, n, stride, off, "<u4") == value
    if exact is not None:
        start, end = exact
        rows = np.frombuffer(buf, dtype=np.uint8, count=n * stride).reshape(n, stride)[:, start:end]
        mask &= np.all(rows == rows[0], axis=1)
    return mask


def column(layout: Layout, leaf: str, buf: bytes, n: int) -> NDArray[Any]:
    """Values of ``leaf`` for ``n`` same-layout messages concatenated in ``buf`` (a native copy)."""
    off, dtype = layout.leaves[leaf]
    view = _strided(buf, n, layout.size, off, dtype)
    return view.astype(np.dtype(dtype).newbyteorder("="), copy=True)
