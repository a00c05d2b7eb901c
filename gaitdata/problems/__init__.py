"""Problem specs: the declarative, typed description of one tuning problem.

:class:`ProblemSpec` names the state a policy sees, the action it returns, the settings in force,
their SI and display units, per-update bounds, safe ranges, the success band and the signal ranges
that must hold. Gates, validation, reports and plots are drawn from it. The specs themselves live
with their systems (``replay/systems/<name>/problem.py``) and are found through the registry
(entry-point group ``gaitdata.problems``): this package knows no system.
"""

from __future__ import annotations

from gaitdata.problems.spec import Dim, ProblemSpec, SignalRange, dims

__all__ = ["Dim", "ProblemSpec", "SignalRange", "dims"]
