"""``AnkleAAN``: one simulated subject of ``ankle-aan`` as a gymnasium ``Env`` (a step = a stride).

``reset`` walks a ramp-up and a baseline in transparent mode, builds the subject's eq. 4 target
from the baseline and returns the state of the first assisted stride; each ``step(action)`` applies
the force-field width d = ρ·``action[0]`` (the actor's d̃ of eq. 13, Box [0, 1]; d at least
``D_MIN_RAD``) for one stride and returns the stride's
state S = [e_φ, e_p, e_rms] (eq. 5; float32, fraction of the cycle and rad) and the reward −r
(eq. 6, %²/deg²). ``terminated`` when the walk becomes unsafe (non-finite angle, ankle outside
``ankle_range_deg``); ``truncated`` after ``max_strides``.

``reset(seed=…, options={"subject": int})``: the subject (sampled from the seed unless given).
``ramp_s`` + ``baseline_s`` (8 s + 8 s) of transparent walking per reset keep resets cheap for
RL; the protocol's B is longer (the phase estimator settles to ~2 % rms within ~20 s).
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from replay.systems.ankle_aan.physics import AnkleAANBatch, AnkleSimConfig, natural_pattern
from replay.systems.ankle_aan.problem import RHO_RAD

__all__ = ["D_MIN_RAD", "AnkleAAN"]

D_MIN_RAD = math.radians(0.1)
"""Smallest width the Env accepts (d > 0 in eq. 1)."""
_OBS = np.array([1.0, math.pi, math.pi], dtype=np.float32)


class _Fixed:
    def __init__(self, d: float) -> None:
        self.d = d
        self.last: tuple[NDArray[np.float64], float] | None = None

    def start(self, i: int) -> float:
        return self.d

    def stride(self, i: int, state: NDArray[np.float64], cost: float) -> float:
        self.last = (state, cost)
        return self.d


class AnkleAAN(gym.Env[NDArray[np.float32], NDArray[np.float32]]):
    """Gymnasium environment around one walker of :class:`AnkleAANBatch`."""

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012

    def __init__(
        self, *, config: AnkleSimConfig | None = None, max_strides: int = 100,
        baseline_s: float = 8.0, ramp_s: float = 8.0, n_subjects: int = 1000,
    ) -> None:
        if max_strides < 1 or not baseline_s > 0 or not ramp_s > 0 or n_subjects < 1:
            raise ConfigError("AnkleAAN: max_strides, baseline_s, ramp_s, n_subjects must be > 0")
        self.config = config if config is not None else AnkleSimConfig()
        self.max_strides = int(max_strides)
        self.baseline_s = float(baseline_s)
        self.ramp_s = float(ramp_s)
        self.n_subjects = int(n_subjects)
        self.action_space = gym.spaces.Box(
            low=np.zeros(1, dtype=np.float32), high=np.ones(1, dtype=np.float32),
            dtype=np.float32,
        )
        self.observation_space = gym.spaces.Box(low=-_OBS, high=_OBS, dtype=np.float32)
        self._sim: AnkleAANBatch | None = None
        self._strides = 0
        self.subject = 0

    def _stride(self, d: float) -> tuple[NDArray[np.float64], float, bool]:
        assert self._sim is not None
        ctl = _Fixed(d)
        w = self._sim.walk(5.0 * self.config.stride_s, assist=True, controller=ctl,
                           max_strides=1)
        lo, hi = (math.radians(v) for v in self.config.ankle_range_deg)
        th = w.theta_rad[0]
        safe = bool(np.all(np.isfinite(th)) and th.min() >= lo and th.max() <= hi)
        if ctl.last is None:  # no heel strike detected within 5 strides: the walk is lost
            return np.zeros(3), 1e4, False
        state, cost = ctl.last
        return state, cost, safe and bool(np.all(np.isfinite(state)))

    def _obs(self, s: NDArray[np.float64]) -> NDArray[np.float32]:
        return np.clip(np.nan_to_num(s), -_OBS, _OBS).astype(np.float32)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        super().reset(seed=seed)
        opts = dict(options or {})
        subject = opts.pop("subject", None)
        if opts:
            raise ConfigError(f"AnkleAAN.reset: unknown options {sorted(opts)}; expected subject")
        self.subject = (int(self.np_random.integers(self.n_subjects)) if subject is None
                        else int(subject))
        sim_seed = int(self.np_random.integers(2**31 - 1))
        self._sim = AnkleAANBatch(1, seed=sim_seed, config=self.config, subjects=[self.subject])
        self._sim.walk(self.ramp_s)
        base = self._sim.walk(self.baseline_s)
        first = base.n_samples // 2
        self._sim.set_target(natural_pattern(base.phase_rad[0], base.theta_rad[0], first)[None])
        self._strides = 0
        state, cost, _ = self._stride(RHO_RAD)
        return self._obs(state), {"subject": self.subject, "cost": cost}

    def step(
        self, action: NDArray[np.float32]
    ) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        if self._sim is None:
            raise ConfigError("AnkleAAN.step: call reset() first")
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(-1), 0.0, 1.0)
        d = max(RHO_RAD * float(a[0]), D_MIN_RAD)
        state, cost, safe = self._stride(d)
        self._strides += 1
        truncated = self._strides >= self.max_strides
        return self._obs(state), -float(cost), not safe, truncated, {"cost": cost, "d_rad": d}
