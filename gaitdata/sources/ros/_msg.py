"""Fields of deserialised messages: rosbags objects (attributes) and json documents (dicts)."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import gaitdata.sources.ros._limits as _limits

__all__ = ["get", "json_leaves"]


def get(obj: Any, tokens: list[tuple[str, list[int]]]) -> Any:
    """The value at ``tokens`` (:func:`~._layout.parse_path`) of a message object or dict."""
    for name, idxs in tokens:
        obj = obj[name] if isinstance(obj, dict) else getattr(obj, name)
        for i in idxs:
            obj = obj[i]
    return obj


def json_leaves(obj: Any, prefix: str = "") -> Iterator[str]:
    """Paths of the numeric leaves of a json document (array elements up to MAX_ALL_INDEX)."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from json_leaves(v, f"{prefix}{k}.")
    elif isinstance(obj, list):
        for i, v in enumerate(obj[: _limits.MAX_ALL_INDEX + 1]):
            base = prefix[:-1]
            yield from json_leaves(v, f"{base}[{i}].")
    elif isinstance(obj, bool | int | float):
        yield prefix[:-1]
