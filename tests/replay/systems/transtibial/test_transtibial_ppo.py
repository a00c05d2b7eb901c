"""Enhanced PPO's policy reuse and the budget snapshots (papers/il-vs-rl-…, Sec. III-F)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from gaitdata.errors import ConfigError
from replay.systems.transtibial.model import ANKLE_GEAR_NM
from replay.systems.transtibial.ppo import (
    Demonstrations,
    PPOConfig,
    PPOPolicy,
    reuse_imitation_policy,
    train_ppo,
)


@pytest.fixture(autouse=True)
def _one_torch_thread() -> None:
    import torch

    torch.set_num_threads(1)


TINY = PPOConfig(timesteps=192, n_steps=64, batch_size=32, n_epochs=1, hidden_sizes=(16, 16),
                 max_episode_steps=200)


def _linear_demonstrations(n: int = 1000, d: int = 10) -> tuple[Demonstrations, np.ndarray]:
    """Frames of a known torque law: τ = 30·(x0 − 1)/2 − 15·(x1 + 3)/0.5 N·m (in SI units)."""
    rng = np.random.default_rng(7)
    x = rng.normal(size=(n, d)) * np.linspace(0.5, 2.0, d) + np.arange(d)
    x[:, 0] = rng.normal(1.0, 2.0, n)
    x[:, 1] = rng.normal(-3.0, 0.5, n)
    tau = 30.0 * (x[:, 0] - 1.0) / 2.0 - 15.0 * (x[:, 1] + 3.0) / 0.5
    return Demonstrations(obs=x, torque_nm=tau), tau


def test_policy_reuse_starts_the_actor_as_the_imitation_policy() -> None:
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from replay.systems.transtibial.env import TranstibialEnv

    demos, tau = _linear_demonstrations()
    norm = VecNormalize(DummyVecEnv([lambda: TranstibialEnv(observation_set="minimal",
                                                            max_steps=50)]), norm_reward=False)
    model = PPO("MlpPolicy", norm, n_steps=64, seed=0, device="cpu",
                policy_kwargs={"net_arch": [64, 64]})
    before = np.mean(np.abs(PPOPolicy(model, norm.obs_rms, 0, 0)(demos.obs) - tau))
    cfg = PPOConfig(reuse_epochs=50, reuse_batch_size=128)
    fit_mae_nm = reuse_imitation_policy(model, norm.obs_rms, demos, cfg, seed=0)
    rms: Any = norm.obs_rms
    np.testing.assert_allclose(rms.mean, demos.obs.mean(axis=0))
    np.testing.assert_allclose(rms.var, demos.obs.var(axis=0))
    assert rms.count == len(demos.obs)
    std = float(np.exp(model.policy.log_std.detach().numpy())[0]) * ANKLE_GEAR_NM
    assert std == pytest.approx(cfg.reuse_action_std_nm, rel=1e-5)
    after = np.mean(np.abs(PPOPolicy(model, norm.obs_rms, 0, 0)(demos.obs) - tau))
    # The law's torques spread ~42 N·m (std); the reused actor must reproduce them closely.
    assert after < 2.0 < 0.1 * before
    assert fit_mae_nm == pytest.approx(after, rel=0.05)


def test_snapshots_equal_shorter_runs_and_variants_check_their_inputs() -> None:
    got: dict[int, PPOPolicy] = {}

    def keep(budget: int, policy: PPOPolicy) -> None:
        got[budget] = policy

    final = train_ppo("original", "minimal", TINY, seed=3, snapshots=(64, 128), on_snapshot=keep)
    assert sorted(got) == [64, 128] and final.timesteps == 192
    short = train_ppo("original", "minimal", PPOConfig(**{**TINY.__dict__, "timesteps": 128}),
                      seed=3)
    x = np.random.default_rng(0).normal(size=(32, 10))
    np.testing.assert_array_equal(got[128](x), short(x))
    np.testing.assert_array_equal(got[128].obs_mean, short.obs_mean)
    assert not np.array_equal(got[64](x), short(x))
    assert got[128].timesteps == short.timesteps == 128
    demos, _ = _linear_demonstrations()
    with pytest.raises(ConfigError, match="needs"):
        train_ppo("original", "minimal", PPOConfig(variant="enhanced"), seed=0)
    with pytest.raises(ConfigError, match="from scratch"):
        train_ppo("original", "minimal", TINY, seed=0, demonstrations=demos)
    with pytest.raises(ConfigError, match="variant"):
        PPOConfig(variant="vanilla")


def test_enhanced_ppo_trains_from_the_reused_policy() -> None:
    demos, _ = _linear_demonstrations()
    cfg = PPOConfig(**{**TINY.__dict__, "variant": "enhanced", "timesteps": 64, "reuse_epochs": 2})
    policy = train_ppo("original", "minimal", cfg, seed=1, demonstrations=demos)
    assert policy.timesteps == 64 and policy.training_episodes >= 0
    # The normaliser started from the demonstrations (count N) and moved only by 64 frames.
    assert np.all(np.abs(policy.obs_mean - demos.obs.mean(axis=0))
                  < 64 / len(demos.obs) * (np.abs(demos.obs).max(axis=0) + 20.0))
    assert math.isfinite(float(policy(demos.obs[:5]).sum()))
    start = train_ppo("original", "minimal", PPOConfig(**{**cfg.__dict__, "timesteps": 0}), seed=1,
                      demonstrations=demos)
    assert start.timesteps == 0 and start.training_episodes == 0
    np.testing.assert_allclose(start.obs_mean, demos.obs.mean(axis=0))
