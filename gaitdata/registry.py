"""One registry shape for every kind of plug-in: a name, a ``"module:attr"`` target, a description.

Modelled on gymnasium's ``register(id, entry_point="pkg.mod:Attr")`` and on
``importlib.metadata.entry_points(group=...)``. Every kind of plug-in — simulators, learners,
ask/tell
optimisers, demos, readers, CLI commands, problem specs and the hooks systems hand to the generic
code — is an :class:`Entry` in one of the groups :data:`KINDS`:

- **Declared** by a distribution in its ``pyproject.toml`` (the project's own built-ins included)::

      [project.entry-points."gaitdata.simulators"]
      my-sim = "my_pkg.sim:MySimulator"

  found the first time a kind is listed, in one scan of the ``*.dist-info`` / ``*.egg-info``
  folders on ``sys.path`` that reads what ``importlib.metadata.entry_points()`` reads (the first
  distribution of a name on the path wins; its ``entry_points.txt``; its ``Name`` header) without
  importing ``importlib.metadata`` and ``email`` (≈ 30–60 ms that every ``gait`` command paid,
  issue 31); a path entry that is a zip file or holds ``.egg`` folders is read by
  ``importlib.metadata`` itself. Nothing is imported then.
- **Registered at run time** with :func:`register` (a notebook, a test), which wins over a declared
  entry of the same name only with ``replace=True``.

:meth:`Entry.load` imports the target on first use (so ``gait --help`` imports nothing heavy). The
description is the loaded object's ``description`` attribute when it has one, else the first line of
its docstring; :meth:`Entry.describe` loads the target to read it.

This module knows no system and imports nothing above the standard library at module level.
"""

from __future__ import annotations

import importlib
import os
import re
import sys
import threading
from dataclasses import dataclass, field
from typing import Any

from gaitdata.errors import ConfigError

__all__ = [
    "DEFAULT",
    "GROUP_PREFIX",
    "KINDS",
    "Entry",
    "default_name",
    "entries",
    "get",
    "hook",
    "load",
    "named",
    "names",
    "register",
    "unregister",
]

GROUP_PREFIX = "gaitdata."
"""Entry-point groups are ``gaitdata.<kind>``."""

KINDS: tuple[str, ...] = (
    "simulators",
    "learners",
    "optimizers",
    "demos",
    "readers",
    "commands",
    "problems",
    "hooks",
)
"""Every kind of plug-in. ``hooks`` are named ``<problem>.<hook>`` (e.g.
``knee-fsm.cycle_metrics``)."""


@dataclass
class Entry:
    """One plug-in: ``name`` in ``kind``, loaded from ``target`` = ``"module:attr"`` on demand.

    ``distribution`` names the installed distribution that declared it (``None``: registered at run
    time); ``obj`` is set instead of ``target`` for an object registered directly.
    """

    kind: str
    name: str
    target: str
    distribution: str | None = None
    description: str | None = None
    _obj: Any = field(default=None, repr=False, compare=False)
    _loaded: bool = field(default=False, repr=False, compare=False)

    def load(self) -> Any:
        """Import the target (once) and return the object it names; ConfigError when it cannot."""
        if not self._loaded:
            module_name, _, attr = self.target.partition(":")
            where = f"{self.kind} entry {self.name!r} ({self.target}"
            where += f", from {self.distribution})" if self.distribution else ")"
            try:
                obj: Any = importlib.import_module(module_name)
                for part in attr.split(".") if attr else []:
                    obj = getattr(obj, part)
            except ImportError as err:
                raise ConfigError(
                    f"{where}: cannot import {module_name!r}: {err}; install the extra or the "
                    "distribution that provides it"
                ) from err
            except AttributeError as err:
                raise ConfigError(f"{where}: {module_name!r} has no attribute {attr!r}") from err
            self._obj, self._loaded = obj, True
        return self._obj

    def describe(self) -> str:
        """The one-line description (loads the target when none was declared)."""
        if self.description is None:
            obj = self.load()
            text = getattr(obj, "description", None)
            if not isinstance(text, str) or not text.strip():
                text = (getattr(obj, "__doc__", None) or "").strip()
            self.description = text.strip().splitlines()[0].strip() if text.strip() else ""
        return self.description

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "name": self.name,
            "target": self.target,
            "distribution": self.distribution,
            "description": self.describe(),
        }


