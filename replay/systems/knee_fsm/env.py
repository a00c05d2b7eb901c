"""``KneeFSM``: the knee-prosthesis tuning problem of the paper as a gymnasium ``Env``.

One env step is one impedance update (eq. 4) held for ``config.cycles_per_update`` gait cycles (4,
as in the paper's online experiment); the observation is the per-phase state x = [ΔP, ΔD] (eq. 3)
averaged over those cycles, phase-major (8,) float32: peak error in rad, duration error as a
fraction of the cycle. The action is the 12 impedance increments as fractions of their Table I
bounds: ``Box(-1, 1, (12,))`` (the normalised space RL libraries expect), applied as
``u = a · bound`` with ``bound`` = the Table I magnitude (:func:`.problem.action_bounds`,
symmetric, phase-major, SI); actions outside [−1, 1] are clipped. ``info["increment"]`` is the
SI increment applied.

Reward = −U(x, u) (eq. 7) summed over the four phases, with Rx = diag(10, 1) and Ru = I on scaled
quantities: x is divided by the success band (2° for ΔP, 0.02 for ΔD) and u by the Table I upper
bound of each parameter, so a state on the edge of the band costs 11 and a maximal update costs 3
per phase. U is evaluated at the state the update was taken in (x_k, u_k), as in eq. 7–8.

``terminated`` when the walk is unsafe: non-finite state, or the knee outside
``config.knee_range_rad``; ``truncated`` after ``max_updates`` updates.
``reset(seed=…, options={"impedance": (12,) SI, "subject": int})``: a subject (sampled unless given)
and an initial impedance sampled uniformly inside :data:`.physics.SAFE_RANGE` (unless
given); the first observation comes from an acclimation block at that impedance.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from replay.systems.knee_fsm.physics import SAFE_RANGE, KneeFSMBatch, SimConfig, SimResult
from replay.systems.knee_fsm.problem import PHASES
from replay.systems.knee_fsm.protocol import step_bounds

__all__ = ["RU", "RX", "STATE_SCALE", "KneeFSM", "cost_u"]

RX = np.diag([10.0, 1.0])
"""State weight of eq. 7 (the paper's Rx = diag(10, 1)), on scaled x."""
RU = np.eye(3)
"""Action weight of eq. 7 (the paper's Ru = I), on scaled u."""
STATE_SCALE = np.array([2.0 * math.pi / 180.0, 0.02])
"""Scale of x per phase: the success band (2°, 2 % of the cycle)."""
_OBS_LIMIT = np.tile(np.array([math.pi, 1.0]), 4).astype(np.float32)


def cost_u(x: NDArray[np.float64], u: NDArray[np.float64]) -> float:
    """U(x, u) of eq. 7 summed over phases: x (8,), u (12,) SI, scaled as in the module doc."""
    ub = step_bounds()[:, 1]
    xs = np.nan_to_num(np.asarray(x, dtype=np.float64), nan=10.0).reshape(4, 2) / STATE_SCALE
    us = (np.asarray(u, dtype=np.float64) / ub).reshape(4, 3)
    return float(np.einsum("pi,ij,pj->", xs, RX, xs) + np.einsum("pi,ij,pj->", us, RU, us))


class KneeFSM(gym.Env[NDArray[np.float32], NDArray[np.float32]]):
    """Gymnasium environment around one simulated subject of :class:`KneeFSMBatch`."""

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012

    def __init__(self, *, config: SimConfig | None = None, max_updates: int = 40) -> None:
        if max_updates < 1:
            raise ConfigError(f"KneeFSM max_updates={max_updates}: expected >= 1")
        self.config = config if config is not None else SimConfig()
        self.max_updates = int(max_updates)
        self.action_scale = np.abs(step_bounds()).max(axis=1)
        """SI increment per unit of action (12,): the Table I magnitude of each parameter."""
        self.action_space = gym.spaces.Box(low=-1.0, high=1.0, shape=(12,), dtype=np.float32)
        self.observation_space = gym.spaces.Box(low=-_OBS_LIMIT, high=_OBS_LIMIT, dtype=np.float32)
        self._sim: KneeFSMBatch | None = None
        self.impedance = np.zeros(12)
        self._x = np.zeros(8)
        self._u = np.zeros(12)
        self._updates = 0
        self.subject = 0

    # ------------------------------------------------------------------------------------------
    def _observe(self, res: SimResult) -> tuple[NDArray[np.float64], bool]:
        x = res.errors[0].mean(axis=0)
        lo, hi = self.config.knee_range_rad
        safe = bool(
            res.finite.all()
            and np.isfinite(x).all()
            and res.knee_min_rad.min() >= lo
            and res.knee_max_rad.max() <= hi
        )
        return x, safe

    def _obs32(self, x: NDArray[np.float64]) -> NDArray[np.float32]:
        x = np.nan_to_num(x, nan=0.0, posinf=0.0, neginf=0.0)
        return np.clip(x, -_OBS_LIMIT, _OBS_LIMIT).astype(np.float32)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"impedance", "subject"}
        if unknown:
            raise ConfigError(
                f"KneeFSM.reset options {sorted(unknown)}: expected 'impedance', 'subject'"
            )
        rng = self.np_random
        self.subject = (
            int(options["subject"]) if "subject" in options else int(rng.integers(0, 2**31 - 1))
        )
        sim_seed = int(rng.integers(0, 2**31 - 1))
        if "impedance" in options:
            imp = np.asarray(options["impedance"], dtype=np.float64)
            if imp.shape != (12,) or not np.isfinite(imp).all():
                raise ConfigError(
                    f"KneeFSM.reset impedance shape {imp.shape}: expected (12,) finite, SI"
                )
        else:
            imp = rng.uniform(SAFE_RANGE[:, 0], SAFE_RANGE[:, 1])
        self.impedance = imp.copy()
        self._u = np.zeros(12)
        self._sim = KneeFSMBatch(1, seed=sim_seed, config=self.config, first_subject=self.subject)
        res = self._sim.run(self.impedance, self.config.cycles_per_update)
        self._x, _ = self._observe(res)
        self._updates = 0
        return self._obs32(self._x), self._info(res)

    def step(
        self, action: NDArray[np.float32]
    ) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        if self._sim is None:
            raise ConfigError("KneeFSM.step called before reset(): call env.reset() first")
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(12), -1.0, 1.0)
        u = a * self.action_scale
        self._u = u
        reward = -cost_u(self._x, u)
        self.impedance = self.impedance + u
        res = self._sim.run(self.impedance, self.config.cycles_per_update)
        x, safe = self._observe(res)
        self._x = x
        self._updates += 1
        terminated = not safe
        truncated = (not terminated) and self._updates >= self.max_updates
        return self._obs32(x), float(reward), terminated, truncated, self._info(res)

    def _info(self, res: SimResult) -> dict[str, Any]:
        return {
            "impedance": self.impedance.copy(),
            "increment": self._u.copy(),
            "x": self._x.copy(),
            "errors": res.errors[0].copy(),
            "peak_torque_nm": float(res.peak_torque_nm.max()),
            "clipped": bool(res.clipped.any()),
            "subject": self.subject,
            "updates": self._updates,
            "phases": PHASES,
        }
