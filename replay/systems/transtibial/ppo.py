"""The PPO comparator (papers/il-vs-rl-transtibial-prosthesis-mujoco.txt, Sec. III-F).

The paper names three PPO variants: vanilla policy gradient, *basic PPO* (clipping) and
*enhanced PPO*: "added generalized-advantage estimation (GAE), randomized batch sampling, and
policy reuse" — "building upon the IL implementation". Two are implemented here, named by
:attr:`PPOConfig.variant`:

- ``"plain"`` — stable-baselines3's PPO: clipped surrogate, GAE (λ 0.95), minibatches drawn by a
  random permutation, trained from a random initialisation. It has the first two of the
  enhanced PPO's additions and not the third; it is what ``gait demo il-vs-rl`` trains (its
  results are unchanged).
- ``"enhanced"`` — the same PPO plus **policy reuse**, read as the paper's sentence says:
  the RL agent is built upon the IL implementation by *reusing the imitation policy* as PPO's
  starting point (:func:`reuse_imitation_policy`). Before the first PPO step the actor's mean
  network is fitted (MSE, as the paper's IL MLP, Sec. III-E) to the expert's ankle torque on the
  demonstration frames, the observation normaliser starts from the demonstrations' mean and
  variance, and the exploration standard deviation starts at
  :attr:`PPOConfig.reuse_action_std_nm` (10 N·m, the DART noise the demonstrations were recorded
  with) instead of stable-baselines3's 1.0 (120 N·m, which makes the walker fall within 1–3 s).
  The critic starts untrained. The paper gives no more detail; other readings ("policy reuse"
  as warm-starting from a shorter budget's policy, or Fernández & Veloso's π-reuse exploration)
  are not what is implemented.

Both train on :class:`.env.TranstibialEnv` (the same walker, observation sets and limb
conditions as behaviour cloning) with the paper's reward (eq. 1: +1 per step, −100 on a fall) for
``timesteps`` environment steps (rounded up to whole roll-outs of ``n_steps``). Observations are
standardised by a running mean (``VecNormalize``; rewards are left as eq. 1 gives them), frozen
for evaluation. The evaluated policy is the deterministic one (the mean action).

``train_ppo(..., snapshots=(b1, b2, ...))`` hands out a frozen copy of the policy as soon as
training has passed each budget ``b`` (after the update of the roll-out that crossed it). With a
constant learning rate stable-baselines3 trains ``learn(b)`` to exactly that state, so one run to
the largest budget gives every smaller budget's policy as well (tested).
"""

from __future__ import annotations

import io
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from replay.systems.transtibial.model import ANKLE_GEAR_NM

__all__ = ["PPO_VARIANTS", "Demonstrations", "PPOConfig", "PPOPolicy", "reuse_imitation_policy",
           "train_ppo"]

PPO_VARIANTS = ("plain", "enhanced")
"""The implemented PPO variants (module docstring)."""


@dataclass(frozen=True)
class PPOConfig:
    """PPO budget and hyper-parameters (stable-baselines3 defaults unless stated).

    ``variant`` is one of :data:`PPO_VARIANTS`; the ``reuse_*`` fields are used by
    ``"enhanced"`` only: epochs, learning rate and batch size of the actor's fit to the
    demonstrations, and the initial exploration standard deviation in N·m.
    """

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
    variant: str = "plain"
    reuse_epochs: int = 30
    reuse_learning_rate: float = 1e-3
    reuse_batch_size: int = 256
    reuse_action_std_nm: float = 10.0

    def __post_init__(self) -> None:
        problems = []
        if self.variant not in PPO_VARIANTS:
            problems.append(f"PPOConfig.variant {self.variant!r}: expected one of "
                            f"{', '.join(PPO_VARIANTS)}")
        if self.timesteps < 0:
            problems.append(f"PPOConfig.timesteps must be >= 0, got {self.timesteps}")
        if not 0.0 < self.reuse_action_std_nm <= ANKLE_GEAR_NM:
            problems.append(f"PPOConfig.reuse_action_std_nm must be in (0, {ANKLE_GEAR_NM}] N·m, "
                            f"got {self.reuse_action_std_nm}")
        if problems:
            raise ConfigError(problems)


