"""Problem specs: the declarative, typed description of one tuning problem.

:class:`ProblemSpec` names the state a policy sees, the action it returns, the settings in force,
their SI and display units, per-update bounds, safe ranges, the success band and the signal ranges
that must hold. Gates, validation, reports and plots are drawn from it. The specs themselves live
with their systems (``replay/systems/<name>/problem.py``) and are found through the registry
(entry-point group ``gaitdata.problems``): this package knows no system.
"""

from __future__ import annotations

from gaitdata.errors import ConfigError
from gaitdata.problems.spec import Dim, ProblemSpec, SignalRange, dims

__all__ = [
    "Dim",
    "ProblemSpec",
    "SignalRange",
    "dims",
    "get_problem",
    "problem_by_names",
    "problem_names",
]


def problem_names() -> list[str]:
    """Every registered problem (entry-point group ``gaitdata.problems``), by name."""
    from gaitdata import registry

    return registry.names("problems")


def get_problem(name: str) -> ProblemSpec:
    """The registered :class:`ProblemSpec` ``name``; ConfigError naming the known problems."""
    from gaitdata import registry

    spec = registry.load("problems", name)
    if not isinstance(spec, ProblemSpec):
        raise ConfigError(
            f"problem {name!r}: the entry point names a {type(spec).__name__}, not a ProblemSpec"
        )
    return spec


def problem_by_names(
    names: list[str], *, hook: str | None = None, settings: bool | None = None
) -> ProblemSpec | None:
    """The one registered problem whose names are ``names``, or ``None`` (none, or several).

    ``hook``: only problems that register ``<problem>.<hook>``. ``settings``: compare the setting
    names (True), the action names (False), or — ``None`` — the setting names of an increment
    problem and the action names of an absolute one. A problem whose entry cannot be loaded is
    passed over."""
    from gaitdata import registry

    hooks = registry.names("hooks") if hook is not None else []
    found = []
    for name in problem_names():
        if hook is not None and f"{name}.{hook}" not in hooks:
            continue
        try:
            spec = get_problem(name)
        except ConfigError:
            continue
        use = spec.action_mode == "increment" if settings is None else settings
        if list(spec.setting_names if use else spec.action_names) == list(names):
            found.append(spec)
    return found[0] if len(found) == 1 else None
