"""The PPO comparator (papers/il-vs-rl-transtibial-prosthesis-mujoco.txt, Sec. III-F).

stable-baselines3's PPO — clipped surrogate, generalised advantage estimation, minibatches drawn
by a random permutation: the paper's "enhanced PPO" — with an MLP policy on
:class:`.env.TranstibialEnv` (the same walker, observation sets and limb
conditions as behaviour cloning), trained on the paper's reward (eq. 1: +1 per step, −100 on a
fall) for a stated budget of ``timesteps`` environment steps. Observations are standardised by a
running mean (``VecNormalize``; rewards are left as eq. 1 gives them), frozen for evaluation.
The evaluated policy is the deterministic one (the mean action).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from replay.systems.transtibial.model import ANKLE_GEAR_NM

__all__ = ["PPOConfig", "PPOPolicy", "train_ppo"]


@dataclass(frozen=True)
class PPOConfig:
    """PPO budget and hyper-parameters (stable-baselines3 defaults unless stated)."""

    timesteps: int = 200_000
    n_steps: int = 2048
    batch_size: int = 64
    n_epochs: int = 10
    learning_rate: float = 3e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    hidden_sizes: tuple[int, ...] = (64, 64)
    max_episode_steps: int = 10_000


class PPOPolicy:
    """A trained PPO ankle: ``policy(obs (E, d)) -> torque (E,)`` N·m (deterministic)."""

    def __init__(self, model: Any, obs_rms: Any, timesteps: int, episodes: int) -> None:
        self.model = model
        self.obs_mean = np.asarray(obs_rms.mean, dtype=np.float64)
        self.obs_var = np.asarray(obs_rms.var, dtype=np.float64)
        self.timesteps = timesteps
        self.training_episodes = episodes

    def __call__(self, obs: NDArray[np.float64]) -> NDArray[np.float64]:
        z = np.clip((obs - self.obs_mean) / np.sqrt(self.obs_var + 1e-8), -10.0, 10.0)
        action, _ = self.model.predict(z.astype(np.float32), deterministic=True)
        return np.clip(np.asarray(action, dtype=np.float64).reshape(-1), -1.0, 1.0) * ANKLE_GEAR_NM


def train_ppo(condition: str, observation_set: str, config: PPOConfig, *, seed: int) -> PPOPolicy:
    """Train PPO for ``config.timesteps`` steps; torch pinned to one thread while training."""
    try:
        import torch
        from stable_baselines3 import PPO
        from stable_baselines3.common.monitor import Monitor
        from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize
    except ImportError as err:  # pragma: no cover - sb3 is in the rl extra
        raise ImportError("the PPO comparator needs stable-baselines3: "
                          "pip install 'gaitdata[rl]'") from err
    from replay.systems.transtibial.env import TranstibialEnv

    def make() -> Any:
        return Monitor(TranstibialEnv(condition=condition, observation_set=observation_set,
                                      max_steps=config.max_episode_steps))

    venv = DummyVecEnv([make])
    venv.seed(seed)
    norm = VecNormalize(venv, norm_obs=True, norm_reward=False)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        model = PPO(
            "MlpPolicy", norm, n_steps=min(config.n_steps, config.timesteps),
            batch_size=config.batch_size, n_epochs=config.n_epochs,
            learning_rate=config.learning_rate, gamma=config.gamma,
            gae_lambda=config.gae_lambda, clip_range=config.clip_range,
            policy_kwargs={"net_arch": list(config.hidden_sizes)}, seed=seed, verbose=0,
            device="cpu",
        )
        model.learn(total_timesteps=config.timesteps)
    finally:
        torch.set_num_threads(threads)
    monitor: Any = venv.envs[0]
    episodes = len(monitor.get_episode_lengths())
    return PPOPolicy(model, norm.obs_rms, config.timesteps, episodes)
