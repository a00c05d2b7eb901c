"""The shared command helpers under their old private-module name (:mod:`gaitdata.commands.common`
is the public home; ``cycles`` and ``tuples`` still import them from here)."""

from __future__ import annotations

from gaitdata.commands.common import merge, parse_sets, print_json, read_toml, to_jsonable, warn

__all__ = ["merge", "parse_sets", "print_json", "read_toml", "to_jsonable", "warn"]
