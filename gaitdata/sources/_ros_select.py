"""Element selection by a string field: ``transforms[child_frame_id=base_link].transform.x``.

An array of stamped elements (``tf2_msgs/TFMessage.transforms``, arrays of detections, of
``DiagnosticStatus`` …) carries different elements in different messages, so a positional
``transforms[0]`` mixes frames. ``name[field=value]`` selects, in every message, the element whose
string ``field`` equals ``value``; a message without such an element contributes no sample.

:func:`parse_selector` splits a field path around its (single) selector; :func:`check_selector`
validates it against a message type; :func:`select` picks the value from a deserialised message;
:func:`element_prefixes` finds the positional element paths of a field (``transforms[0].``) whose
identifying strings the reader watches for changes.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

from rosbags.interfaces import Nodetype

__all__ = [
    "IDENTIFYING",
    "Selector",
    "check_selector",
    "element_prefixes",
    "parse_selector",
    "select",
]

IDENTIFYING: tuple[str, ...] = ("child_frame_id", "header.frame_id", "frame_id", "name", "id")
"""String fields of an array element that name it; a positional index whose element shows more
than one value of these over a recording is reported (it mixes elements)."""

_SEL = re.compile(r"\[\s*([A-Za-z_][A-Za-z0-9_.]*)\s*=\s*([^\]]*?)\s*\]")
_ELEMENT = re.compile(r"\[\d+\]\.")


@dataclass(frozen=True)
class Selector:
    """``array[key=value].rest``: ``array`` the path of the array, ``key`` the string field of an
    element that identifies it, ``rest`` the path inside the element (may be empty)."""

    array: str
    key: str
    value: str
    rest: str

    def at(self, i: int) -> str:
        """The positional path of element ``i``: ``transforms[2].transform.translation.x``."""
        return f"{self.array}[{i}]" + (f".{self.rest}" if self.rest else "")

    def key_at(self, i: int) -> str:
        """The path of element ``i``'s identifying string: ``transforms[2].child_frame_id``."""
        return f"{self.array}[{i}].{self.key}"


def parse_selector(field: str) -> Selector | None:
    """The selector of ``field``, or ``None`` when it has none; ValueError when malformed
    (more than one selector, an empty value, a selector not followed by ``.`` or the end)."""
    found = list(_SEL.finditer(field))
    if not found:
        if "=" in field:
            raise ValueError(
                f"malformed element selector in {field!r}; write name[field=value], e.g. "
                "transforms[child_frame_id=base_link].transform.translation.x"
            )
        return None
    if len(found) > 1:
        raise ValueError(f"{field!r}: one [field=value] selector per field path")
    m = found[0]
    array, tail = field[: m.start()], field[m.end() :]
    value = m.group(2).strip().strip("\"'")
    if not array or not value:
        raise ValueError(f"{field!r}: a selector needs an array before it and a value")
    if tail and not tail.startswith("."):
        raise ValueError(f"{field!r}: a selector must be followed by .field or end the path")
    return Selector(array=array, key=m.group(1), value=value, rest=tail[1:])


def _element_type(ts: Any, msgtype: str, array: str) -> str | None:
    """The message type of the elements of the array at path ``array`` of ``msgtype``."""
    fields = ts.get_msgdef(msgtype).fields
    desc: Any = None
    parts = array.split(".")
    for pos, part in enumerate(parts):
        name = part.split("[", 1)[0]
        table = dict(fields)
        if name not in table:
            return None
        desc = table[name]
        for _ in range(part.count("[")):
            if desc[0] not in (Nodetype.ARRAY, Nodetype.SEQUENCE):
                return None
            desc = desc[1][0]
        if pos + 1 < len(parts):
            if desc[0] != Nodetype.NAME:
                return None
            fields = ts.get_msgdef(desc[1]).fields
    if desc is None or desc[0] not in (Nodetype.ARRAY, Nodetype.SEQUENCE):
        return None
    sub = desc[1][0]
    return str(sub[1]) if sub[0] == Nodetype.NAME else None


def check_selector(ts: Any, msgtype: str, sel: Selector) -> str | None:
    """What is wrong with ``sel`` on ``msgtype`` (``None`` when it fits): the array must be an
    array of messages and ``key`` a string field of its elements."""
    elem = _element_type(ts, msgtype, sel.array)
    if elem is None:
        return f"{sel.array} is not an array of messages; [{sel.key}=...] selects such elements"
    fields = ts.get_msgdef(elem).fields
    strings: list[str] = []
    _string_fields(ts, fields, "", strings, 0)
    if sel.key not in strings:
        have = ", ".join(strings) or "none"
        return f"{sel.key!r} is not a string field of {elem} (its string fields: {have})"
    return None


def _string_fields(ts: Any, fields: Any, prefix: str, out: list[str], depth: int) -> None:
    if depth > 4:
        return
    for name, desc in fields:
        if desc[0] == Nodetype.BASE and desc[1][0] == "string":
            out.append(prefix + name)
        elif desc[0] == Nodetype.NAME:
            _string_fields(ts, ts.get_msgdef(desc[1]).fields, f"{prefix}{name}.", out, depth + 1)


def _attr(obj: Any, path: str) -> Any:
    for part in path.split("."):
        name, *idx = part.replace("]", "").split("[")
        obj = obj[name] if isinstance(obj, dict) else getattr(obj, name)
        for i in idx:
            obj = obj[int(i)]
    return obj


def select(msg: Any, sel: Selector) -> Any:
    """The value ``sel`` picks from a deserialised message (rosbags object or JSON dict), or
    ``None`` when no element matches."""
    for elem in _attr(msg, sel.array):
        if str(_attr(elem, sel.key)) == sel.value:
            return _attr(elem, sel.rest) if sel.rest else elem
    return None


def element_prefixes(field: str) -> list[str]:
    """Positional element paths in ``field``: ``a[0].b[2].c`` -> ``a[0].``, ``a[0].b[2].``."""
    return [field[: m.end()] for m in _ELEMENT.finditer(field)]
