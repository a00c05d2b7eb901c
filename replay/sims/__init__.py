"""Simulators for closed-loop validation: the registry, the contract, and the built-in systems.

- :func:`register`, :func:`registered`, :func:`get`, :func:`make` — the simulator registry
  (:mod:`replay.sims.registry`); :class:`Simulator`, :class:`UpdateResult`, :class:`BatchRunner` —
  the contract (:mod:`replay.sims.base`); built in: ``knee-fsm`` (:class:`KneeFSMSimulator`) and
  ``ankle-aan`` (:class:`replay.sims.ankle.AnkleAANSimulator`, papers/rl-aan-gait-training-adhdp),
  ``hip-lift`` (:mod:`replay.sims.hip_lift`, papers/therapist-taught-gmm-gmr-foot-drop) and
  ``force-field`` (:class:`~replay.sims.force_field_sim.ForceFieldSimulator`, the upper-limb
  assist-as-needed trials of papers/bayesian-optimization-aan-upper-limb.txt).

The knee-prosthesis FSM simulator and its recordings:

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

from gaitdata.problems import ANKLE_AAN, FORCE_FIELD, HIP_LIFT, KNEE_FSM, TRANSTIBIAL
from replay.sims.base import BatchRunner, Simulator, UpdateResult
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
from replay.sims.registry import SimulatorInfo, get, make, register, registered, unregister

if TYPE_CHECKING:
    from replay.sims.env import KneeFSM, cost_u
    from replay.sims.knee import KneeFSMSimulator
    from replay.sims.record import RecordSummary, record_sessions

__all__ = [
    "NOMINAL_IMPEDANCE",
    "SAFE_RANGE",
    "BatchRunner",
    "BehaviourPolicy",
    "KneeFSM",
    "KneeFSMBatch",
    "KneeFSMSimulator",
    "RecordSummary",
    "SimConfig",
    "SimResult",
    "SimTrace",
    "Simulator",
    "SimulatorInfo",
    "UpdateResult",
    "collect_tuples",
    "cost_u",
    "get",
    "impedance_from_deg",
    "impedance_to_deg",
    "make",
    "record_sessions",
    "register",
    "registered",
    "unregister",
]

_LAZY = {
    "KneeFSM": "replay.sims.env",
    "KneeFSMSimulator": "replay.sims.knee",
    "cost_u": "replay.sims.env",
    "RecordSummary": "replay.sims.record",
    "record_sessions": "replay.sims.record",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'replay.sims' has no attribute {name!r}")


def _knee_fsm(config: Any) -> Simulator:
    from replay.sims.knee import KneeFSMSimulator

    return KneeFSMSimulator(config)


register(
    "knee-fsm",
    _knee_fsm,
    spec=KNEE_FSM,
    description="powered knee prosthesis, 4-phase FSM impedance control (12 parameters), "
    "normative thigh motion, per-phase peak/duration errors",
    paper="offline-policy-iteration-knee-prosthesis.txt",
)


def _ankle_aan(config: Any) -> Simulator:
    from replay.sims.ankle import AnkleAANSimulator

    return AnkleAANSimulator(config)


register(
    "ankle-aan",
    _ankle_aan,
    spec=ANKLE_AAN,
    description="ankle orthosis in swing, assist-as-needed impedance field (width d per stride), "
    "impaired-dorsiflexion subjects who slack and learn; B, T1-T3, P protocol",
    paper="rl-aan-gait-training-adhdp.txt",
)


def _hip_lift(config: Any) -> Simulator:
    from replay.sims.hip_lift.simulator import HipLiftSimulator

    return HipLiftSimulator(config)


register(
    "hip-lift",
    _hip_lift,
    spec=HIP_LIFT,
    description="treadmill walker with foot drop, rope to a hip harness, 2-DoF robot under TDE "
    "impedance control; one update = one gait cycle, toe clearance per swing",
    paper="therapist-taught-gmm-gmr-foot-drop.txt",
)


def _force_field(config: Any) -> Simulator:
    from replay.sims.force_field_sim import ForceFieldSimulator

    return ForceFieldSimulator(config)


register(
    "force-field",
    _force_field,
    spec=FORCE_FIELD,
    description="planar upper-limb robot, radial force field of stiffness lambda (eq. 1), "
    "Stribeck friction, simulated subjects who learn; EG, TE, J per trial (eq. 6-10)",
    paper="bayesian-optimization-aan-upper-limb.txt",
)


def _transtibial(config: Any) -> Simulator:
    from replay.sims.transtibial.simulator import TranstibialSimulator

    return TranstibialSimulator(config)


register(
    "transtibial",
    _transtibial,
    spec=TRANSTIBIAL,
    description="MuJoCo planar walker with a powered right-ankle prosthesis (expert body, "
    "learned ankle torque), original or prosthesis shank/foot, fall gates",
    paper="il-vs-rl-transtibial-prosthesis-mujoco.txt",
)