@dataclass(frozen=True)
class Demonstrations:
    """Frames the imitation policy is fitted on: ``obs`` (N, d) in the observation set's
    dimensions (SI units, as the Env returns them), ``torque_nm`` (N,) the expert's label."""

    obs: NDArray[np.float64]
    torque_nm: NDArray[np.float64]

    def __post_init__(self) -> None:
        if self.obs.ndim != 2 or self.torque_nm.shape != (len(self.obs),) or len(self.obs) < 2:
            raise ConfigError(f"Demonstrations: need obs (N, d) and torque_nm (N,) with N >= 2, "
                              f"got {self.obs.shape} and {self.torque_nm.shape}")


class PPOPolicy:
    """A trained PPO ankle: ``policy(obs (E, d)) -> torque (E,)`` N·m (deterministic).

    ``model`` is anything with stable-baselines3's ``predict(obs, deterministic=True)`` (the
    algorithm or its policy network); ``timesteps`` the environment steps trained.
    """

    def __init__(self, model: Any, obs_rms: Any, timesteps: int, episodes: int) -> None:
        self.model = model
        self.obs_mean = np.asarray(obs_rms.mean, dtype=np.float64).copy()
        self.obs_var = np.asarray(obs_rms.var, dtype=np.float64).copy()
        self.timesteps = timesteps
        self.training_episodes = episodes

    def __call__(self, obs: NDArray[np.float64]) -> NDArray[np.float64]:
        z = np.clip((obs - self.obs_mean) / np.sqrt(self.obs_var + 1e-8), -10.0, 10.0)
        action, _ = self.model.predict(z.astype(np.float32), deterministic=True)
        return np.clip(np.asarray(action, dtype=np.float64).reshape(-1), -1.0, 1.0) * ANKLE_GEAR_NM


def reuse_imitation_policy(model: Any, obs_rms: Any, demonstrations: Demonstrations,
                           config: PPOConfig, *, seed: int) -> float:
    """Policy reuse (module docstring): start PPO's actor as the imitation policy, in place.

    Sets ``obs_rms`` (``VecNormalize``'s running statistics) to the demonstrations' mean,
    variance and count; fits the actor's mean network (``mlp_extractor.policy_net`` +
    ``action_net``) to ``clip(torque_nm / ANKLE_GEAR_NM, −1, 1)`` on the normalised frames by
    Adam on the mean-squared error (``reuse_epochs`` epochs, shuffled by a generator seeded with
    ``seed``); sets ``log_std`` to ``log(reuse_action_std_nm / ANKLE_GEAR_NM)``. Returns the
    final training MAE in N·m. The critic is left as initialised.
    """
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return _fit_actor(model, obs_rms, demonstrations, config, seed=seed)
    finally:
        torch.set_num_threads(threads)


def _fit_actor(model: Any, obs_rms: Any, demonstrations: Demonstrations, config: PPOConfig, *,
               seed: int) -> float:
    import torch

    x = np.asarray(demonstrations.obs, dtype=np.float64)
    obs_rms.mean = x.mean(axis=0)
    obs_rms.var = x.var(axis=0)
    obs_rms.count = float(len(x))
    z = np.clip((x - obs_rms.mean) / np.sqrt(obs_rms.var + 1e-8), -10.0, 10.0)
    y = np.clip(np.asarray(demonstrations.torque_nm, dtype=np.float64) / ANKLE_GEAR_NM, -1, 1)
    policy = model.policy
    zt = torch.as_tensor(z, dtype=torch.float32)
    yt = torch.as_tensor(y, dtype=torch.float32).reshape(-1, 1)
    params = [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters()]
    opt = torch.optim.Adam(params, lr=config.reuse_learning_rate)
    gen = torch.Generator().manual_seed(seed)

    def mean_action(batch: Any) -> Any:
        features = policy.extract_features(batch, policy.pi_features_extractor)
        return policy.action_net(policy.mlp_extractor.forward_actor(features))

    policy.set_training_mode(True)
    for _ in range(config.reuse_epochs):
        order = torch.randperm(len(zt), generator=gen)
        for lo in range(0, len(zt), config.reuse_batch_size):
            i = order[lo : lo + config.reuse_batch_size]
            loss: Any = torch.mean((mean_action(zt[i]) - yt[i]) ** 2)
            opt.zero_grad()
            loss.backward()
            opt.step()
    policy.set_training_mode(False)
    with torch.no_grad():
        policy.log_std.fill_(math.log(config.reuse_action_std_nm / ANKLE_GEAR_NM))
        mae = torch.mean(torch.abs(mean_action(zt).clamp(-1, 1) - yt)).item()
    return float(mae * ANKLE_GEAR_NM)


