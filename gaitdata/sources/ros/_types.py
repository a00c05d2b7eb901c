"""Type stores for ROS recordings: definitions from the file, ``--msg-dir`` and the ROS 2 fallback.

Also the static view of a message type that mappings are checked against before any data is read:
:func:`check_field` (does ``wrench.force.z`` exist and is it numeric?) and :func:`list_fields`
(every numeric field path, for error messages and ``gait inspect``).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

from rosbags.interfaces import Nodetype

from gaitdata.sources.ros._layout import NUMERIC, msg_fields, parse_path

__all__ = ["build_typestore", "check_field", "has_header", "list_fields", "load_msg_dir"]

_SEP = "=" * 80 + "\n"


def load_msg_dir(msg_dir: Path) -> dict[str, Any]:
    """Parse every ``.msg`` / ``.idl`` under ``msg_dir`` (package = the folder above ``msg/``).

    Raises ValueError naming the file that does not parse.
    """
    from rosbags.typesys import get_types_from_idl, get_types_from_msg

    if not msg_dir.is_dir():
        raise ValueError(f"message definition folder {msg_dir} does not exist")
    typs: dict[str, Any] = {}
    files = sorted([*msg_dir.rglob("*.msg"), *msg_dir.rglob("*.idl")])
    if not files:
        raise ValueError(f"message definition folder {msg_dir} holds no .msg or .idl files")
    for f in files:
        try:
            if f.suffix == ".idl":
                typs.update(get_types_from_idl(f.read_text()))
            else:
                pkg = f.parent.parent.name if f.parent.name == "msg" else f.parent.name
                typs.update(get_types_from_msg(f.read_text(), f"{pkg}/msg/{f.stem}"))
        except Exception as err:  # the parser raises several unrelated types
            raise ValueError(f"{f}: cannot parse message definition: {err}") from err
    return typs


def _parse(definitions: Iterable[tuple[str, str]], msgtype: str) -> dict[str, Any]:
    from rosbags.typesys import get_types_from_idl, get_types_from_msg

    typs: dict[str, Any] = {}
    for fmt, text in definitions:
        if fmt == "msg":
            typs.update(get_types_from_msg(text, msgtype))
        elif fmt == "idl":
            if text.startswith(f"{_SEP}IDL: "):
                for part in text.split(_SEP)[1:]:
                    typs.update(get_types_from_idl(part.split("\n", 1)[1]))
            else:
                typs.update(get_types_from_idl(text))
    return typs


def _check_resolvable(ts: Any, msgtype: str, seen: set[str]) -> None:
    if msgtype in seen:
        return
    seen.add(msgtype)
    for _name, desc in msg_fields(ts, msgtype):
        sub = desc
        while sub[0] in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            sub = sub[1][0]
        if sub[0] == Nodetype.NAME:
            _check_resolvable(ts, sub[1], seen)


def build_typestore(
    topics: dict[str, tuple[str, list[tuple[str, str]]]],
    *,
    ros2_fallback: bool,
    extra: dict[str, Any] | None = None,
) -> tuple[Any, dict[str, str]]:
    """One typestore for ``topics`` (name -> (msgtype, definitions)), and per-topic errors.

    Definitions embedded in the file win over ``extra`` (``--msg-dir``), which wins over the
    standard ROS 2 Humble types used when ``ros2_fallback`` (a bag without definitions).
    Without ``extra``, the store of the same definitions is built once per process (parsing them
    costs ~0.1 s; a source is opened twice by an ingest, and sessions share their definitions):
    callers must not register types into it.
    """
    key = (
        None
        if extra
        else (ros2_fallback, tuple(sorted((t, m, tuple(d)) for t, (m, d) in topics.items())))
    )
    if key is not None and key in _STORES:
        ts, errors = _STORES[key]
        return ts, dict(errors)
    ts, errors = _build(topics, ros2_fallback=ros2_fallback, extra=extra)
    if key is not None:
        if len(_STORES) >= _MAX_STORES:
            _STORES.pop(next(iter(_STORES)))
        _STORES[key] = (ts, dict(errors))
    return ts, errors


_MAX_STORES = 8
_STORES: dict[Any, tuple[Any, dict[str, str]]] = {}


def _build(
    topics: dict[str, tuple[str, list[tuple[str, str]]]],
    *,
    ros2_fallback: bool,
    extra: dict[str, Any] | None,
) -> tuple[Any, dict[str, str]]:
    from rosbags.typesys import Stores, get_typestore

    typs: dict[str, Any] = {}
    if ros2_fallback:
        typs.update(get_typestore(Stores.ROS2_HUMBLE).fielddefs)
    if extra:
        typs.update(extra)
    errors: dict[str, str] = {}
    for topic, (msgtype, defs) in topics.items():
        try:
            typs.update(_parse(defs, msgtype))
        except Exception as err:  # rosbags' parser raises several unrelated types
            first = str(err).strip().splitlines()
            errors[topic] = (
                f"its definition of {msgtype} does not parse "
                f"({first[0] if first else type(err).__name__})"
            )
    ts = get_typestore(Stores.EMPTY)
    ts.register(typs)
    for topic, (msgtype, _defs) in topics.items():
        if topic in errors:
            continue
        if msgtype not in typs:
            errors[topic] = (
                f"no definition of {msgtype} in the file; pass --msg-dir with its .msg/.idl files"
            )
            continue
        try:
            _check_resolvable(ts, msgtype, set())
        except Exception as err:
            errors[topic] = (
                f"its definition of {msgtype} refers to an unknown type {err}; pass --msg-dir"
            )
    return ts, errors


def _is_numeric(desc: Any) -> bool:
    return bool(desc[0] == Nodetype.BASE and desc[1][0] in NUMERIC)


def list_fields(ts: Any, msgtype: str, prefix: str = "", depth: int = 0) -> list[str]:
    """Every numeric field path of ``msgtype`` (``[i]``: sequences, ``[0..n-1]``: long arrays)."""
    out: list[str] = []
    if depth > 8:
        return out
    for name, desc in msg_fields(ts, msgtype):
        path = f"{prefix}{name}"
        kind = desc[0]
        if kind == Nodetype.BASE:
            if _is_numeric(desc):
                out.append(path)
        elif kind == Nodetype.NAME:
            out.extend(list_fields(ts, desc[1], path + ".", depth + 1))
        else:
            sub = desc[1][0]
            n = desc[1][1] if kind == Nodetype.ARRAY else None
            if _is_numeric(sub):
                if n is not None and n <= 12:
                    out.extend(f"{path}[{i}]" for i in range(n))
                elif n is not None:
                    out.append(f"{path}[0..{n - 1}]")
                else:
                    out.append(f"{path}[i]")
            elif sub[0] == Nodetype.NAME:
                out.extend(list_fields(ts, sub[1], f"{path}[i].", depth + 1))
    return out


def has_header(ts: Any, msgtype: str) -> bool:
    """Whether ``msgtype`` has a ``header`` of a Header type carrying ``stamp.sec/nanosec``."""
    for name, desc in msg_fields(ts, msgtype):
        if name == "header" and desc[0] == Nodetype.NAME and desc[1].endswith("/Header"):
            sub = {n: d for n, d in msg_fields(ts, desc[1])}
            stamp = sub.get("stamp")
            if stamp is None or stamp[0] != Nodetype.NAME:
                return False
            names = {n for n, _ in msg_fields(ts, stamp[1])}
            return {"sec", "nanosec"} <= names
    return False


def check_field(
    ts: Any, msgtype: str, field: str, key: str | None
) -> tuple[str | None, str | None]:
    """``(numpy dtype, None)`` when ``field`` (with ``key``) names a numeric value of ``msgtype``,
    else ``(None, what is wrong)``."""
    try:
        tokens = parse_path(field)
    except ValueError as err:
        return None, str(err)
    fields = msg_fields(ts, msgtype)
    desc: Any = None
    where = msgtype
    for pos, (name, idxs) in enumerate(tokens):
        table = dict(fields)
        if name not in table:
            inside = f" (in {where})" if where != msgtype else ""
            return None, f"{msgtype} has no field {name!r}{inside}"
        desc = table[name]
        for i in idxs:
            if desc[0] == Nodetype.ARRAY:
                if i >= desc[1][1]:
                    return None, f"index [{i}] is out of range: {name} has {desc[1][1]} elements"
                desc = desc[1][0]
            elif desc[0] == Nodetype.SEQUENCE:
                desc = desc[1][0]
            else:
                return None, f"{name} is not an array; drop the [{i}]"
        if pos + 1 < len(tokens):
            if desc[0] != Nodetype.NAME:
                return None, f"{name} is not a message, it has no field {tokens[pos + 1][0]!r}"
            where = desc[1]
            fields = msg_fields(ts, desc[1])
    if key is None:
        if _is_numeric(desc):
            return NUMERIC[desc[1][0]], None
        if desc[0] in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            return (
                None,
                f"{field} is an array: add an index ({field}[0]) or a key (JointState name)",
            )
        return None, f"{field} is not numeric"
    if desc[0] not in (Nodetype.ARRAY, Nodetype.SEQUENCE) or not _is_numeric(desc[1][0]):
        return None, f"key needs a numeric array field, {field} is not one"
    names = dict(fields).get("name")
    if (
        names is None
        or names[0] not in (Nodetype.ARRAY, Nodetype.SEQUENCE)
        or names[1][0][1][0] != "string"
    ):
        return None, f"key needs a parallel string list 'name' beside {field}; {where} has none"
    return NUMERIC[desc[1][0][1][0]], None
