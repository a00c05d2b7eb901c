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


def _lazy(module: str, cls: str) -> Any:
    """A factory that imports ``module`` (heavy dependencies included) only when first used."""

    def factory(config: Any) -> Simulator:
        built: Simulator = getattr(importlib.import_module(module), cls)(config)
        return built

    return factory


# name, module, class, spec, one-line description, paper
_BUILT_IN: tuple[tuple[str, str, str, Any, str, str], ...] = (
    (
        "knee-fsm", "replay.sims.knee", "KneeFSMSimulator", KNEE_FSM,
        "powered knee prosthesis, 4-phase FSM impedance control (12 parameters), "
        "normative thigh motion, per-phase peak/duration errors",
        "offline-policy-iteration-knee-prosthesis.txt",
    ),
    (
        "ankle-aan", "replay.sims.ankle", "AnkleAANSimulator", ANKLE_AAN,
        "ankle orthosis in swing, assist-as-needed impedance field (width d per stride), "
        "impaired-dorsiflexion subjects who slack and learn; B, T1-T3, P protocol",
        "rl-aan-gait-training-adhdp.txt",
    ),
    (
        "hip-lift", "replay.sims.hip_lift.simulator", "HipLiftSimulator", HIP_LIFT,
        "treadmill walker with foot drop, rope to a hip harness, 2-DoF robot under TDE "
        "impedance control; one update = one gait cycle, toe clearance per swing",
        "therapist-taught-gmm-gmr-foot-drop.txt",
    ),
    (
        "force-field", "replay.sims.force_field_sim", "ForceFieldSimulator", FORCE_FIELD,
        "planar upper-limb robot, radial force field of stiffness lambda (eq. 1), "
        "Stribeck friction, simulated subjects who learn; EG, TE, J per trial (eq. 6-10)",
        "bayesian-optimization-aan-upper-limb.txt",
    ),
    (
        "transtibial", "replay.sims.transtibial.simulator", "TranstibialSimulator", TRANSTIBIAL,
        "MuJoCo planar walker with a powered right-ankle prosthesis (expert body, "
        "learned ankle torque), original or prosthesis shank/foot, fall gates",
        "il-vs-rl-transtibial-prosthesis-mujoco.txt",
    ),
)

for _name, _module, _cls, _spec, _description, _paper in _BUILT_IN:
    register(_name, _lazy(_module, _cls), spec=_spec, description=_description, paper=_paper)
