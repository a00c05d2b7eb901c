"""The transtibial simulator: a MuJoCo walker whose right ankle is a prosthesis (issue 12).

papers/il-vs-rl-transtibial-prosthesis-mujoco.txt. Pieces:

- :mod:`.model` — ``walker.xml`` (adapted from gymnasium's walker2d,
  MIT, ``NOTICE.md``), the "original" / "prosthesis" right shank-foot mass properties
  (:data:`CONDITIONS`), the observation sets ``full`` / ``reduced`` / ``minimal``
  (:data:`OBSERVATION_SETS`, our 17 / 11 / 10 for the paper's 36 / 22 / 16);
- :mod:`.expert` — the SIMBICON-style expert controller built here;
- :class:`Walker` (:mod:`.physics`) — MuJoCo physics + expert body + the externally driven right
  ankle, fall predicate;
- :class:`TranstibialEnv` — the gymnasium Env (reward eq. 1) for PPO and ``check_env``;
- :func:`rollout` (:mod:`.protocol`) — batched closed-loop roll-outs; :func:`compare` — the
  paper's MAE metrics;
- :func:`record_demonstrations` — expert roll-outs as a LeRobot dataset;
- :func:`train_ppo` — the stable-baselines3 PPO comparator, ``plain`` or ``enhanced`` (policy
  reuse of the imitation policy, :class:`Demonstrations`; :data:`PPO_VARIANTS`);
- :func:`run_il_vs_rl` — ``gait demo il-vs-rl``.

Needs ``mujoco`` (extra ``mujoco``); PPO needs ``stable-baselines3`` (extra ``rl``), BC ``torch``.
Everything heavy is imported on first use.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from replay.systems.transtibial.model import (
    CONDITIONS,
    OBSERVATION_NAMES,
    OBSERVATION_SETS,
    PAPER_DIMS,
    observation_indices,
)

if TYPE_CHECKING:
    from replay.systems.transtibial.demo import ComparisonConfig, run_il_vs_rl
    from replay.systems.transtibial.env import TranstibialEnv
    from replay.systems.transtibial.physics import Walker, WalkerConfig
    from replay.systems.transtibial.ppo import PPO_VARIANTS, Demonstrations, PPOConfig, train_ppo
    from replay.systems.transtibial.protocol import Episode, compare, cycle_profiles, rollout
    from replay.systems.transtibial.record import record_demonstrations

__all__ = [
    "CONDITIONS",
    "OBSERVATION_NAMES",
    "OBSERVATION_SETS",
    "PAPER_DIMS",
    "PPO_VARIANTS",
    "ComparisonConfig",
    "Demonstrations",
    "Episode",
    "PPOConfig",
    "TranstibialEnv",
    "Walker",
    "WalkerConfig",
    "compare",
    "cycle_profiles",
    "observation_indices",
    "record_demonstrations",
    "rollout",
    "run_il_vs_rl",
    "train_ppo",
]

_LAZY = {
    "ComparisonConfig": "demo", "run_il_vs_rl": "demo",
    "record_demonstrations": "record", "TranstibialEnv": "env", "PPOConfig": "ppo",
    "PPO_VARIANTS": "ppo", "Demonstrations": "ppo",
    "train_ppo": "ppo", "Episode": "protocol", "compare": "protocol", "cycle_profiles": "protocol",
    "rollout": "protocol", "Walker": "physics", "WalkerConfig": "physics",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(f"replay.systems.transtibial.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'replay.systems.transtibial' has no attribute {name!r}")
