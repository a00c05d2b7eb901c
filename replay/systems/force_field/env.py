"""``ForceFieldEnv``: the force-field training problem as a gymnasium ``Env`` (one λ per step).

One step is one training trial of one simulated subject at one stiffness λ: the action is λ
normalised to Box [0, 1], shape (1,), λ = 0.1 + 0.9·a (clipped; gymnasium's checker asks for a
[0, 1] or [−1, 1] box; :meth:`ForceFieldEnv.action_of` converts back). The observation is the
trial's [EG (J), TE (m), J] as float32 (3,) (clipped to EG ∈ [0, 100] J, TE ∈ [0, 1] m,
J ∈ [−1000, 100]), the reward is J = EG − β·TE (eq. 10), and the episode is the paper's 21 training
trials (``truncated`` after ``n_trials``; never ``terminated``). The subject learns across the
trials of an episode (:class:`.physics.ForceFieldBatch`).

``reset(seed=…, options={"subject": int})``: a fresh subject (id sampled from the seed unless
given) from the population of ``population_seed``; the first observation is a transparent trial
(no field), the paper's TR1.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from replay.systems.force_field.physics import (
    LAMBDA_RANGE,
    ForceFieldBatch,
    ForceFieldConfig,
    Subjects,
)

__all__ = ["ForceFieldEnv"]

_OBS_LOW = np.array([0.0, 0.0, -1000.0], dtype=np.float32)
_OBS_HIGH = np.array([100.0, 1.0, 100.0], dtype=np.float32)


class ForceFieldEnv(gym.Env[NDArray[np.float32], NDArray[np.float32]]):
    """Gymnasium environment around one simulated subject; see the module docstring."""

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012

    def __init__(self, *, config: ForceFieldConfig | None = None, n_trials: int = 21,
                 population_seed: int = 0) -> None:
        self.config = config or ForceFieldConfig()
        self.n_trials = int(n_trials)
        self.population_seed = int(population_seed)
        self.action_space = gym.spaces.Box(low=0.0, high=1.0, shape=(1,), dtype=np.float32)
        self.observation_space = gym.spaces.Box(low=_OBS_LOW, high=_OBS_HIGH, dtype=np.float32)
        self._sim: ForceFieldBatch | None = None
        self._k = 0

    @staticmethod
    def lambda_of(action: NDArray[Any]) -> float:
        """λ for a normalised action a ∈ [0, 1] (clipped)."""
        a = float(np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[0], 0.0, 1.0))
        return LAMBDA_RANGE[0] + (LAMBDA_RANGE[1] - LAMBDA_RANGE[0]) * a

    @staticmethod
    def action_of(lam: float) -> NDArray[np.float32]:
        """The normalised action (1,) for a stiffness λ ∈ [0.1, 1]."""
        lo, hi = LAMBDA_RANGE
        return np.array([(lam - lo) / (hi - lo)], dtype=np.float32)

    def _obs(self, eg: float, te: float, j: float) -> NDArray[np.float32]:
        out: NDArray[np.float32] = np.clip(np.array([eg, te, j], dtype=np.float32), _OBS_LOW,
                                           _OBS_HIGH)
        return out

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[NDArray[np.float32], dict[str, Any]]:
        super().reset(seed=seed)
        opts = options or {}
        sid = int(opts["subject"]) if "subject" in opts else int(self.np_random.integers(0, 10**6))
        subjects = Subjects.sample(1, self.population_seed, self.config,
                                   ids=np.array([sid], dtype=np.int64))
        self._sim = ForceFieldBatch(subjects, seed=int(self.np_random.integers(0, 2**31)),
                                    config=self.config)
        self._k = 0
        r = self._sim.run_trial(None)
        info = {"subject": sid, "skill": float(self._sim.subjects.skill[0]),
                "transparent": True}
        return self._obs(float(r.eg_j[0]), float(r.te_m[0]), float(r.j[0])), info

    def step(self, action: NDArray[np.float32]) -> tuple[
            NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        if self._sim is None:
            raise RuntimeError("ForceFieldEnv: call reset() before step()")
        lam = self.lambda_of(action)
        r = self._sim.run_trial(np.array([lam]))
        self._k += 1
        j = float(r.j[0])
        info = {"lambda": lam, "engagement": float(r.engagement[0]),
                "skill": float(self._sim.subjects.skill[0]), "trial": self._k}
        obs = self._obs(float(r.eg_j[0]), float(r.te_m[0]), j)
        return obs, j, False, self._k >= self.n_trials, info
