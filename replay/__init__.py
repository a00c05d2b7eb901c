"""replay: validate a learned policy before it goes onto a device.

- :func:`validate` — closed loop in a simulator (``"knee-fsm"``: :mod:`replay.sims`), with the
  safety gates of :mod:`replay.gates`, returning a :class:`ValidationReport`;
- :func:`open_loop` — the policy's action on every logged state of a dataset against the logged
  action, returning an :class:`OpenLoopReport`;
- :func:`write_report` — report.json + report.md + PNG plots for either report;
- :func:`run_demo` — the whole loop of ``gait demo``.

Names are imported lazily (PEP 562) so ``import replay`` stays light; the simulator lives in
:mod:`replay.sims`.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

# The functions `validate` and `open_loop` share their names with their modules: import them
# eagerly so that the package attribute is the function (a lazy attribute would be replaced by
# the submodule as soon as anything imports ``replay.validate``).
from replay.open_loop import OpenLoopReport, open_loop, open_loop_arrays
from replay.validate import SimSpec, ValidationReport, artifact_sha256, validate

if TYPE_CHECKING:
    from replay.demo import DemoResult, run_demo
    from replay.gates import (
        GATE_NAMES,
        GateConfig,
        GateResult,
        Trajectories,
        Violation,
        evaluate_gates,
    )
    from replay.report import write_report

__all__ = [
    "GATE_NAMES",
    "DemoResult",
    "GateConfig",
    "GateResult",
    "OpenLoopReport",
    "SimSpec",
    "Trajectories",
    "ValidationReport",
    "Violation",
    "artifact_sha256",
    "evaluate_gates",
    "open_loop",
    "open_loop_arrays",
    "run_demo",
    "validate",
    "write_report",
]

_LAZY: dict[str, str] = {
    "GATE_NAMES": "replay.gates",
    "GateConfig": "replay.gates",
    "GateResult": "replay.gates",
    "Trajectories": "replay.gates",
    "Violation": "replay.gates",
    "evaluate_gates": "replay.gates",
    "write_report": "replay.report",
    "DemoResult": "replay.demo",
    "run_demo": "replay.demo",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    if name == "sims":
        return importlib.import_module("replay.sims")
    raise AttributeError(f"module 'replay' has no attribute {name!r}")
