"""Element identities of positional array fields (``transforms[1]``, ``position[1]``).

A field addressed by position mixes elements when the array's order changes between messages. The
decoders watch each element's identifying strings (:data:`~._select.IDENTIFYING`:
``child_frame_id``, ``name`` …) and the entry of a parallel string list (``name[1]`` beside
``position[1]``, :data:`~._select.KEY_LISTS`); :func:`ident_warnings` turns what they saw into one
warning per index whose element changed.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from gaitdata.recording import FieldRef
from gaitdata.sources.ros._layout import Layout
from gaitdata.sources.ros._select import FLAT_INDEX, IDENTIFYING, KEY_LISTS, element_prefixes

__all__ = ["ident_warnings", "identifying", "listed", "order_warning", "strings_in"]


def ident_warnings(path: Path, idents: dict[tuple[str, str, str], set[str]]) -> list[str]:
    """One warning per positional array index whose element changed identity (named by the
    first of :data:`IDENTIFYING` that changed)."""
    out = []
    done: set[tuple[str, str, str]] = set()
    order = {k: i for i, k in enumerate(IDENTIFYING)}
    items = sorted(
        idents.items(),
        key=lambda kv: (kv[0][0], kv[0][1], order.get(kv[0][2].rsplit("].", 1)[-1], -1)),
    )
    for (topic, fld, spath), values in items:
        if "#" in spath:
            if len(values) > 1:
                out.append(order_warning(path, topic, fld, spath, values))
            continue
        prefix, key = spath.rsplit("].", 1)
        if len(values) < 2 or (topic, fld, prefix) in done:
            continue
        done.add((topic, fld, prefix))
        array = prefix.rsplit("[", 1)[0]
        first = sorted(values)
        shown = ", ".join(first[:6]) + (" …" if len(first) > 6 else "")
        rest = fld[len(prefix) + 2 :]
        example = f"{array}[{key}={first[0]}]" + (f".{rest}" if rest else "")
        out.append(
            f"{path}: {topic}:{fld}: {prefix}] is not always the same element: its "
            f"{key} takes {len(values)} values ({shown}), so the series mixes them; select "
            f'one by name, e.g. field = "{example}"'
        )
    return out


def order_warning(path: Path, topic: str, fld: str, spath: str, values: set[str]) -> str:
    """``position[1]`` whose ``name[1]`` changes between messages: it mixes joints."""
    lst, _i = spath.split("#", 1)
    m = FLAT_INDEX.match(fld)
    array = (m.group(1) + m.group(2)) if m is not None else fld
    names = sorted(values)
    shown = ", ".join(names[:6]) + (" …" if len(names) > 6 else "")
    return (
        f"{path}: {topic}:{fld}: the element at this index is not always the same: "
        f"{lst} names it {shown} in different messages, so the series mixes them; select "
        f'one by name, e.g. field = "{array}", key = "{names[0]}"'
    )


def listed(
    layout: Layout, raw: bytes, ref: FieldRef, canon: str, *, cdr: bool
) -> list[tuple[FieldRef, str, tuple[int, int]]]:
    """For ``position[i]`` beside a parallel string list (``name`` …): the byte range of that
    list's entry ``i`` in ``layout`` (watched, so a changing element order is reported)."""
    m = FLAT_INDEX.match(canon)
    if m is None:
        return []
    parent, i = m.group(1), int(m.group(3))
    for cand in KEY_LISTS:
        hit = layout.strings.get(parent + cand)
        if hit is None:
            continue
        start, _end, values = hit
        if i >= len(values):
            return []
        pos = start
        for k in range(i + 1):  # strings: uint32 length, text (CDR: NUL, 4-byte aligned)
            if cdr and k:
                pos += (-(pos - 4)) % 4
            (n,) = struct.unpack_from("<I", raw, pos)
            if k == i:
                return [(ref, f"{parent}{cand}#{i}", (pos, pos + 4 + n))]
            pos += 4 + n
    return []


def identifying(
    layout: Layout, ref: FieldRef, canon: str
) -> list[tuple[FieldRef, str, tuple[int, int]]]:
    """The identifying strings (``child_frame_id``, ``name`` …) of each element ``canon`` indexes
    by position, with their byte ranges in ``layout``."""
    out = []
    for prefix in element_prefixes(canon):
        for k in IDENTIFYING:
            hit = layout.strings.get(prefix + k)
            if hit is not None:
                out.append((ref, prefix + k, (hit[0], hit[1])))
    return out


def strings_in(
    buf: bytes, n: int, stride: int, start: int, end: int, mask: NDArray[np.bool_]
) -> set[str]:
    """The distinct string values in bytes [start, end) (a uint32 length, then the text) of the
    masked rows."""
    rows = np.frombuffer(buf, dtype=np.uint8, count=n * stride).reshape(n, stride)[mask]
    part = np.ascontiguousarray(rows[:, start + 4 : end])
    if not part.size:
        return set()
    distinct = np.unique(part.view(np.dtype((np.void, part.shape[1]))).ravel())
    return {bytes(v).rstrip(b"\0").decode(errors="replace") for v in distinct}