_lock = threading.RLock()
_declared: dict[str, dict[str, Entry]] = {}
_runtime: dict[str, dict[str, Entry]] = {kind: {} for kind in KINDS}


def _check_kind(kind: str) -> None:
    if kind not in KINDS:
        raise ConfigError(f"registry: unknown kind {kind!r}; expected one of {', '.join(KINDS)}")


def _normalize(name: str) -> str:
    """A distribution name as ``importlib.metadata`` compares them (PEP 503, ``-`` as ``_``)."""
    return re.sub(r"[-_.]+", "-", name).lower().replace("-", "_")


def _read_text(path: str) -> str | None:
    try:
        with open(path, encoding="utf-8") as fh:
            return fh.read()
    except (FileNotFoundError, IsADirectoryError, NotADirectoryError, PermissionError):
        return None


def _metadata_name(info: str) -> str | None:
    """The ``Name`` header of a distribution's METADATA (or PKG-INFO) in folder ``info``."""
    text = _read_text(os.path.join(info, "METADATA")) or _read_text(os.path.join(info, "PKG-INFO"))
    for line in (text or "").splitlines():
        if not line.strip():
            break  # the end of the headers
        key, sep, value = line.partition(":")
        if sep and key.strip().lower() == "name":
            return value.strip()
    return None


def _entry_point_lines(text: str) -> list[tuple[str, str, str]]:
    """``(group, name, value)`` of an ``entry_points.txt``, read as ``importlib.metadata`` reads
    it: stripped lines, ``#`` comments, ``[group]`` headers, ``name = value``."""
    out = []
    group = None
    for line in map(str.strip, text.splitlines()):
        if not line or line.startswith("#"):
            continue
        if line.startswith("[") and line.endswith("]"):
            group = line.strip("[]")
        elif group is not None and "=" in line:
            name, _, value = line.partition("=")
            out.append((group, name.strip(), value.strip()))
    return out


def _scan_path() -> list[tuple[str, str, str, str | None]] | None:
    """``(group, name, value, distribution)`` of every ``gaitdata.*`` entry point of the
    distributions on ``sys.path``, in ``importlib.metadata``'s order; ``None`` when a path entry
    needs ``importlib.metadata`` itself (a zip file, ``.egg`` folders, an unusual folder name)."""
    seen: set[str] = set()
    out: list[tuple[str, str, str, str | None]] = []
    for root in sys.path:
        try:
            children = os.listdir(root or ".")
        except OSError:
            if os.path.isfile(root):
                return None  # a zip on the path
            continue
        infos: dict[str, list[str]] = {}
        for child in children:
            low = child.lower()
            if low.endswith(".egg") or (root.lower().endswith(".egg") and low == "egg-info"):
                return None
            if low.endswith((".dist-info", ".egg-info")):
                if not child.endswith((".dist-info", ".egg-info")):
                    return None  # importlib.metadata then reads the name from METADATA
                infos.setdefault(_normalize(low.rpartition(".")[0].partition("-")[0]), []).append(
                    os.path.join(root, child)
                )
        for normalized, paths in infos.items():
            for info in paths:
                if normalized in seen:
                    continue
                seen.add(normalized)
                text = _read_text(os.path.join(info, "entry_points.txt"))
                if not text or GROUP_PREFIX not in text:
                    continue
                lines = [r for r in _entry_point_lines(text) if r[0].startswith(GROUP_PREFIX)]
                if lines:
                    dist_name = _metadata_name(info)
                    out += [(group, name, value, dist_name) for group, name, value in lines]
    return out


def _scan_metadata() -> list[tuple[str, str, str, str | None]]:
    """What :func:`_scan_path` returns (by kind, then in path order), read by
    ``importlib.metadata``."""
    import importlib.metadata

    out: list[tuple[str, str, str, str | None]] = []
    names: dict[int, str] = {}  # id(dist) -> its name: one METADATA parse per distribution
    installed = importlib.metadata.entry_points()
    for kind in KINDS:
        for ep in installed.select(group=GROUP_PREFIX + kind):
            dist = getattr(ep, "dist", None)
            dist_name = None
            if dist is not None:
                if id(dist) not in names:
                    names[id(dist)] = dist.metadata["Name"]
                dist_name = names[id(dist)]
            out.append((ep.group, ep.name, ep.value, dist_name))
    return out


