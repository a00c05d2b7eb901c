"""The MuJoCo walker of the transtibial simulator: model loading, limb conditions, observation sets.

The model (``walker.xml`` beside this file, adapted from gymnasium's ``walker2d_v5.xml``, MIT) is a
planar seven-link walker of 50 kg: a head-arms-trunk segment with the pelvis at the hip joint, two
thighs, two shanks and two box feet, torque motors at the hips (200 N·m), knees (200 N·m) and
ankles (120 N·m). Every hinge turns about −y, i.e. counter-clockwise positive seen from −y with x
forward: hip flexion, knee extension (flexion is negative), ankle dorsiflexion and a backward lean
of the trunk are positive.

qpos (9,) = [rootx_m, rootz_m (displacement from 0.97 m), pitch_rad, hip_r, knee_r, ankle_r,
hip_l, knee_l, ankle_l] (rad); qvel (9,) the matching velocities.

Limb conditions (the paper's "original" and "prosthesis" mass properties, Sec. III-C): the
original right shank is 3.0 kg (a capsule, centre of mass 0.225 m below the knee) and the foot
1.0 kg; the prosthesis replaces them by the open-source leg's 0.4 kg socket + 0.6 kg motor
(1.0 kg, centre of mass 0.25 m below the knee) and a 0.5 kg foot.

Observation sets (our planar analogues of the paper's Tables I–III; the paper's humanoid has 36,
22 and 16 states, ours 17, 11 and 10 — the planar model has no pelvis list/rotation, no lumbar or
hip ab/adduction/rotation joints, and the pelvis forward position is excluded as in Table I):

- ``full`` (17, Table I): pelvis height and pitch, the six joint angles, pelvis forward/vertical
  velocity and pitch rate, the six joint velocities;
- ``reduced`` (11, Table II): pelvis height and pitch, the right hip/knee/ankle angles, the pelvis
  linear and angular velocities, the right-leg joint velocities (no left-leg state);
- ``minimal`` (10, Table III): as ``reduced`` without the pelvis angular velocity (Table III keeps
  only the pelvis linear velocities, indices 17–19).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from replay.systems.transtibial.problem import (
    ANKLE_LIMIT_NM,
    OBSERVATION_NAMES,
    OBSERVATION_SETS,
    OBSERVATION_UNITS,
    PAPER_DIMS,
)

__all__ = [
    "ACTUATED_JOINTS",
    "ANKLE_GEAR_NM",
    "CONDITIONS",
    "MODEL_PATH",
    "OBSERVATION_LIMITS",
    "OBSERVATION_NAMES",
    "OBSERVATION_SETS",
    "OBSERVATION_UNITS",
    "PAPER_DIMS",
    "LimbProperties",
    "WalkerModel",
    "load_model",
    "observation_indices",
]

MODEL_PATH = Path(__file__).with_name("walker.xml")
"""The walker's MJCF file."""

STANDING_HIP_HEIGHT_M = 0.97
"""Height of the hip joint (the pelvis) above the floor in the model's standing pose."""

ACTUATED_JOINTS = ("hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l")
"""Actuator order (ctrl index)."""

ANKLE_GEAR_NM = ANKLE_LIMIT_NM
"""Torque of the right-ankle motor at ctrl = 1, N·m (the prosthesis' peak torque)."""

OBSERVATION_LIMITS: NDArray[np.float64] = np.array([3.0] + [math.pi] * 7 + [20.0] * 9)
"""Symmetric bound of each full-observation entry (the Env's Box; observations are clipped to it):
3 m for the height, π rad for angles, 20 m/s or rad/s for velocities."""

def observation_indices(name: str) -> tuple[int, ...]:
    """Indices of the observation set ``name``; :class:`ConfigError` naming the known sets."""
    if name not in OBSERVATION_SETS:
        raise ConfigError(
            f"transtibial: unknown observation set {name!r}; expected one of "
            f"{', '.join(OBSERVATION_SETS)}"
        )
    return OBSERVATION_SETS[name]


@dataclass(frozen=True)
class LimbProperties:
    """Mass properties of the right shank and foot (body frames of ``shank_r`` / ``foot_r``).

    ``*_com_m``: centre of mass (x, z) in the body frame, m; ``*_inertia_kgm2``: principal moments
    (Ixx, Iyy, Izz) about the centre of mass, kg·m² (only Iyy acts in the sagittal plane).
    """

    shank_mass_kg: float
    shank_com_m: tuple[float, float]
    shank_inertia_kgm2: tuple[float, float, float]
    foot_mass_kg: float
    foot_com_m: tuple[float, float]
    foot_inertia_kgm2: tuple[float, float, float]


def _rod_inertia(mass_kg: float, length_m: float, radius_m: float) -> tuple[float, float, float]:
    """Principal moments of a solid cylinder along z about its centre (capsule approximation)."""
    i_t = mass_kg * (3.0 * radius_m**2 + length_m**2) / 12.0
    return (i_t, i_t, 0.5 * mass_kg * radius_m**2)


