"""Every :class:`FieldRef` checked against the file's topics and definitions before any message
is decoded: one list of problems (unknown topic -> the file's topics, unknown field -> the type's
numeric fields, unknown key -> the message's ``name`` list). Keys and ``json`` fields are checked
against the first message of their topic.
"""

from __future__ import annotations

import json
from typing import Any

import gaitdata.sources.ros._raw as _raw
from gaitdata.recording import FieldRef
from gaitdata.sources.ros._base import Backend
from gaitdata.sources.ros._context import Context
from gaitdata.sources.ros._layout import parse_path
from gaitdata.sources.ros._msg import get, json_leaves
from gaitdata.sources.ros._select import (
    EXPAND,
    KEY_LISTS,
    check_expand,
    check_selector,
    key_list_path,
    parse_selector,
)
from gaitdata.sources.ros._types import check_field, list_fields

__all__ = ["check_key", "validate"]


def validate(ctx: Context, backend: Backend, refs: list[FieldRef]) -> list[str]:
    """The problems of ``refs`` in this file (empty: all fit). A mapped topic whose definition
    does not parse is reported as ``": mapped topic "`` (the file is at fault, not the mapping).
    Remembers each key ref's string list in ``ctx.keylists``."""
    problems: list[str] = []
    topics = ", ".join(sorted(backend.topics)) or "(none)"
    key_refs: list[FieldRef] = []
    for ref in refs:
        meta = backend.topics.get(ref.topic)
        if meta is None:
            near = [t for t in backend.topics if t.strip("/") == ref.topic.strip("/")]
            hint = f"; did you mean topic = {json.dumps(near[0])}?" if near else ""
            problems.append(
                f"{ctx.path}: unknown topic {ref.topic!r} (for {ref}); the file has: "
                f"{topics}{hint}"
            )
            continue
        err = ctx.schema_error(backend, ref.topic)
        if err is not None:
            problems.append(f"{ctx.path}: mapped topic {ref.topic} cannot be decoded: {err}")
            continue
        if meta.wire == "json":
            continue  # checked against the first message below
        ts = ctx.typestore(backend, meta.wire)[0]
        try:
            sel = parse_selector(ref.field)
        except ValueError as err:
            problems.append(f"{ctx.path}: {ref}: {err}")
            continue
        why = check_selector(ts, meta.msgtype, sel) if sel is not None else None
        if why is None and EXPAND in ref.field:
            why = check_expand(ts, meta.msgtype, ref.field)
        if why is None:
            plain = sel.at(0) if sel is not None else ref.field.replace(EXPAND, "[0]")
            if ref.key is None:
                _dtype, why = check_field(ts, meta.msgtype, plain, None)
            else:
                why = check_key(ctx, ts, meta.msgtype, ref, plain)
        if why is not None:
            fields = ", ".join(list_fields(ts, meta.msgtype)) or "(none)"
            problems.append(
                f"{ctx.path}: {ref}: {why}; numeric fields of {meta.msgtype}: {fields}"
            )
        elif ref.key is not None:
            key_refs.append(ref)
    json_refs = [
        r for r in refs
        if r.topic in backend.topics and backend.topics[r.topic].wire == "json"
        and "=" not in r.field  # a selector may match no element of the first message
    ]
    problems += _first_message_problems(ctx, backend, key_refs + json_refs)
    return problems


def _first_message_problems(ctx: Context, backend: Backend, refs: list[FieldRef]) -> list[str]:
    """Keys and ``json`` fields checked against the first message of their topic."""
    problems: list[str] = []
    need = {r.topic for r in refs}
    first = _raw.first_messages(backend, need)
    for ref in refs:
        raw = first.get(ref.topic)
        if raw is None:
            continue  # reported as "no messages" when read
        try:
            msg = ctx.deserialize(backend, ref.topic, raw)
            if ref.key is not None:
                lst = ctx.keylists.get(ref, "name")
                names = list(get(msg, parse_path(lst)))
                if ref.key not in names:
                    problems.append(
                        f"{ctx.path}: {ref}: key {ref.key!r} is not in the message's "
                        f"{lst.rsplit('.', 1)[-1]} list {names}"
                    )
            else:
                value = get(msg, parse_path(ref.field))
                if not isinstance(value, bool | int | float):
                    problems.append(
                        f"{ctx.path}: {ref}: not a number in the first message ({value!r:.60})"
                    )
        except (KeyError, IndexError, AttributeError, TypeError, ValueError) as err:
            leaves = ", ".join(json_leaves(msg)) if isinstance(msg, dict) else ""
            problems.append(
                f"{ctx.path}: {ref}: not in the first message ({err}); fields: {leaves}"
            )
        except Exception as err:  # deserialisation errors of many kinds
            problems.append(
                f"{ctx.path}: topic {ref.topic}: cannot decode its first message: {err}"
            )
    return problems


def check_key(ctx: Context, ts: Any, msgtype: str, ref: FieldRef, plain: str) -> str | None:
    """What is wrong with ``ref``'s key (``None``: it fits, its string list is remembered in
    ``ctx.keylists``): the field must be a numeric array and a string list (:data:`KEY_LISTS`)
    must sit beside it or in an enclosing message."""
    _dtype, why = check_field(ts, msgtype, plain + "[0]", None)
    if why is not None:
        return f"key needs a numeric array field, {ref.field} is not one ({why})"
    lst = key_list_path(ts, msgtype, ref.field)
    if lst is None:
        return (f"key needs a parallel string list ({', '.join(KEY_LISTS)}) beside "
                f"{ref.field} or in an enclosing message; {msgtype} has none")
    ctx.keylists[ref] = lst
    return None