def _frozen_copy(policy: Any) -> Any:
    """A copy of a stable-baselines3 policy (its own save/load, through memory), in eval mode.

    The copy's construction draws initial weights from torch's global generator; it runs on a
    fork of that generator so that training goes on exactly as without the snapshot."""
    import torch

    buf = io.BytesIO()
    policy.save(buf)
    buf.seek(0)
    with torch.random.fork_rng(devices=[]):
        clone = type(policy).load(buf, device="cpu")
    clone.set_training_mode(False)
    return clone


def train_ppo(condition: str, observation_set: str, config: PPOConfig, *, seed: int,
              demonstrations: Demonstrations | None = None,
              snapshots: Sequence[int] = (),
              on_snapshot: Callable[[int, PPOPolicy], None] | None = None) -> PPOPolicy:
    """Train PPO (``config.variant``) for ``config.timesteps`` steps; torch on one thread.

    ``timesteps`` 0 returns the initial policy (for ``"enhanced"``: the reused imitation policy,
    PPO's starting point).

    ``demonstrations`` are required by ``"enhanced"`` (policy reuse) and refused by ``"plain"``.
    For each budget in ``snapshots`` (each < ``config.timesteps``) ``on_snapshot(budget, policy)``
    is called with a frozen copy once training has passed it (module docstring). Returns the
    final policy.
    """
    try:
        import torch
        from stable_baselines3 import PPO
        from stable_baselines3.common.callbacks import BaseCallback
        from stable_baselines3.common.monitor import Monitor
        from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize
    except ImportError as err:  # pragma: no cover - sb3 is in the rl extra
        raise ImportError("the PPO comparator needs stable-baselines3: "
                          "pip install 'gaitdata[rl]'") from err
    from replay.systems.transtibial.env import TranstibialEnv

    problems = []
    if config.variant == "enhanced" and demonstrations is None:
        problems.append("train_ppo: the 'enhanced' variant reuses the imitation policy and needs "
                        "demonstrations=Demonstrations(obs, torque_nm)")
    if config.variant == "plain" and demonstrations is not None:
        problems.append("train_ppo: the 'plain' variant trains from scratch; pass no "
                        "demonstrations (or use variant='enhanced')")
    if any(not 0 < b < config.timesteps for b in snapshots):
        problems.append(f"train_ppo: snapshots {list(snapshots)} must lie in "
                        f"(0, {config.timesteps})")
    if problems:
        raise ConfigError(problems)

    def make() -> Any:
        return Monitor(TranstibialEnv(condition=condition, observation_set=observation_set,
                                      max_steps=config.max_episode_steps))

    venv = DummyVecEnv([make])
    venv.seed(seed)
    norm = VecNormalize(venv, norm_obs=True, norm_reward=False)
    monitor: Any = venv.envs[0]
    pending = sorted(set(snapshots))

    class _Snapshots(BaseCallback):
        def _on_rollout_start(self) -> None:
            # Called before each roll-out, i.e. after the update of the previous one.
            while pending and self.num_timesteps >= pending[0]:
                budget = pending.pop(0)
                if on_snapshot is not None:
                    on_snapshot(budget, PPOPolicy(_frozen_copy(model.policy), norm.obs_rms,
                                                  self.num_timesteps,
                                                  len(monitor.get_episode_lengths())))

        def _on_step(self) -> bool:
            return True

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        policy_kwargs: dict[str, Any] = {"net_arch": list(config.hidden_sizes)}
        model = PPO(
            "MlpPolicy", norm, n_steps=min(config.n_steps, config.timesteps or config.n_steps),
            batch_size=config.batch_size, n_epochs=config.n_epochs,
            learning_rate=config.learning_rate, gamma=config.gamma,
            gae_lambda=config.gae_lambda, clip_range=config.clip_range,
            policy_kwargs=policy_kwargs, seed=seed, verbose=0, device="cpu",
        )
        if demonstrations is not None:
            reuse_imitation_policy(model, norm.obs_rms, demonstrations, config, seed=seed)
        if config.timesteps > 0:
            model.learn(total_timesteps=config.timesteps, callback=_Snapshots())
    finally:
        torch.set_num_threads(threads)
    episodes = len(monitor.get_episode_lengths())
    return PPOPolicy(model, norm.obs_rms, int(model.num_timesteps), episodes)
