"""One registry shape for every kind of plug-in: a name, a ``"module:attr"`` target, a description.

Modelled on gymnasium's ``register(id, entry_point="pkg.mod:Attr")`` and on
``importlib.metadata.entry_points(group=...)``. Every kind of plug-in — simulators, learners,
ask/tell
optimisers, demos, readers, CLI commands, problem specs and the hooks systems hand to the generic
code — is an :class:`Entry` in one of the groups :data:`KINDS`:

- **Declared** by a distribution in its ``pyproject.toml`` (the project's own built-ins included)::

      [project.entry-points."gaitdata.simulators"]
      my-sim = "my_pkg.sim:MySimulator"

  found through ``importlib.metadata`` the first time a kind is listed; nothing is imported then.
- **Registered at run time** with :func:`register` (a notebook, a test), which wins over a declared
  entry of the same name only with ``replace=True``.

:meth:`Entry.load` imports the target on first use (so ``gait --help`` imports nothing heavy). The
description is the loaded object's ``description`` attribute when it has one, else the first line of
its docstring; :meth:`Entry.describe` loads the target to read it.

This module knows no system and imports nothing above the standard library at module level.
"""

from __future__ import annotations

import importlib
import importlib.metadata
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


def _discover(kind: str) -> dict[str, Entry]:
    """The entry points of group ``gaitdata.<kind>`` of every installed distribution: every kind is
    read in the one scan of the installed metadata that the first call makes (then cached)."""
    with _lock:
        if not _declared:
            _declared.update({k: {} for k in KINDS})
            installed = importlib.metadata.entry_points()
            names: dict[int, str] = {}  # id(dist) -> its name: one METADATA parse per distribution
            for group in KINDS:
                found = _declared[group]
                for ep in installed.select(group=GROUP_PREFIX + group):
                    if ep.name in found:  # the same name declared twice: the first found wins
                        continue
                    dist = getattr(ep, "dist", None)
                    dist_name = None
                    if dist is not None:
                        if id(dist) not in names:
                            names[id(dist)] = dist.metadata["Name"]
                        dist_name = names[id(dist)]
                    target = ep.value.split("[", 1)[0].strip()
                    found[ep.name] = Entry(group, ep.name, target, dist_name)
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
