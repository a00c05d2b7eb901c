"""The simulator registry: every simulator by name, with its spec, description and paper.

``register(name, factory, spec=…, description=…, paper=…)`` makes a simulator known to
:func:`replay.validate`, ``gait replay --sim NAME``, ``gait replay --list-sims`` and the
``check_env`` test. ``factory(config: dict) -> Simulator`` builds one from a configuration
mapping. Registering from outside the package (a test, a plugin) needs no edit inside it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from gaitdata.errors import ConfigError
from gaitdata.problems import ProblemSpec
from replay.sims.base import Simulator

__all__ = ["SimulatorInfo", "get", "make", "register", "registered", "unregister"]


@dataclass(frozen=True)
class SimulatorInfo:
    """A registry entry. ``factory(config) -> Simulator``."""

    name: str
    factory: Callable[[Mapping[str, Any]], Simulator]
    spec: ProblemSpec
    description: str
    paper: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "description": self.description,
            "paper": self.paper,
            "problem": self.spec.name,
            "state": self.spec.state_names,
            "action": self.spec.action_names,
            "phases": list(self.spec.phases),
        }


_REGISTRY: dict[str, SimulatorInfo] = {}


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
    if name in _REGISTRY and not replace:
        problems.append(f"register: a simulator named {name!r} is registered already")
    if problems:
        raise ConfigError(problems)
    info = SimulatorInfo(name, factory, spec, description.strip(), paper)
    _REGISTRY[name] = info
    return info


def unregister(name: str) -> None:
    """Remove a simulator (tests registering a toy one clean up with this)."""
    _REGISTRY.pop(name, None)


def registered() -> list[SimulatorInfo]:
    """Every registered simulator, in registration order."""
    return list(_REGISTRY.values())


def get(name: str) -> SimulatorInfo:
    """The entry of ``name``; ConfigError listing the known names."""
    if name not in _REGISTRY:
        raise ConfigError(
            f"unknown simulator {name!r}; expected one of {', '.join(_REGISTRY) or 'none'} "
            "(`gait replay --list-sims`)"
        )
    return _REGISTRY[name]


def make(name: str, config: Mapping[str, Any] | None = None) -> Simulator:
    """Build the simulator ``name`` from ``config`` (its options; see ``--list-sims``)."""
    sim = get(name).factory(dict(config or {}))
    if not isinstance(sim, Simulator):
        raise ConfigError(
            f"simulator {name!r}: the factory returned {type(sim).__name__}, "
            "not a replay.sims.Simulator"
        )
    return sim
