"""``TranstibialEnv``: the prosthetic right ankle of the walker as a gymnasium ``Env``.

The agent controls only the right-ankle torque; the expert drives the rest of the body (the
paper's two-agent setup, Fig. 3–4). One step = one 10 ms control period.

- observation: the chosen observation set (``model.OBSERVATION_SETS``: ``full`` 17, ``reduced``
  11, ``minimal`` 10), float32, SI units, clipped to ``model.OBSERVATION_LIMITS``;
- action: (1,) in [−1, 1], the ankle torque as a fraction of :data:`~model.ANKLE_GEAR_NM`
  (120 N·m); values outside are clipped;
- reward (eq. 1): +1 per step, −100 on the step the walker falls (``terminated``);
- ``truncated`` after ``max_steps`` steps (10,000 = 100 s, the paper's limit).

``reset(seed=...)`` draws the initial perturbation from the env's seeded generator.
``info["expert_ankle_nm"]`` is the torque the expert would have applied.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from replay.systems.transtibial.model import ANKLE_GEAR_NM, OBSERVATION_LIMITS, observation_indices
from replay.systems.transtibial.physics import Walker, WalkerConfig

__all__ = ["FALL_REWARD", "STEP_REWARD", "TranstibialEnv"]

STEP_REWARD = 1.0
"""Reward per step walked (eq. 1)."""
FALL_REWARD = -100.0
"""Reward on a fall (eq. 1)."""


class TranstibialEnv(gym.Env[NDArray[np.float32], NDArray[np.float32]]):
    """Gymnasium environment: the learned right ankle of the expert-driven walker."""

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012

    def __init__(self, *, condition: str = "original", observation_set: str = "full",
                 max_steps: int = 10_000, config: WalkerConfig | None = None) -> None:
        if max_steps < 1:
            raise ConfigError(f"TranstibialEnv: max_steps must be >= 1, got {max_steps}")
        self.observation_set = observation_set
        self._idx = np.asarray(observation_indices(observation_set))
        base = config or WalkerConfig()
        self.walker = Walker(dataclasses.replace(base, condition=condition))
        self.max_steps = max_steps
        self._limit = OBSERVATION_LIMITS[self._idx].astype(np.float32)
        self.observation_space = gym.spaces.Box(-self._limit, self._limit, dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self._t = 0

    def _obs(self) -> NDArray[np.float32]:
        obs = self.walker.observation()[self._idx].astype(np.float32)
        return np.asarray(np.clip(np.nan_to_num(obs), -self._limit, self._limit), dtype=np.float32)

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[NDArray[np.float32], dict[str, Any]]:
        super().reset(seed=seed)
        self.walker.reset(self.np_random)
        self._t = 0
        return self._obs(), {}

    def step(self, action: NDArray[np.float32]) -> tuple[
            NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        a = float(np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[0], -1.0, 1.0))
        info = self.walker.step(a * ANKLE_GEAR_NM)
        self._t += 1
        terminated = info.fallen
        reward = FALL_REWARD if terminated else STEP_REWARD
        truncated = (not terminated) and self._t >= self.max_steps
        return self._obs(), reward, terminated, truncated, {
            "expert_ankle_nm": info.expert_ankle_nm, "fsm_state": info.fsm_state}
