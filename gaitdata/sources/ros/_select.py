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

from gaitdata.sources.ros._layout import msg_fields

__all__ = [
    "EXPAND",
    "FLAT_INDEX",
    "IDENTIFYING",
    "KEY_LISTS",
    "Selector",
    "check_expand",
    "check_selector",
    "duration_ns",
    "element_prefixes",
    "identities",
    "key_list_path",
    "parse_selector",
    "select",
    "split_expand",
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
    fields = msg_fields(ts, msgtype)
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
            fields = msg_fields(ts, desc[1])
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
    fields = msg_fields(ts, elem)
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
            _string_fields(ts, msg_fields(ts, desc[1]), f"{prefix}{name}.", out, depth + 1)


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


def identities(msg: Any, sel: Selector) -> list[str]:
    """The identifying strings (``sel.key``) of every element of ``sel.array`` in one message."""
    try:
        return [str(_attr(elem, sel.key)) for elem in _attr(msg, sel.array)]
    except (AttributeError, KeyError, IndexError, TypeError, ValueError):
        return []


FLAT_INDEX = re.compile(r"^((?:.*\.)?)([A-Za-z_][A-Za-z0-9_]*)\[(\d+)\]$")
"""A positional index into a flat array: ``position[1]`` -> (parent ``""``, ``position``, 1); its
entry of a parallel string list (:data:`KEY_LISTS`) names the element (watched for changes)."""


def element_prefixes(field: str) -> list[str]:
    """Positional element paths in ``field``: ``a[0].b[2].c`` -> ``a[0].``, ``a[0].b[2].``."""
    return [field[: m.end()] for m in _ELEMENT.finditer(field)]


# --------------------------------------------------------------------------- key lists, expansion
KEY_LISTS: tuple[str, ...] = ("name", "joint_names", "names")
"""Parallel string lists a ``key`` looks up (beside the field, then in enclosing messages):
``sensor_msgs/JointState.name``, ``trajectory_msgs/JointTrajectory.joint_names`` …"""

EXPAND = "[*]"
"""``points[*].positions``: every element of a trajectory's ``points``, each a sample at the
message time + its ``time_from_start``."""


def key_list_path(ts: Any, msgtype: str, field: str) -> str | None:
    """The path of the string list ``key`` selects by for ``field`` (``[*]`` read as ``[0]``):
    the nearest of :data:`KEY_LISTS` beside the field or in an enclosing message, else None."""
    from gaitdata.sources.ros._layout import parse_path

    try:
        tokens = parse_path(field.replace(EXPAND, "[0]"))
    except ValueError:
        return None
    fields = msg_fields(ts, msgtype)
    levels: list[tuple[str, Any]] = [("", fields)]
    prefix = ""
    for name, idxs in tokens[:-1]:
        table = dict(fields)
        if name not in table:
            return None
        desc = table[name]
        for _ in idxs:
            if desc[0] not in (Nodetype.ARRAY, Nodetype.SEQUENCE):
                return None
            desc = desc[1][0]
        if desc[0] != Nodetype.NAME:
            return None
        prefix += name + "".join(f"[{i}]" for i in idxs) + "."
        fields = msg_fields(ts, desc[1])
        levels.append((prefix, fields))
    for at, level in reversed(levels):
        table = dict(level)
        for cand in KEY_LISTS:
            d = table.get(cand)
            if (d is not None and d[0] in (Nodetype.ARRAY, Nodetype.SEQUENCE)
                    and d[1][0][0] == Nodetype.BASE and d[1][0][1][0] == "string"):
                if EXPAND in field and at.startswith(field.split(EXPAND, 1)[0]):
                    continue  # inside the expanded element: not one list per message
                return str(at + cand)
    return None


def split_expand(field: str) -> tuple[str, str]:
    """``points[*].positions`` -> (``points``, ``positions``); ValueError for more than one."""
    if field.count(EXPAND) != 1:
        raise ValueError(f"{field!r}: one [*] (trajectory points) per field path")
    array, rest = field.split(EXPAND, 1)
    if not array or (rest and not rest.startswith(".")):
        raise ValueError(f"{field!r}: write <array>[*].<field>, e.g. points[*].positions")
    return array, rest[1:]


def check_expand(ts: Any, msgtype: str, field: str) -> str | None:
    """What is wrong with a ``[*]`` field on ``msgtype`` (``None`` when it fits): the array must
    hold messages with a ``time_from_start``."""
    try:
        array, _rest = split_expand(field)
    except ValueError as err:
        return str(err)
    elem = _element_type(ts, msgtype, array)
    if elem is None:
        return f"{array} is not an array of messages; [*] expands trajectory points"
    names = {n for n, _ in msg_fields(ts, elem)}
    if "time_from_start" not in names:
        return (f"[*] expands trajectory points by their time_from_start; the elements of {array} "
                f"({elem}) have none")
    return None


def duration_ns(d: Any) -> int:
    """A ``builtin_interfaces/Duration`` (ROS 2 ``sec``/``nanosec``, ROS 1 ``secs``/``nsecs``) in
    int ns."""
    sec: Any = getattr(d, "sec", None)
    if sec is None:
        sec = getattr(d, "secs", 0)
    nsec: Any = getattr(d, "nanosec", None)
    if nsec is None:
        nsec = getattr(d, "nsecs", 0)
    return int(sec) * 1_000_000_000 + int(nsec)
