"""replay: validate a learned policy before it goes onto a device.

- :class:`Simulator` (:mod:`replay.simulator`) — the contract every simulator implements;
  :func:`check_simulator` checks one (:mod:`replay.check`);
- :func:`validate` — closed loop in a registered simulator (:mod:`replay.simulators`: ``register``,
  ``registered``; the built-ins live in :mod:`replay.systems`), with the safety gates of
  :mod:`replay.gates` drawn from the simulator's problem spec plus its own, returning a
  :class:`ValidationReport`;
- :func:`open_loop` — the policy's action on every logged state of a dataset against the logged
  action, returning an :class:`OpenLoopReport`;
- :func:`write_report` — report.json + report.md + PNG plots for either report;
- :mod:`replay.demos` the demo registry (each system's ``gait demo``).

The functions live in :mod:`replay.simulated` (closed loop) and :mod:`replay.logged` (open loop);
:func:`check_simulator` runs the simulator contract (:mod:`replay.check`). Every name is imported
lazily (PEP 562), so ``import replay`` (and ``gait --help``, whose replay commands live in
:mod:`replay.commands`) stays light.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from replay.check import check_simulator
    from replay.gates import (
        GateConfig,
        GateResult,
        Trajectories,
        Violation,
        evaluate_gates,
        gate_names,
    )
    from replay.logged import OpenLoopReport, open_loop, open_loop_arrays
    from replay.report import write_report
    from replay.simulated import ValidationReport, artifact_sha256, validate
    from replay.simulator import BatchRunner, Simulator, UpdateResult

__all__ = [
    "BatchRunner",
    "GateConfig",
    "GateResult",
    "OpenLoopReport",
    "Simulator",
    "Trajectories",
    "UpdateResult",
    "ValidationReport",
    "Violation",
    "artifact_sha256",
    "check_simulator",
    "evaluate_gates",
    "gate_names",
    "open_loop",
    "open_loop_arrays",
    "validate",
    "write_report",
]

_LAZY: dict[str, str] = {
    "OpenLoopReport": "replay.logged",
    "open_loop": "replay.logged",
    "open_loop_arrays": "replay.logged",
    "ValidationReport": "replay.simulated",
    "artifact_sha256": "replay.simulated",
    "validate": "replay.simulated",
    "check_simulator": "replay.check",
    "BatchRunner": "replay.simulator",
    "Simulator": "replay.simulator",
    "UpdateResult": "replay.simulator",
    "GateConfig": "replay.gates",
    "GateResult": "replay.gates",
    "Trajectories": "replay.gates",
    "Violation": "replay.gates",
    "evaluate_gates": "replay.gates",
    "gate_names": "replay.gates",
    "write_report": "replay.report",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    if name in ("simulators", "demos", "systems", "commands", "check"):
        return importlib.import_module(f"replay.{name}")
    raise AttributeError(f"module 'replay' has no attribute {name!r}")