def _discover(kind: str) -> dict[str, Entry]:
    """The entry points of group ``gaitdata.<kind>`` of every installed distribution: every kind is
    read in the one scan of the installed metadata that the first call makes (then cached)."""
    with _lock:
        if not _declared:
            _declared.update({k: {} for k in KINDS})
            installed = _scan_path()
            if installed is None:
                installed = _scan_metadata()
            for group, name, value, dist_name in installed:
                found = _declared.get(group[len(GROUP_PREFIX):])
                if found is None or name in found:  # declared twice: the first found wins
                    continue
                target = value.split("[", 1)[0].strip()
                found[name] = Entry(group[len(GROUP_PREFIX):], name, target, dist_name)
        return _declared[kind]


def entries(kind: str) -> dict[str, Entry]:
    """Every entry of ``kind`` by name: declared ones in name order, then run-time registrations."""
    _check_kind(kind)
    out = dict(sorted(_discover(kind).items()))
    out.update(_runtime[kind])
    return out


DEFAULT = "default"
"""An entry of this name is an alias: it names (by the same target) the default of its kind."""


def named(kind: str) -> dict[str, Entry]:
    """:func:`entries` without the :data:`DEFAULT` alias."""
    return {n: e for n, e in entries(kind).items() if n != DEFAULT}


def default_name(kind: str) -> str | None:
    """The entry the :data:`DEFAULT` alias of ``kind`` names (the first with its target); without
    an alias, the only entry there is; ``None`` when neither decides."""
    alias = entries(kind).get(DEFAULT)
    others = named(kind)
    if alias is not None:
        return next((n for n, e in others.items() if e.target == alias.target), None)
    return next(iter(others)) if len(others) == 1 else None


def names(kind: str) -> list[str]:
    """The names of :func:`entries`, in the same order."""
    return list(entries(kind))


def get(kind: str, name: str) -> Entry:
    """The entry ``name`` of ``kind``; ConfigError listing the known names."""
    found = entries(kind)
    if name not in found:
        known = ", ".join(found) or "none"
        raise ConfigError(f"unknown {kind[:-1]} {name!r}; expected one of {known}")
    return found[name]


def load(kind: str, name: str) -> Any:
    """``get(kind, name).load()``."""
    return get(kind, name).load()


def register(
    kind: str,
    name: str,
    target: str | None = None,
    *,
    obj: Any = None,
    description: str | None = None,
    replace: bool = False,
) -> Entry:
    """Register ``name`` in ``kind`` at run time, by ``target`` (``"module:attr"``) or ``obj``.

    ConfigError for a name that is not a single word, a malformed target, neither or both of
    ``target`` / ``obj``, or a name already known (declared or registered) unless ``replace``.
    """
    _check_kind(kind)
    problems = []
    if not isinstance(name, str) or not name or any(c.isspace() for c in name):
        problems.append(f"register: a {kind[:-1]} name must be a non-empty word, got {name!r}")
    if (target is None) == (obj is None):
        problems.append(f"register: {name!r} needs exactly one of target='module:attr' or obj=")
    elif target is not None and (":" not in target or target.startswith(":")):
        problems.append(f"register: target of {name!r} must be 'module:attr', got {target!r}")
    if not replace and name in entries(kind):
        problems.append(f"register: a {kind[:-1]} named {name!r} is registered already")
    if problems:
        raise ConfigError(problems)
    entry = Entry(kind, name, target or f"<object {obj!r}>", None, description)
    if obj is not None:
        entry._obj, entry._loaded = obj, True
    with _lock:
        _runtime[kind][name] = entry
    return entry


def unregister(kind: str, name: str) -> None:
    """Forget a run-time registration (tests that register a toy plug-in clean up with this)."""
    _check_kind(kind)
    with _lock:
        _runtime[kind].pop(name, None)


def hook(problem: str, name: str) -> Any:
    """The hook ``name`` a system registered for ``problem`` (entry ``<problem>.<name>`` of kind
    ``hooks``), loaded; ``None`` when the system registered none (the caller's generic default)."""
    entry = entries("hooks").get(f"{problem}.{name}")
    return None if entry is None else entry.load()