def _box_inertia(mass_kg: float, half: tuple[float, float, float]) -> tuple[float, float, float]:
    a, b, c = (2.0 * h for h in half)
    return (mass_kg * (b * b + c * c) / 12.0, mass_kg * (a * a + c * c) / 12.0,
            mass_kg * (a * a + b * b) / 12.0)


def _prosthesis_shank() -> tuple[float, tuple[float, float], tuple[float, float, float]]:
    # socket 0.4 kg centred 0.10 m below the knee, motor 0.6 kg centred 0.35 m below (Fig. 2)
    masses, depths = (0.4, 0.6), (0.10, 0.35)
    m = sum(masses)
    z = sum(mi * di for mi, di in zip(masses, depths, strict=True)) / m
    iyy = sum(mi * (di - z) ** 2 for mi, di in zip(masses, depths, strict=True))
    own = _rod_inertia(0.4, 0.2, 0.05)[1] + _rod_inertia(0.6, 0.1, 0.05)[1]
    return m, (0.0, -z), (iyy + own, iyy + own, 0.5 * m * 0.05**2)


_FOOT_HALF = (0.11, 0.04, 0.025)
_FOOT_COM = (0.06, -0.045)

_ps_m, _ps_com, _ps_i = _prosthesis_shank()
CONDITIONS: dict[str, LimbProperties] = {
    "original": LimbProperties(
        shank_mass_kg=3.0, shank_com_m=(0.0, -0.225),
        shank_inertia_kgm2=_rod_inertia(3.0, 0.45, 0.045),
        foot_mass_kg=1.0, foot_com_m=_FOOT_COM, foot_inertia_kgm2=_box_inertia(1.0, _FOOT_HALF),
    ),
    "prosthesis": LimbProperties(
        shank_mass_kg=_ps_m, shank_com_m=_ps_com, shank_inertia_kgm2=_ps_i,
        foot_mass_kg=0.5, foot_com_m=_FOOT_COM, foot_inertia_kgm2=_box_inertia(0.5, _FOOT_HALF),
    ),
}
"""The paper's two limb conditions for the right shank and foot."""


@dataclass(frozen=True)
class WalkerModel:
    """A loaded walker: the ``mujoco.MjModel`` plus the ids the controller and sensors use."""

    model: Any
    condition: str
    floor_geom: int
    foot_geoms: tuple[int, int]
    foot_bodies: tuple[int, int]
    pelvis_body: int

    @property
    def timestep_s(self) -> float:
        """Physics step, s."""
        return float(self.model.opt.timestep)

    @property
    def total_mass_kg(self) -> float:
        """Whole-body mass, kg."""
        return float(np.sum(self.model.body_mass))


def _mujoco() -> Any:
    try:
        import mujoco
    except ImportError as err:  # pragma: no cover - mujoco is in the mujoco extra
        raise ImportError(
            "the transtibial simulator needs MuJoCo: pip install 'gaitdata[mujoco]'"
        ) from err
    return mujoco


def load_model(condition: str = "original", *, timestep_s: float = 0.002) -> WalkerModel:
    """Load ``walker.xml`` with the right shank/foot of ``condition`` (original | prosthesis)."""
    if condition not in CONDITIONS:
        raise ConfigError(
            f"transtibial: unknown condition {condition!r}; expected one of "
            f"{', '.join(CONDITIONS)}"
        )
    if not (0.0 < timestep_s <= 0.005):
        raise ConfigError(f"transtibial: timestep_s must be in (0, 0.005] s, got {timestep_s}")
    mujoco = _mujoco()
    m = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
    m.opt.timestep = timestep_s

    def body(name: str) -> int:
        return int(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name))

    def geom(name: str) -> int:
        return int(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name))

    props = CONDITIONS[condition]
    for name, mass, com, inertia in (
        ("shank_r", props.shank_mass_kg, props.shank_com_m, props.shank_inertia_kgm2),
        ("foot_r", props.foot_mass_kg, props.foot_com_m, props.foot_inertia_kgm2),
    ):
        b = body(name)
        m.body_mass[b] = mass
        m.body_ipos[b] = (com[0], 0.0, com[1])
        m.body_iquat[b] = (1.0, 0.0, 0.0, 0.0)
        m.body_inertia[b] = inertia
    mujoco.mj_setConst(m, mujoco.MjData(m))
    return WalkerModel(
        model=m,
        condition=condition,
        floor_geom=geom("floor"),
        foot_geoms=(geom("foot_r_geom"), geom("foot_l_geom")),
        foot_bodies=(body("foot_r"), body("foot_l")),
        pelvis_body=body("pelvis"),
    )


def full_observation(data: Any) -> NDArray[np.float64]:
    """The full observation (17,) of :data:`OBSERVATION_NAMES` from an ``MjData``."""
    q, v = data.qpos, data.qvel
    out = np.empty(17)
    out[0] = STANDING_HIP_HEIGHT_M + q[1]
    out[1:8] = q[2:9]
    out[8:17] = v[0:9]
    return out


