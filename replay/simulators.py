"""The simulators of the registry (:mod:`gaitdata.registry`, kind ``simulators``), by name.

A simulator is declared as an entry point whose target is a :class:`replay.simulator.Simulator`
subclass (its class attributes ``spec``, ``description`` and ``paper`` are read without building
one)::

    [project.entry-points."gaitdata.simulators"]
    knee-fsm = "replay.systems.knee_fsm.simulator:KneeFSMSimulator"

or registered at run time with :func:`register` (``factory(config: dict) -> Simulator``). An entry
named ``default`` is an alias, not a simulator of its own: it names (by the same target) the
simulator ``gait replay POLICY`` uses without ``--sim`` (:func:`default_name`). Both reach
:func:`replay.validate`, ``gait replay --sim NAME``, ``gait replay --list-sims`` and
:func:`replay.check_simulator`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from gaitdata import registry
from gaitdata.errors import ConfigError
from gaitdata.problems import ProblemSpec
from replay.simulator import Simulator

__all__ = [
    "DEFAULT",
    "SimulatorInfo",
    "default_name",
    "get",
    "make",
    "names",
    "register",
    "registered",
    "unregister",
]

KIND = "simulators"
DEFAULT = registry.DEFAULT
"""The alias entry naming the default simulator."""


@dataclass(frozen=True)
class SimulatorInfo:
    """A registry entry. ``factory(config) -> Simulator``."""

    name: str
    factory: Callable[[Mapping[str, Any]], Simulator]
    spec: ProblemSpec
    description: str
    paper: str | None = None
    distribution: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "description": self.description,
            "paper": self.paper,
            "problem": self.spec.name,
            "state": self.spec.state_names,
            "action": self.spec.action_names,
            "phases": list(self.spec.phases),
            "distribution": self.distribution,
        }


def _info(entry: registry.Entry) -> SimulatorInfo:
    obj = entry.load()
    if isinstance(obj, SimulatorInfo):
        return obj
    if isinstance(obj, type) and issubclass(obj, Simulator):
        spec = getattr(obj, "spec", None)
        if not isinstance(spec, ProblemSpec) or not obj.description:
            raise ConfigError(
                f"simulator {entry.name!r} ({entry.target}): the class needs a ProblemSpec "
                "`spec` and a one-line `description` class attribute"
            )
        return SimulatorInfo(entry.name, obj, spec, obj.description, obj.paper,
                             entry.distribution)
    raise ConfigError(
        f"simulator {entry.name!r} ({entry.target}): the entry point must name a "
        f"replay.simulator.Simulator subclass, not {type(obj).__name__}"
    )


def register(
    name: str,
    factory: Callable[[Mapping[str, Any]], Simulator],
    *,
    spec: ProblemSpec,
    description: str,
    paper: str | None = None,
    replace: bool = False,
) -> SimulatorInfo:
    """Register a simulator; ConfigError for a name taken (unless ``replace``) or a bad entry."""
    problems = []
    if not isinstance(name, str) or not name or any(c.isspace() for c in name):
        problems.append(f"register: simulator name must be a non-empty word, got {name!r}")
    if not callable(factory):
        problems.append(f"register: factory of {name!r} must be callable")
    if not isinstance(spec, ProblemSpec):
        problems.append(f"register: spec of {name!r} must be a ProblemSpec")
    if not description:
        problems.append(f"register: {name!r} needs a one-line description")
    if not problems and not replace and name in registry.entries(KIND):
        problems.append(f"register: a simulator named {name!r} is registered already")
    if problems:
        raise ConfigError(problems)
    info = SimulatorInfo(name, factory, spec, description.strip(), paper)
    registry.register(KIND, name, obj=info, description=info.description, replace=True)
    return info


def unregister(name: str) -> None:
    """Remove a run-time registration (tests registering a toy one clean up with this)."""
    registry.unregister(KIND, name)


def _entries() -> dict[str, registry.Entry]:
    return registry.named(KIND)


def names() -> list[str]:
    """The names of every simulator (declared, then run-time; the ``default`` alias left out)."""
    return list(_entries())


def registered() -> list[SimulatorInfo]:
    """Every simulator: declared ones (by name), then run-time registrations."""
    return [_info(e) for e in _entries().values()]


def default_name() -> str:
    """The simulator the ``default`` entry names (the first simulator with its target); without
    one, the only simulator there is. ConfigError otherwise."""
    name = registry.default_name(KIND)
    if name is None:
        raise ConfigError(
            "no default simulator is declared (an entry point `default` in group "
            f"gaitdata.{KIND} naming one of {', '.join(_entries()) or 'none'}); pass --sim NAME"
        )
    return name


def get(name: str) -> SimulatorInfo:
    """The entry of ``name``; ConfigError listing the known names."""
    found = _entries()
    if name not in found:
        raise ConfigError(
            f"unknown simulator {name!r}; expected one of {', '.join(found) or 'none'} "
            "(`gait replay --list-sims`)"
        )
    return _info(found[name])


def make(name: str, config: Mapping[str, Any] | None = None) -> Simulator:
    """Build the simulator ``name`` from ``config`` (its options; see ``--list-sims``)."""
    sim = get(name).factory(dict(config or {}))
    if not isinstance(sim, Simulator):
        raise ConfigError(
            f"simulator {name!r}: the factory returned {type(sim).__name__}, "
            "not a replay.simulator.Simulator"
        )
    return sim
