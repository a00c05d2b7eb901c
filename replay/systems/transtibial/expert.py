"""The expert walking controller: a SIMBICON-style finite-state machine with balance feedback.

Built here (no downloaded data or weights), after Yin, Loken & van de Panne, "SIMBICON: simple
biped locomotion control", SIGGRAPH 2007: per stance leg two states — A, held for ``dt_a_s`` after
the swing foot lifts, and B, until the swing foot touches the floor — each with PD targets for the
swing hip (in the world frame), both knees and both ankles (local joint angles). Balance feedback
moves the swing-hip target with the horizontal distance ``d`` of the centre of mass ahead of the
stance ankle and its velocity ``v``: ``θ_swh = θ_swh,0 + c_d·d + c_v·v``. The trunk is held in the
world frame by the stance hip: ``τ_stance_hip = −τ_torso − τ_swing_hip`` with
``τ_torso = k_p,t (θ_torso,d − θ_torso) − k_d,t ω_torso``.

Angles use the model's sign convention (``model.py``): a forward swing, an extension and a
dorsiflexion are positive, a backward lean of the trunk is positive. FSM states are numbered
0 = right stance A, 1 = right stance B, 2 = left stance A, 3 = left stance B.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

__all__ = ["FSM_STATES", "ExpertGains", "ExpertState", "StateTargets", "expert_torques"]

FSM_STATES = ("right_stance_a", "right_stance_b", "left_stance_a", "left_stance_b")
"""Names of the expert's four FSM states, by number."""


@dataclass(frozen=True)
class StateTargets:
    """PD targets of one FSM state (rad) and its balance-feedback gains (rad/m, rad·s/m)."""

    swing_hip_rad: float
    swing_knee_rad: float
    swing_ankle_rad: float
    stance_knee_rad: float
    stance_ankle_rad: float
    c_d: float
    c_v: float


@dataclass(frozen=True)
class ExpertGains:
    """The expert's parameters: state targets (SIMBICON's planar walk), PD gains, timing."""

    a: StateTargets = StateTargets(0.5, -1.1, 0.6, -0.05, 0.0, c_d=0.0, c_v=0.2)
    b: StateTargets = StateTargets(-0.1, -0.05, 0.15, -0.1, 0.0, c_d=2.2, c_v=0.0)
    dt_a_s: float = 0.3
    kp_nm_per_rad: float = 300.0
    kd_nms_per_rad: float = 30.0
    kp_torso_nm_per_rad: float = 500.0
    kd_torso_nms_per_rad: float = 50.0
    torso_rad: float = -0.1
    """Trunk target (a 0.1 rad forward lean sets the walking speed, ~0.6 m/s)."""
    kp_ankle_stance_nm_per_rad: float = 300.0
    kd_ankle_stance_nms_per_rad: float = 10.0
    kp_ankle_swing_nm_per_rad: float = 40.0
    kd_ankle_swing_nms_per_rad: float = 1.0
    """Ankle gains: the swinging foot is light, so its PD must be soft enough to stay stable when
    the torque is held over the 10 ms control period (k_d·Δt / I < 2)."""


@dataclass
class ExpertState:
    """The expert's FSM: stance side (0 right, 1 left), sub-state A/B, time in the state."""

    stance: int = 0
    in_b: bool = False
    t_in_state_s: float = 0.0
    steps: int = 0
    right_strikes: list[int] = field(default_factory=list)

    @property
    def fsm_state(self) -> int:
        """0..3, see :data:`FSM_STATES`."""
        return 2 * self.stance + int(self.in_b)


_HIP, _KNEE, _ANK = (3, 6), (4, 7), (5, 8)


def expert_torques(
    qpos: NDArray[np.float64],
    qvel: NDArray[np.float64],
    com_x_m: float,
    com_vx_m_s: float,
    stance_ankle_x_m: float,
    state: ExpertState,
    gains: ExpertGains,
) -> NDArray[np.float64]:
    """Joint torques (6,) N·m in actuator order (hip_r, knee_r, ankle_r, hip_l, knee_l, ankle_l).

    ``qpos``/``qvel`` (9,) as in ``model.py``; ``com_x_m``/``com_vx_m_s`` the whole-body centre of
    mass position and velocity; ``stance_ankle_x_m`` the stance ankle's forward position.
    """
    st = state.stance
    sw = 1 - st
    tg = gains.b if state.in_b else gains.a
    kp, kd = gains.kp_nm_per_rad, gains.kd_nms_per_rad
    pitch, pitch_rate = float(qpos[2]), float(qvel[2])
    d = com_x_m - stance_ankle_x_m
    swing_target = tg.swing_hip_rad + tg.c_d * d + tg.c_v * com_vx_m_s
    hs, hst = _HIP[sw], _HIP[st]
    t_swh = kp * (swing_target - (pitch + qpos[hs])) - kd * (pitch_rate + qvel[hs])
    t_torso = gains.kp_torso_nm_per_rad * (gains.torso_rad - pitch) - \
        gains.kd_torso_nms_per_rad * pitch_rate
    tau = np.empty(6)
    tau[hs - 3] = t_swh
    tau[hst - 3] = -t_torso - t_swh
    for j, target in ((_KNEE[sw], tg.swing_knee_rad), (_KNEE[st], tg.stance_knee_rad)):
        tau[j - 3] = kp * (target - qpos[j]) - kd * qvel[j]
    j = _ANK[sw]
    tau[j - 3] = gains.kp_ankle_swing_nm_per_rad * (tg.swing_ankle_rad - qpos[j]) - \
        gains.kd_ankle_swing_nms_per_rad * qvel[j]
    j = _ANK[st]
    tau[j - 3] = gains.kp_ankle_stance_nm_per_rad * (tg.stance_ankle_rad - qpos[j]) - \
        gains.kd_ankle_stance_nms_per_rad * qvel[j]
    return tau
