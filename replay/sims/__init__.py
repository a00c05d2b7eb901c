"""Simulators for closed-loop validation: the knee-prosthesis FSM simulator and its recordings.

- :class:`KneeFSMBatch` — the vectorised physics core (B subjects in lock step), :class:`SimConfig`,
  :class:`SimResult`, :class:`SimTrace`, :data:`NOMINAL_IMPEDANCE`, :data:`SAFE_RANGE`;
- :class:`KneeFSM` — the gymnasium ``Env`` (one step = one impedance update held for n cycles);
- :class:`BehaviourPolicy` — the exploratory data-collection policy, and :func:`collect_tuples`
  (the paper's offline (x, u, x') tuples straight from the simulator, no bag);
- :func:`record_sessions` — simulated sessions as a real ROS bag (ROS 2 mcap/sqlite3, ROS 1).

``KneeFSM`` needs gymnasium (extra ``sim``) and ``record_sessions`` needs rosbags (extra ``bags``);
both are imported lazily so the physics core imports with numpy alone.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from replay.sims.behaviour import BehaviourPolicy, collect_tuples
from replay.sims.knee_fsm import (
    NOMINAL_IMPEDANCE,
    SAFE_RANGE,
    KneeFSMBatch,
    SimConfig,
    SimResult,
    SimTrace,
    impedance_from_deg,
    impedance_to_deg,
)

if TYPE_CHECKING:
    from replay.sims.env import KneeFSM, cost_u
    from replay.sims.record import RecordSummary, record_sessions

__all__ = [
    "NOMINAL_IMPEDANCE",
    "SAFE_RANGE",
    "BehaviourPolicy",
    "KneeFSM",
    "KneeFSMBatch",
    "RecordSummary",
    "SimConfig",
    "SimResult",
    "SimTrace",
    "collect_tuples",
    "cost_u",
    "impedance_from_deg",
    "impedance_to_deg",
    "record_sessions",
]

_LAZY = {
    "KneeFSM": "replay.sims.env",
    "cost_u": "replay.sims.env",
    "RecordSummary": "replay.sims.record",
    "record_sessions": "replay.sims.record",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'replay.sims' has no attribute {name!r}")
