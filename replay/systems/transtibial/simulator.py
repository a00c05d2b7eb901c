"""``transtibial`` in the simulator registry: the contract's faces of the MuJoCo walker.

- :meth:`TranstibialSimulator.make_env` — :class:`.env.TranstibialEnv`
  (options ``condition``, ``observation_set``, ``max_steps``);
- :meth:`TranstibialSimulator.batch` — E walkers in lock step; one update = one 10 ms control
  step with the right-ankle torque (E, 1) N·m as the settings; the state is the full observation
  (17,) after the step, the signals ``pelvis_height_m`` / ``pelvis_pitch_rad`` feed the spec's
  no-fall gates (``gaitdata.problems.TRANSTIBIAL``);
- :meth:`TranstibialSimulator.rollout` — the generic update loop, with the policy fed the columns
  it was fitted on (a behaviour-cloning policy of a reduced observation set names its inputs in
  ``x_names_``).

``gait replay POLICY --sim transtibial --set condition=prosthesis --updates 1000`` walks the
policy for 1000 steps (10 s) and fails the gate when the walker falls.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from replay.gates import Trajectories
from replay.simulator import Simulator, UpdateResult
from replay.systems.transtibial.problem import OBSERVATION_NAMES, TRANSTIBIAL

__all__ = ["TranstibialBatch", "TranstibialSimulator"]

Array = NDArray[np.float64]


class TranstibialBatch:
    """E walkers stepping together; ``run(torque (E, 1))`` is one control step."""

    def __init__(self, n_episodes: int, seed: int, condition: str) -> None:
        from replay.systems.transtibial.physics import Walker, WalkerConfig

        self.walkers = [Walker(WalkerConfig(condition=condition)) for _ in range(n_episodes)]
        self.obs = np.stack([w.reset(np.random.default_rng([seed, e]))
                             for e, w in enumerate(self.walkers)])
        self.started = False

    def run(self, settings: Array) -> UpdateResult:
        torque = np.asarray(settings, dtype=np.float64).reshape(len(self.walkers), -1)[:, 0]
        if self.started:  # the first call reports the initial state (s(0) of the update loop)
            for e, w in enumerate(self.walkers):
                w.step(float(torque[e]) if np.isfinite(torque[e]) else 0.0)
                self.obs[e] = w.observation()
        self.started = True
        height = np.array([[float(w.data.xpos[w.wm.pelvis_body][2])] for w in self.walkers])
        return UpdateResult(
            state=self.obs.copy(),
            signals={"pelvis_height_m": height, "pelvis_pitch_rad": self.obs[:, 1:2].copy()},
            finite=np.asarray(np.isfinite(self.obs).all(axis=1, keepdims=True), dtype=bool),
        )


class _Columns:
    """A policy fed the named columns of the full observation."""

    def __init__(self, policy: Any, idx: list[int]) -> None:
        self.policy, self.idx = policy, idx

    def predict(self, x: Array) -> Array:
        return np.asarray(self.policy.predict(x[:, self.idx]), dtype=np.float64)


class TranstibialSimulator(Simulator):
    """The registered ``transtibial`` simulator (module docstring)."""

    spec: ClassVar = TRANSTIBIAL
    description: ClassVar[str] = (
        "MuJoCo planar walker with a powered right-ankle prosthesis (expert body, learned ankle "
        "torque), original or prosthesis shank/foot, fall gates"
    )
    paper: ClassVar[str | None] = "il-vs-rl-transtibial-prosthesis-mujoco.txt"
    options: ClassVar[dict[str, Any]] = {
        "condition": "original", "observation_set": "full", "max_steps": 10_000}

    def __init__(self, config: Mapping[str, Any] | None = None) -> None:
        super().__init__(config)
        from replay.systems.transtibial.model import CONDITIONS, observation_indices

        observation_indices(str(self.config["observation_set"]))
        if self.config["condition"] not in CONDITIONS:
            raise ConfigError(f"simulator transtibial: condition must be one of "
                              f"{', '.join(CONDITIONS)}, got {self.config['condition']!r}")

    def make_env(self) -> Any:
        from replay.systems.transtibial.env import TranstibialEnv

        return TranstibialEnv(condition=str(self.config["condition"]),
                              observation_set=str(self.config["observation_set"]),
                              max_steps=int(self.config["max_steps"]))

    def batch(self, n_episodes: int, seed: int,
              subjects: Sequence[int] | None = None) -> TranstibialBatch:
        return TranstibialBatch(n_episodes, seed, str(self.config["condition"]))

    def rollout(self, policy: Any, *, initial: Array, n_updates: int, seed: int,
                subjects: Sequence[int] | None = None, spec: Any = None) -> Trajectories:
        names = getattr(policy, "x_names_", None)
        if isinstance(names, list):  # "observation.state.hip_r_rad" (frames of a dataset) too
            names = [n.removeprefix("observation.state.") for n in names]
        if isinstance(names, list) and names != list(OBSERVATION_NAMES):
            missing = [n for n in names if n not in OBSERVATION_NAMES]
            if missing:
                raise ConfigError(
                    f"simulator transtibial: the policy takes {', '.join(missing)}, which the "
                    f"walker does not observe ({', '.join(OBSERVATION_NAMES)})")
            policy = _Columns(policy, [OBSERVATION_NAMES.index(n) for n in names])
        return super().rollout(policy, initial=initial, n_updates=n_updates, seed=seed,
                               subjects=subjects, spec=spec)
