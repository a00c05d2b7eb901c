"""The demos of the registry (:mod:`gaitdata.registry`, kind ``demos``): ``gait demo [NAME]`` runs
one system's whole loop on an embedded default.

A demo is a function
``run(out: Path, *, seed: int, quick: bool, options: dict, log: Callable[[str], None]) -> int``
(the exit status: 0 every gate passed, 1 one failed); ``options`` come from ``--set key=value``
and a demo refuses keys it does not know. It is declared as an entry point::

    [project.entry-points."gaitdata.demos"]
    my-demo = "my_pkg.demo:run"

or registered at run time with :func:`register_demo`. Its one-line description is the function's
``description`` attribute, else the first line of its module's docstring (a leading
````gait demo NAME``:`` dropped), else of its own; its paper the ``paper`` attribute, else the
first ``papers/<file>.txt`` its module's docstring cites, else the paper of a simulator declared
from the same package. The entry named ``default`` is an alias:
it names (by the same target) the demo ``gait demo`` runs without a name (:func:`default_name`).
"""

from __future__ import annotations

import re
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from gaitdata import registry
from gaitdata.errors import ConfigError

__all__ = [
    "DEFAULT",
    "DemoInfo",
    "default_name",
    "get_demo",
    "register_demo",
    "registered_demos",
]

KIND = "demos"
DEFAULT = registry.DEFAULT
"""The alias entry naming the default demo."""

DemoRun = Callable[..., int]

_PAPER = re.compile(r"papers/([\w.-]+\.txt)")
_LEAD = re.compile(r"^``gait demo[^`]*``\s*:\s*")


@dataclass(frozen=True)
class DemoInfo:
    """A demo: its name, run function, one-line description, paper and distribution."""

    name: str
    run: DemoRun
    description: str
    paper: str | None = None
    distribution: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "description": self.description,
            "paper": self.paper,
            "distribution": self.distribution,
        }


def _first_line(text: str | None) -> str:
    lines = [ln.strip() for ln in (text or "").strip().splitlines()]
    return _LEAD.sub("", lines[0]) if lines and lines[0] else ""


def _info(entry: registry.Entry) -> DemoInfo:
    obj = entry.load()
    if isinstance(obj, DemoInfo):
        return obj
    if not callable(obj):
        raise ConfigError(
            f"demo {entry.name!r} ({entry.target}): the entry point must name a run function, "
            f"not {type(obj).__name__}"
        )
    module_doc = getattr(sys.modules.get(getattr(obj, "__module__", "") or ""), "__doc__", None)
    description = getattr(obj, "description", None)
    if not isinstance(description, str) or not description.strip():
        description = _first_line(module_doc) or _first_line(getattr(obj, "__doc__", None))
    paper = getattr(obj, "paper", None)
    if not isinstance(paper, str):
        found = _PAPER.search(module_doc or "") or _PAPER.search(getattr(obj, "__doc__", "") or "")
        paper = found.group(1) if found else _sibling_paper(getattr(obj, "__module__", "") or "")
    return DemoInfo(entry.name, obj, description.strip(), paper, entry.distribution)


def _sibling_paper(module: str) -> str | None:
    """The paper of a simulator declared from the same package as the demo's module."""
    from replay import simulators

    package = module.rpartition(".")[0]
    if not package:
        return None
    for name, entry in registry.entries(simulators.KIND).items():
        if name != simulators.DEFAULT and entry.target.startswith(package + "."):
            return simulators.get(name).paper
    return None


def register_demo(
    name: str, run: DemoRun, *, description: str, paper: str | None = None, replace: bool = False
) -> DemoInfo:
    """Register a demo at run time; ConfigError when the name is taken (unless ``replace``)."""
    if not callable(run) or not description:
        raise ConfigError(f"register_demo: {name!r} needs a callable run and a description")
    if name in registry.entries(KIND) and not replace:
        raise ConfigError(f"register_demo: a demo named {name!r} is registered already")
    info = DemoInfo(name, run, description.strip(), paper)
    registry.register(KIND, name, obj=info, description=info.description, replace=True)
    return info


def _entries() -> dict[str, registry.Entry]:
    return registry.named(KIND)


def registered_demos() -> list[DemoInfo]:
    """Every demo (declared by any installed distribution, then run-time registrations)."""
    return [_info(e) for e in _entries().values()]


def default_name() -> str:
    """The demo the ``default`` entry names (the first with its target); without one, the only
    demo there is. ConfigError otherwise."""
    name = registry.default_name(KIND)
    if name is None:
        raise ConfigError(
            f"gait demo: no default demo is declared (an entry point `default` in group "
            f"gaitdata.{KIND}); name one of {', '.join(_entries()) or 'none'}"
        )
    return name


def get_demo(name: str | None) -> DemoInfo:
    """The demo ``name`` (``None``: :func:`default_name`); ConfigError listing the known ones."""
    key = default_name() if name is None else name
    found = _entries()
    if key not in found:
        raise ConfigError(
            f"gait demo: unknown system {key!r}; expected one of {', '.join(found) or 'none'}"
        )
    return _info(found[key])
