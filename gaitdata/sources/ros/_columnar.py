"""Same-layout groups decoded with numpy: the messages whose bytes share the first one's layout
(:mod:`._layout`: same size, same string and sequence lengths) are columns of one buffer.

Up to :data:`~._limits.MAX_LAYOUTS` layouts per batch; the rows left over go message by message
(:mod:`._per_message`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

import gaitdata.sources.ros._limits as _limits
from gaitdata.recording import FieldRef
from gaitdata.sources.ros._base import Backend
from gaitdata.sources.ros._context import Context
from gaitdata.sources.ros._idents import identifying, listed, strings_in
from gaitdata.sources.ros._layout import Layout, column, conforming_mask, parse_path
from gaitdata.sources.ros._select import Selector, parse_selector

__all__ = ["columnar", "same_bytes", "selected_leaf"]


def columnar(
    ctx: Context,
    backend: Backend,
    topic: str,
    wanted: list[FieldRef],
    raws: Sequence[bytes],
    values: dict[FieldRef, NDArray[Any]],
    ok: dict[FieldRef, NDArray[np.bool_]],
) -> NDArray[np.intp]:
    """Decode every group of same-layout messages with numpy; returns the rows left over."""
    meta = backend.topics[topic]
    cdr = meta.wire == "cdr"
    n = len(raws)
    lengths = np.fromiter(map(len, raws), dtype=np.int64, count=n)
    remaining = np.arange(n)
    sels = {r: sel for r in wanted if (sel := parse_selector(r.field)) is not None}
    tokens = {r: parse_path(sels[r].at(0) if r in sels else r.field) for r in wanted}
    for _ in range(_limits.MAX_LAYOUTS):
        if not remaining.size:
            break
        layout = ctx.layout(backend, topic, raws[int(remaining[0])])
        leaf: dict[FieldRef, str | None] = {}
        exact: tuple[int, int] | None = None
        same: list[tuple[int, int]] = []  # byte ranges the selectors' strings occupy
        watch: list[tuple[FieldRef, str, tuple[int, int]]] = []
        for r in wanted:
            canon = ".".join(name + "".join(f"[{i}]" for i in idx) for name, idx in tokens[r])
            if r in sels:
                leaf[r] = selected_leaf(layout, sels[r], same)
                ids = ctx.elements.setdefault(r, set())
                i = 0
                while (k := sels[r].key_at(i)) in layout.strings and len(ids) < _MAX_IDS:
                    ids.update(layout.strings[k][2])
                    i += 1
                continue
            if r.key is None:
                watch += identifying(layout, r, canon)
                watch += listed(layout, raws[int(remaining[0])], r, canon, cdr=cdr)
                leaf[r] = canon if canon in layout.leaves else None
                continue
            parent = canon[
                : len(canon)
                - len(tokens[r][-1][0])
                - sum(len(f"[{i}]") for i in tokens[r][-1][1])
            ]
            names = layout.strings.get(ctx.keylists.get(r, parent + "name"))
            if names is not None and len(ids := ctx.elements.setdefault(r, set())) < _MAX_IDS:
                ids.update(names[2])
            if names is not None:  # the group shares these names' bytes, key found or not
                start, end = names[0], names[1]
                exact = (
                    (start, end) if exact is None else (min(exact[0], start), max(exact[1], end))
                )
            if names is None or r.key not in names[2]:
                leaf[r] = None
                continue
            cand = f"{canon}[{names[2].index(r.key)}]"
            leaf[r] = cand if cand in layout.leaves else None
        cand_rows = remaining[lengths[remaining] == layout.size]
        buf = (
            b"".join(raws) if cand_rows.size == n else b"".join([raws[int(i)] for i in cand_rows])
        )
        mask = conforming_mask(layout, buf, int(cand_rows.size), cdr=cdr, exact=exact)
        if same:
            mask &= same_bytes(buf, int(cand_rows.size), layout.size, same)
        mask[0] = True  # cand_rows[0] is the message the layout was taken from
        rows = cand_rows[mask]
        for r, spath, (start, end) in watch:
            seen = ctx.idents.setdefault((topic, r.field, spath), set())
            seen.update(strings_in(buf, int(cand_rows.size), layout.size, start, end, mask))
        for r in wanted:
            lf = leaf[r]
            if lf is None:
                continue
            col = column(layout, lf, buf, int(cand_rows.size))[mask]
            if r not in values:
                values[r] = np.zeros(n, dtype=col.dtype)
            values[r][rows] = col
            ok[r][rows] = True
        remaining = np.setdiff1d(remaining, rows, assume_unique=True)
        if rows.size * 1000 < n and remaining.size > n // 2:
            break  # layouts vary message by message: columnar decoding does not pay
    return remaining


_MAX_IDS = 64
"""Element identities kept per field for the "none matches" message."""


def selected_leaf(layout: Layout, sel: Selector, same: list[tuple[int, int]]) -> str | None:
    """The leaf ``sel`` picks in ``layout`` (``None``: no element matches). Adds the byte range of
    every element's identifying string to ``same``: a message shares the pick only when all of
    them are equal (same-length names such as wheel_lf / wheel_rf must not pass)."""
    found: str | None = None
    i = 0
    while (k := sel.key_at(i)) in layout.strings:
        start, end, values = layout.strings[k]
        same.append((start, end))
        if found is None and values == [sel.value]:
            cand = sel.at(i)
            found = cand if cand in layout.leaves else None
            if found is None:
                break
        i += 1
    return found


def same_bytes(
    buf: bytes, n: int, stride: int, ranges: list[tuple[int, int]]
) -> NDArray[np.bool_]:
    """Which of ``n`` messages (rows of ``stride`` bytes) equal the first in every byte range."""
    rows = np.frombuffer(buf, dtype=np.uint8, count=n * stride).reshape(n, stride)
    mask = np.ones(n, dtype=bool)
    for start, end in ranges:
        part = rows[:, start:end]
        mask &= np.all(part == part[0], axis=1)
    return mask
