"""One simulated walker: MuJoCo physics, the expert body controller, the prosthetic right ankle.

Time base: the physics steps at ``timestep_s`` (2 ms); the ankle controller (expert or learned
policy) runs at the control period ``control_dt_s`` (10 ms, the paper's step) and its torque is
held over the physics steps in between; the rest of the body (hips, knees, left ankle) is driven by
the expert at every physics step — the body's own, faster, low-level control.

Fall predicate (the paper's ``_has_fallen()``, eq. 1): the pelvis lower than ``min_height_m``
(0.70 m, the hip joint stands at 0.97 m) or the trunk pitched more than ``max_pitch_rad`` (0.8 rad)
either way.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from replay.systems.transtibial.expert import ExpertGains, ExpertState, expert_torques
from replay.systems.transtibial.model import WalkerModel, full_observation, load_model

__all__ = ["StepInfo", "Walker", "WalkerConfig"]


@dataclass(frozen=True)
class WalkerConfig:
    """Physics and protocol settings of a walker."""

    condition: str = "original"
    timestep_s: float = 0.002
    control_dt_s: float = 0.01
    min_height_m: float = 0.70
    max_pitch_rad: float = 0.8
    init_noise: float = 0.05
    """Scale of the random initial perturbation (rad, rad/s·4, m/s): episodes differ by seed."""

    def __post_init__(self) -> None:
        n = self.control_dt_s / self.timestep_s
        problems = []
        if abs(n - round(n)) > 1e-9 or round(n) < 1:
            problems.append(
                f"transtibial: control_dt_s ({self.control_dt_s}) must be a whole multiple of "
                f"timestep_s ({self.timestep_s})"
            )
        if not (0.3 < self.min_height_m < 0.97):
            problems.append(f"transtibial: min_height_m must be in (0.3, 0.97) m, got "
                            f"{self.min_height_m}")
        if not (0.1 < self.max_pitch_rad < 1.5):
            problems.append(f"transtibial: max_pitch_rad must be in (0.1, 1.5) rad, got "
                            f"{self.max_pitch_rad}")
        if not (0.0 <= self.init_noise <= 0.2):
            problems.append(f"transtibial: init_noise must be in [0, 0.2], got {self.init_noise}")
        if problems:
            raise ConfigError(problems)

    @property
    def substeps(self) -> int:
        """Physics steps per control step."""
        return round(self.control_dt_s / self.timestep_s)


@dataclass(frozen=True)
class StepInfo:
    """What one control step did: the expert's ankle torque (the label), the applied one, FSM."""

    expert_ankle_nm: float
    applied_ankle_nm: float
    fsm_state: int
    right_contact: bool
    fallen: bool


class Walker:
    """A walker whose right-ankle torque is set from outside (or by the expert when ``None``)."""

    def __init__(self, config: WalkerConfig | None = None,
                 gains: ExpertGains | None = None) -> None:
        import mujoco

        self.config = config or WalkerConfig()
        self.gains = gains or ExpertGains()
        self.wm: WalkerModel = load_model(self.config.condition,
                                          timestep_s=self.config.timestep_s)
        self._mj = mujoco
        self.data: Any = mujoco.MjData(self.wm.model)
        self.state = ExpertState()
        self.gear = np.asarray(self.wm.model.actuator_gear[:, 0], dtype=np.float64).copy()
        self.ankle_limit_nm = float(self.gear[2])
        self.t_s = 0.0

    # -- state
    def reset(self, rng: np.random.Generator | None = None) -> NDArray[np.float64]:
        """Start mid-stride on the right leg (state A) with a seeded perturbation; full obs."""
        mj, d = self._mj, self.data
        mj.mj_resetData(self.wm.model, d)
        noise = self.config.init_noise
        r = rng.standard_normal(9) if rng is not None else np.zeros(9)
        q0 = np.array([0.0, -0.02, 0.0, 0.1, 0.0, 0.0, -0.2, -0.2, 0.0])
        q0[2:] += noise * r[2:]
        d.qpos[:] = q0
        d.qvel[0] = 0.6 + 2.0 * noise * r[0]
        d.qvel[2] = 2.0 * noise * r[1]
        mj.mj_forward(self.wm.model, d)
        self.state = ExpertState()
        self.t_s = 0.0
        return self.observation()

    def observation(self) -> NDArray[np.float64]:
        """Full observation (17,), see ``model.OBSERVATION_NAMES``."""
        return full_observation(self.data)

    def fallen(self) -> bool:
        """The fall predicate (module docstring)."""
        d = self.data
        height = float(d.xpos[self.wm.pelvis_body][2])
        return height < self.config.min_height_m or abs(float(d.qpos[2])) > \
            self.config.max_pitch_rad or not bool(np.all(np.isfinite(d.qpos)))

    def _contact(self, side: int) -> bool:
        d, g, f = self.data, self.wm.foot_geoms[side], self.wm.floor_geom
        for i in range(d.ncon):
            c = d.contact[i]
            if (c.geom1 == g and c.geom2 == f) or (c.geom2 == g and c.geom1 == f):
                return True
        return False

    def _expert(self) -> NDArray[np.float64]:
        mj, m, d = self._mj, self.wm.model, self.data
        mj.mj_subtreeVel(m, d)
        pel = self.wm.pelvis_body
        return expert_torques(
            d.qpos, d.qvel, float(d.subtree_com[pel][0]), float(d.subtree_linvel[pel][0]),
            float(d.xpos[self.wm.foot_bodies[self.state.stance]][0]), self.state, self.gains,
        )

    def expert_ankle_torque(self) -> float:
        """The expert's right-ankle torque for the current state, N·m (the demonstration label)."""
        return float(np.clip(self._expert()[2], -self.ankle_limit_nm, self.ankle_limit_nm))

    def step(self, ankle_torque_nm: float | None = None) -> StepInfo:
        """Advance one control period with the right-ankle torque held (``None``: the expert's)."""
        mj, m, d, st = self._mj, self.wm.model, self.data, self.state
        expert_ankle = self.expert_ankle_torque()
        ankle = expert_ankle if ankle_torque_nm is None else float(ankle_torque_nm)
        if not np.isfinite(ankle):
            ankle = 0.0
        ankle = float(np.clip(ankle, -self.ankle_limit_nm, self.ankle_limit_nm))
        dt = self.config.timestep_s
        gain = self.gear
        for _ in range(self.config.substeps):
            tau = self._expert()
            tau[2] = ankle
            d.ctrl[:] = np.clip(tau / gain, -1.0, 1.0)
            mj.mj_step(m, d)
            st.t_in_state_s += dt
            if not st.in_b:
                if st.t_in_state_s >= self.gains.dt_a_s:
                    st.in_b = True
            elif self._contact(1 - st.stance):
                st.stance, st.in_b, st.t_in_state_s = 1 - st.stance, False, 0.0
                st.steps += 1
        self.t_s += self.config.control_dt_s
        return StepInfo(
            expert_ankle_nm=expert_ankle,
            applied_ankle_nm=ankle,
            fsm_state=st.fsm_state,
            right_contact=self._contact(0),
            fallen=self.fallen(),
        )
