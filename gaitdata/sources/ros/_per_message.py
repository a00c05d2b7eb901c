"""The slow path: messages deserialised one at a time (rosbags or ``json``), fields picked from
the objects. It serves every field the columnar decoders do not (selectors, damaged messages)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import SourceError
from gaitdata.recording import FieldRef
from gaitdata.sources.ros._base import Backend
from gaitdata.sources.ros._context import Context
from gaitdata.sources.ros._layout import parse_path
from gaitdata.sources.ros._msg import get
from gaitdata.sources.ros._select import (
    FLAT_INDEX,
    IDENTIFYING,
    KEY_LISTS,
    element_prefixes,
    identities,
    parse_selector,
    select,
)

__all__ = ["per_message"]

_MAX_IDS = 64
"""Element identities kept per field for the "none matches" message."""


def per_message(
    ctx: Context,
    backend: Backend,
    topic: str,
    wanted: list[FieldRef],
    raws: Sequence[bytes],
    rows: NDArray[np.intp],
    values: dict[FieldRef, NDArray[Any]],
    ok: dict[FieldRef, NDArray[np.bool_]],
) -> None:
    """Deserialise ``rows`` one message at a time (rosbags or json) and pick the fields."""
    n = len(raws)
    sels = {r: sel for r in wanted if (sel := parse_selector(r.field)) is not None}
    tokens = {r: parse_path(sels[r].at(0) if r in sels else r.field) for r in wanted}
    watch = {
        r: [p + k for p in element_prefixes(r.field) for k in IDENTIFYING]
        for r in wanted if r not in sels and r.key is None and "[" in r.field
    }
    listed = {
        r: m for r in wanted
        if r not in sels and r.key is None and (m := FLAT_INDEX.match(r.field)) is not None
    }
    picked: dict[FieldRef, list[Any]] = {r: [] for r in wanted}
    got: dict[FieldRef, list[int]] = {r: [] for r in wanted}
    for i in rows:
        try:
            msg = ctx.deserialize(backend, topic, raws[int(i)])
        except Exception as err:  # rosbags / json raise many kinds
            meta = backend.topics[topic]
            raise SourceError(
                f"{ctx.path}: topic {topic}: message {int(i)} cannot be decoded as "
                f"{meta.msgtype}: {err}"
            ) from err
        for r, m in listed.items():
            for cand in KEY_LISTS:
                try:
                    names = get(msg, parse_path(m.group(1) + cand))
                    name = names[int(m.group(3))]
                except (AttributeError, KeyError, IndexError, TypeError, ValueError):
                    continue
                key = (topic, r.field, f"{m.group(1)}{cand}#{m.group(3)}")
                ctx.idents.setdefault(key, set()).add(str(name))
                break
        for r in wanted:
            for spath in watch.get(r, ()):
                try:
                    ident = get(msg, parse_path(spath))
                except (AttributeError, KeyError, IndexError, TypeError, ValueError):
                    continue
                ctx.idents.setdefault((topic, r.field, spath), set()).add(str(ident))
            try:
                if r in sels:
                    v = select(msg, sels[r])
                    if v is None:  # no element matches: no sample from this message
                        ids = ctx.elements.setdefault(r, set())
                        if len(ids) < _MAX_IDS:
                            ids.update(identities(msg, sels[r]))
                        continue
                elif r.key is None:
                    v = get(msg, tokens[r])
                else:
                    arr = get(msg, tokens[r])
                    lst = ctx.keylists.get(r)
                    names = list(get(msg, parse_path(lst) if lst is not None
                                     else [*tokens[r][:-1], ("name", [])]))
                    if r.key not in names and len(ctx.elements.get(r, ())) < _MAX_IDS:
                        ctx.elements.setdefault(r, set()).update(str(x) for x in names)
                    v = arr[names.index(r.key)]
            except (AttributeError, KeyError, IndexError, TypeError, ValueError):
                continue
            if isinstance(v, bool | int | float | np.generic):
                picked[r].append(v)
                got[r].append(int(i))
    for r in wanted:
        if not got[r]:
            continue
        arr = np.asarray(picked[r])
        if arr.dtype.kind == "f" and r in values and values[r].dtype.kind in "iub":
            values[r] = values[r].astype(arr.dtype)
        if r not in values:
            dtype = arr.dtype if arr.dtype.kind != "O" else np.dtype(np.float64)
            values[r] = np.zeros(n, dtype=dtype)
        idx = np.asarray(got[r], dtype=np.intp)
        values[r][idx] = arr.astype(values[r].dtype, copy=False)
        ok[r][idx] = True
