"""Helpers shared by the command modules (standard library only at import time)."""

from __future__ import annotations

import json
import sys
from typing import Any

from gaitdata.util import to_jsonable

__all__ = [
    "merge",
    "parse_sets",
    "print_entries",
    "print_json",
    "read_toml",
    "to_jsonable",
    "warn",
]


def print_json(obj: Any) -> None:
    """Print ``obj`` as indented, strictly valid JSON on stdout."""
    json.dump(to_jsonable(obj), sys.stdout, indent=2, allow_nan=False)
    sys.stdout.write("\n")


def warn(command: str, message: str) -> None:
    """One warning line on stderr."""
    print(f"gait {command}: warning: {message}", file=sys.stderr)


def read_toml(path: Any, what: str = "config") -> dict[str, Any]:
    """A TOML file as a dict; ConfigError naming the file for unreadable or invalid TOML."""
    import tomllib

    from gaitdata.errors import ConfigError

    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except OSError as err:
        raise ConfigError(f"{path}: cannot read the {what} file ({err.strerror})") from err
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{path}: not valid TOML ({err})") from err


def parse_sets(items: list[str] | None, flag: str = "--set") -> dict[str, Any]:
    """``["a.b=1", "c=true", "d=[1, 2]", "e=walk"]`` -> nested dict of TOML values.

    A value is read as a TOML value (numbers, booleans, arrays, quoted strings); anything else is
    taken as a plain string. ConfigError for an item without ``=`` or with an empty key.
    """
    import tomllib

    from gaitdata.errors import ConfigError

    out: dict[str, Any] = {}
    problems = []
    for item in items or []:
        key, sep, raw = item.partition("=")
        key = key.strip()
        if not sep or not key or any(not k for k in key.split(".")):
            problems.append(
                f"{flag} {item!r}: expected key=value (e.g. {flag} cycles_per_update=4)"
            )
            continue
        try:
            value: Any = tomllib.loads(f"v = {raw.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw.strip()
        node = out
        parts = key.split(".")
        for k in parts[:-1]:
            nxt = node.setdefault(k, {})
            if not isinstance(nxt, dict):
                problems.append(f"{flag} {item!r}: {k} is set to a value and used as a table")
                break
            node = nxt
        else:
            node[parts[-1]] = value
    if problems:
        raise ConfigError(problems)
    return out


def merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """``base`` updated by ``over``, tables merged recursively (a new dict)."""
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = merge(out[k], v)
        else:
            out[k] = v
    return out


def print_entries(rows: list[dict[str, Any]], more: Any = None) -> None:
    """One line per registry entry: ``name  description  (papers/…)  [default]``; ``more(row,
    width)``: the extra lines under it."""
    width = max((len(r["name"]) for r in rows), default=4)
    for r in rows:
        paper = f"  (papers/{r['paper']})" if r.get("paper") else ""
        mark = "  [default]" if r.get("default") else ""
        print(f"{r['name']:<{width}}  {r['description']}{paper}{mark}")
        if more is not None:
            print(more(r, width))
