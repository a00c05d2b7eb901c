"""Expert demonstrations as a LeRobot v3.0 dataset, through :class:`gaitdata.lerobot.DatasetWriter`.

One episode per seed: the expert walks ``steps`` control steps (10 ms) of the chosen limb
condition. Frame columns (fps 100):

- ``observation.state`` float32 (17,) — the full observation (``model.OBSERVATION_NAMES``, SI
  units in the feature's ``unit`` list); a reduced set is a selection of its dimensions;
- ``action`` float32 (1,) ``ankle_r_torque_nm`` — the expert's right-ankle torque in that state
  (the label behaviour cloning fits);
- ``observation.applied_torque`` float32 (1,) — the torque actually applied (differs from the
  label only when ``action_noise_nm`` > 0);
- ``observation.fsm_phase`` int64 (1,) — the expert's FSM state (``expert.FSM_STATES``), the gait
  phase used by the open-loop replay's per-phase errors.

``action_noise_nm`` > 0 perturbs the *applied* torque with Gaussian noise of that standard
deviation while the label stays the expert's clean torque (DART, Laskey et al. 2017): the
demonstrations then visit the states a slightly wrong policy reaches, and the expert says how to
recover from them. Episode metadata: seed, condition, noise, fell, steps walked.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gaitdata.lerobot import DatasetWriter, Feature
from replay.systems.transtibial.expert import FSM_STATES
from replay.systems.transtibial.model import OBSERVATION_NAMES, OBSERVATION_UNITS
from replay.systems.transtibial.physics import Walker, WalkerConfig
from replay.systems.transtibial.protocol import Episode

__all__ = [
    "ACTION_FEATURE",
    "STATE_FEATURE",
    "record_demonstrations",
    "record_episode",
    "write_episodes",
]

STATE_FEATURE = "observation.state"
ACTION_FEATURE = "action"


def record_episode(condition: str, seed: int, steps: int, *, action_noise_nm: float = 0.0,
                   config: WalkerConfig | None = None) -> Episode:
    """One expert roll-out (stops at a fall); noise on the applied torque as in the module doc."""
    base = config or WalkerConfig()
    w = Walker(dataclasses.replace(base, condition=condition))
    rng = np.random.default_rng(seed)
    noise_rng = np.random.default_rng([seed, 1])
    obs = np.zeros((steps, 17))
    applied, expert = np.zeros(steps), np.zeros(steps)
    fsm = np.zeros(steps, dtype=np.int64)
    current = w.reset(rng)
    n, fell = steps, False
    for t in range(steps):
        obs[t] = current
        label = w.expert_ankle_torque()
        info = w.step(label + action_noise_nm * float(noise_rng.standard_normal())
                      if action_noise_nm > 0 else None)
        applied[t], expert[t], fsm[t] = info.applied_ankle_nm, label, info.fsm_state
        if info.fallen:
            n, fell = t + 1, True
            break
        current = w.observation()
    return Episode(seed=seed, condition=condition, obs=obs[:n], applied_nm=applied[:n],
                   expert_nm=expert[:n], fsm=fsm[:n], fell=fell, steps_before_fall=n,
                   distance_m=float(w.data.qpos[0]))


def record_demonstrations(
    out: str | Path,
    *,
    condition: str,
    seeds: Sequence[int],
    steps: int,
    action_noise_nm: float = 0.0,
) -> Path:
    """Write one expert episode per seed as a LeRobot dataset at ``out`` (atomically)."""
    episodes = [record_episode(condition, int(seed), steps, action_noise_nm=action_noise_nm)
                for seed in seeds]
    return write_episodes(out, episodes, condition=condition,
                          task=f"walk, {condition} right shank/foot, expert ankle",
                          meta={"action_noise_nm": action_noise_nm})


def write_episodes(out: str | Path, episodes: Sequence[Episode], *, condition: str, task: str,
                   meta: dict[str, Any]) -> Path:
    """Write roll-outs (:class:`.protocol.Episode`) as a LeRobot dataset
    with the features of the module docstring: ``action`` is each state's expert label,
    ``observation.applied_torque`` what was applied (the expert's, a noisy one, or a learned
    policy's when the expert relabels a clone's roll-outs, DAgger). ``meta`` goes into the
    dataset's and every episode's metadata."""
    features = {
        STATE_FEATURE: Feature("float32", (17,), list(OBSERVATION_NAMES),
                               extra={"unit": list(OBSERVATION_UNITS)}),
        ACTION_FEATURE: Feature("float32", (1,), ["ankle_r_torque_nm"], extra={"unit": ["N·m"]}),
        "observation.applied_torque": Feature("float32", (1,), ["ankle_r_applied_torque_nm"],
                                              extra={"unit": ["N·m"]}),
        "observation.fsm_phase": Feature("int64", (1,), ["fsm_state"],
                                         extra={"unit": ["1"], "labels": list(FSM_STATES)}),
    }
    dmeta = {"simulator": "transtibial", "condition": condition,
             "paper": "il-vs-rl-transtibial-prosthesis-mujoco.txt", **meta}
    with DatasetWriter(out, fps=100, features=features, robot_type="planar_walker",
                       gaitdata_meta=dmeta) as writer:
        for ep in episodes:
            writer.add_episode(
                {STATE_FEATURE: ep.obs, ACTION_FEATURE: ep.expert_nm,
                 "observation.applied_torque": ep.applied_nm,
                 "observation.fsm_phase": ep.fsm},
                task=task,
                metadata={"seed": int(ep.seed), "condition": condition, "fell": ep.fell,
                          "steps": ep.steps_before_fall, **meta},
            )
    return Path(out)
