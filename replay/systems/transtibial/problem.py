"""The transtibial prosthesis ankle problem (papers/il-vs-rl-transtibial-prosthesis-mujoco.txt).

A planar MuJoCo walker (``replay.systems.transtibial``) whose right ankle is a powered prosthesis:

- state (17,): the full observation, our planar analogue of the paper's Table I — pelvis height
  and pitch, the six joint angles (right hip/knee/ankle, then left), the pelvis forward/vertical
  velocity and pitch rate, the six joint velocities; SI, angles shown in °;
- action (1,): the right-ankle torque, N·m, applied as given ("absolute") for one 10 ms control
  step, within ±:data:`ANKLE_LIMIT_NM`;
- the walker must not fall: pelvis at least :data:`MIN_PELVIS_HEIGHT_M` above the floor and the
  trunk within ±:data:`MAX_PITCH_RAD` (the paper's ``_has_fallen()``), in every step.

Observation sets (:data:`OBSERVATION_SETS`; the paper's 36 / 22 / 16 states are our 17 / 11 / 10,
:data:`PAPER_DIMS`): ``full`` (Table I), ``reduced`` (Table II: pelvis + right leg, pelvis linear
and angular velocity) and ``minimal`` (Table III: as ``reduced`` without the pelvis angular
velocity). The planar model has no pelvis list/rotation, lumbar or hip ab/adduction/rotation
joints, and the pelvis forward position is excluded as in Table I.
"""

from __future__ import annotations

import math

import numpy as np

from gaitdata.problems.spec import Dim, ProblemSpec, SignalRange

__all__ = [
    "ANKLE_LIMIT_NM",
    "MAX_PITCH_RAD",
    "MIN_PELVIS_HEIGHT_M",
    "OBSERVATION_NAMES",
    "OBSERVATION_SETS",
    "OBSERVATION_UNITS",
    "PAPER_DIMS",
    "TRANSTIBIAL",
]

PAPER = "il-vs-rl-transtibial-prosthesis-mujoco.txt"
_DEG = 180.0 / math.pi

ANKLE_LIMIT_NM = 120.0
"""Peak torque of the prosthetic ankle motor, N·m."""
MIN_PELVIS_HEIGHT_M = 0.70
"""Fall predicate: the hip joint (pelvis) stands at 0.97 m; below 0.70 m the walker has fallen."""
MAX_PITCH_RAD = 0.8
"""Fall predicate: trunk pitch beyond ±0.8 rad (46°)."""

OBSERVATION_NAMES: tuple[str, ...] = (
    "pelvis_height_m",
    "pelvis_pitch_rad",
    "hip_r_rad",
    "knee_r_rad",
    "ankle_r_rad",
    "hip_l_rad",
    "knee_l_rad",
    "ankle_l_rad",
    "pelvis_vx_m_s",
    "pelvis_vz_m_s",
    "pelvis_pitch_rate_rad_s",
    "hip_r_rad_s",
    "knee_r_rad_s",
    "ankle_r_rad_s",
    "hip_l_rad_s",
    "knee_l_rad_s",
    "ankle_l_rad_s",
)
"""The full observation (17,), in order."""

OBSERVATION_UNITS: tuple[str, ...] = (
    "m", "rad", "rad", "rad", "rad", "rad", "rad", "rad",
    "m/s", "m/s", "rad/s", "rad/s", "rad/s", "rad/s", "rad/s", "rad/s", "rad/s",
)
"""SI unit of each full-observation entry."""

OBSERVATION_SETS: dict[str, tuple[int, ...]] = {
    "full": tuple(range(17)),
    "reduced": (0, 1, 2, 3, 4, 8, 9, 10, 11, 12, 13),
    "minimal": (0, 1, 2, 3, 4, 8, 9, 11, 12, 13),
}
"""Indices into the full observation of each named set (see the module docstring)."""

PAPER_DIMS: dict[str, int] = {"full": 36, "reduced": 22, "minimal": 16}
"""The paper's observation size each of our sets mirrors (Tables I, II, III)."""


def _dim(name: str, unit: str) -> Dim:
    if unit == "rad":
        return Dim(name, unit, "°", _DEG)
    if unit == "rad/s":
        return Dim(name, unit, "°/s", _DEG)
    return Dim(name, unit)


TRANSTIBIAL = ProblemSpec(
    name="transtibial",
    description=(
        "powered transtibial prosthesis in a MuJoCo walker: walker observation (17, or a reduced "
        "set) -> right-ankle torque, one 10 ms step at a time"
    ),
    paper=PAPER,
    state=tuple(_dim(n, u) for n, u in zip(OBSERVATION_NAMES, OBSERVATION_UNITS, strict=True)),
    action=(Dim("ankle_r_torque_nm", "N·m", label="right-ankle torque"),),
    action_mode="absolute",
    action_bounds=np.array([[-ANKLE_LIMIT_NM, ANKLE_LIMIT_NM]]),
    nominal=np.zeros(1),
    signal_ranges=(
        SignalRange(gate="no_fall_height", what="pelvis height", signal="pelvis_height_m",
                    unit="m", low=MIN_PELVIS_HEIGHT_M),
        SignalRange(gate="no_fall_pitch", what="trunk pitch", signal="pelvis_pitch_rad",
                    unit="rad", low=-MAX_PITCH_RAD, high=MAX_PITCH_RAD, display_unit="°",
                    display_scale=_DEG),
    ),
)
"""The transtibial problem: see the module docstring."""
