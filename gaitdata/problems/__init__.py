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

__all__ = ["Dim", "ProblemSpec", "SignalRange", "dims", "get_problem", "problem_names"]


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
