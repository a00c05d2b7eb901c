"""``HipLiftEnv``: the hip-lift robot as a gymnasium ``Env`` (imitation impedance, one patient).

One episode = ``config.cycles`` gait cycles; one step = one motion-tracker frame
(``control_hz / camera_hz`` control steps, 10 ms by default). The action is the robot's lift
target above its home position (m, Box [0, ``lift_limit_m``]), tracked by the TDE impedance
controller with the imitation stiffness (and ẋ_d from successive targets when
``velocity_feedforward``). Observation (float32): ``[Δx_p (m), ẋ_p,u (m/s), robot lift (m),
robot lift velocity (m/s)]``.

Reward per step: ``−100 · max(0, −c_a)`` for the affected toe clearance ``c_a`` (m) in mid swing
(scuffing), ``− 0.1 · (T / rope_force_limit)²`` for the rope tension T. ``terminated`` when the
state is not finite or the rope force or robot speed exceeds its limit; ``truncated`` at the
episode's end. ``reset(seed=…, options={"subject": int})``.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from replay.systems.hip_lift.physics import (
    HOME_JOINTS_RAD,
    MID_SWING,
    HipLiftBatch,
    HipLiftConfig,
    RopePatient,
    gait_kinematics,
    patient_states,
)
from replay.systems.hip_lift.robot import FusedLoop, forward

__all__ = ["HipLiftEnv"]

_OBS_HIGH = np.array([2.0, 10.0, 1.0, 10.0], dtype=np.float32)


class HipLiftEnv(gym.Env[NDArray[np.float32], NDArray[np.float32]]):
    """Gymnasium environment around one simulated patient of :class:`HipLiftBatch`."""

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012

    def __init__(self, *, config: HipLiftConfig | None = None) -> None:
        self.config = config if config is not None else HipLiftConfig()
        c = self.config
        self.action_space = gym.spaces.Box(
            low=np.zeros(1, dtype=np.float32),
            high=np.full(1, c.lift_limit_m, dtype=np.float32), dtype=np.float32)
        self.observation_space = gym.spaces.Box(low=-_OBS_HIGH, high=_OBS_HIGH, dtype=np.float32)
        self._arm: FusedLoop | None = None
        self.subject = 0

    def _obs(self) -> NDArray[np.float32]:
        assert self._arm is not None
        _, ey, _, vy = self._arm.ee()
        st = self._state[0, min(self._frame, self._state.shape[1] - 1)]
        o = np.array([st[0], st[1], ey[0] - self._home[1], vy[0]], dtype=np.float64)
        o = np.nan_to_num(o, nan=0.0, posinf=0.0, neginf=0.0)
        return np.clip(o, -_OBS_HIGH, _OBS_HIGH).astype(np.float32)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"subject"}
        if unknown:
            raise ConfigError(f"HipLiftEnv.reset options {sorted(unknown)}: expected 'subject'")
        rng = self.np_random
        self.subject = int(options.get("subject", 0))
        c = self.config
        batch = HipLiftBatch(1, seed=0, config=c, subjects=[self.subject])
        sim_rng = np.random.default_rng(int(rng.integers(0, 2**31 - 1)))
        hs, kin, cam = gait_kinematics(batch, c.cycles, sim_rng)
        self._hs, self._kin = hs, kin
        _, _, self._state = patient_states(kin, cam, c.camera_hz, c.marker_noise_m, sim_rng)
        self._per = round(c.control_hz / c.camera_hz)
        self._rec = round(c.control_hz / c.record_hz)
        self._n_steps = kin["t"].size
        th = np.asarray([HOME_JOINTS_RAD], dtype=np.float64)
        self._home = forward(c.robot, th)[0]
        m_d = np.array([c.mass_d, c.mass_d])
        b_d = np.array([c.hold_damping, c.damping_d])
        k_d = np.array([c.hold_stiffness, c.stiffness_imitation])
        self._arm = FusedLoop(c.robot, c.robot.scaled(c.nominal_fraction), th, m_d, b_d, k_d,
                              float(self._home[0]), 1.0 / c.control_hz)
        self._pat = RopePatient(c, 1)
        self._frame = 0
        self._k = 0
        self._last_target = 0.0
        sf = batch.subjects.stance_fraction[0]
        self._sf = float(sf)
        return self._obs(), {"subject": self.subject}

    def step(
        self, action: NDArray[np.float32]
    ) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        if self._arm is None:
            raise ConfigError("HipLiftEnv.step called before reset(): call env.reset() first")
        c = self.config
        a = float(np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[0], 0.0,
                          c.lift_limit_m))
        v_d = (a - self._last_target) * c.camera_hz if c.velocity_feedforward else 0.0
        self._last_target = a
        dt = 1.0 / c.control_hz
        target = np.array([self._home[1] + a])
        scuff = rope_max = speed_max = 0.0
        ok = True
        for _ in range(self._per):
            if self._k >= self._n_steps:
                break
            _, ey, _, vy = self._arm.ee()
            rope = self._pat.rope(ey - self._home[1], vy)
            self._arm.step(-rope, target, v_d)
            self._pat.step(rope, dt)
            k = self._k
            if k % self._rec == 0:  # the walker's geometry lives on the record grid
                j = k // self._rec
                sw = (self._kin["phase"][0, j] - self._sf) / (1.0 - self._sf)
                clear = float(self._kin["toe_a_y0"][0, j]
                              + self._kin["swing_a"][0, j] * self._pat.y[0])
                if MID_SWING[0] <= sw < MID_SWING[1]:
                    scuff = max(scuff, -clear)
            rope_max = max(rope_max, float(rope[0]))
            speed_max = max(speed_max, abs(float(vy[0])))
            ok = ok and bool(np.isfinite(ey).all() and np.isfinite(self._pat.y).all())
            self._k += 1
        self._frame += 1
        reward = -100.0 * max(0.0, scuff) - 0.1 * (rope_max / c.rope_force_limit_n) ** 2
        terminated = (not ok) or rope_max > c.rope_force_limit_n or (
            speed_max > c.robot_speed_limit_m_s)
        truncated = (not terminated) and self._k >= self._n_steps
        info = {"rope_force_n": rope_max, "robot_speed_m_s": speed_max,
                "scuff_depth_m": max(0.0, scuff), "subject": self.subject}
        return self._obs(), float(reward), bool(terminated), bool(truncated), info
