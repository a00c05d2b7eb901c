"""Batched roll-outs of the walker and the paper's metrics (Sec. IV, Fig. 5).

:func:`rollout` runs E walkers in lock step; at each 10 ms control step the ankle policy is called
once on the stacked observations of the walkers still standing (``policy(obs (E', d)) -> (E',)``
ankle torques, N·m; ``None``: the expert). Each walker stops at its first fall or at ``max_steps``.

Metrics (:func:`cycle_profiles`, :func:`compare`): the right-ankle angle and torque are low-pass
filtered (2nd-order Butterworth, 6 Hz, zero phase), cut into right gait cycles at right heel
strike (the expert's FSM entering right stance), the first ``skip_cycles`` dropped, the next
``n_cycles`` (ten, as in the paper) time-normalised to 101 samples and averaged; the mean absolute
error between a controller's mean cycle and the expert's mean cycle is the angle / torque MAE.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from replay.systems.transtibial.model import observation_indices
from replay.systems.transtibial.physics import Walker, WalkerConfig

__all__ = [
    "AnklePolicy",
    "CycleProfile",
    "Episode",
    "compare",
    "cycle_profiles",
    "heel_strikes",
    "rollout",
]

AnklePolicy = Callable[[NDArray[np.float64]], NDArray[np.float64]]
"""``obs (E, d) -> right-ankle torque (E,)`` N·m."""


@dataclass(frozen=True)
class Episode:
    """One roll-out, per 10 ms control step (T steps).

    ``obs`` (T, 17) full observation before the step; ``applied_nm`` (T,) the torque applied;
    ``expert_nm`` (T,) what the expert would have applied in that state (the demonstration label);
    ``fsm`` (T,) the expert FSM state after the step; ``steps_before_fall`` T when it fell, else
    ``max_steps``.
    """

    seed: int
    condition: str
    obs: NDArray[np.float64]
    applied_nm: NDArray[np.float64]
    expert_nm: NDArray[np.float64]
    fsm: NDArray[np.int64]
    fell: bool
    steps_before_fall: int
    distance_m: float

    @property
    def ankle_angle_rad(self) -> NDArray[np.float64]:
        """Right-ankle angle (T,), rad (dorsiflexion positive)."""
        return self.obs[:, 4]


def rollout(
    policy: AnklePolicy | None,
    *,
    condition: str,
    seeds: Sequence[int],
    max_steps: int,
    observation_set: str = "full",
    config: WalkerConfig | None = None,
) -> list[Episode]:
    """Run one walker per seed until it falls or reaches ``max_steps`` (see module docstring)."""
    idx = np.asarray(observation_indices(observation_set))
    base = config or WalkerConfig(condition=condition)
    cfg = dataclasses.replace(base, condition=condition)
    walkers = [Walker(cfg) for _ in seeds]
    n = len(walkers)
    obs = np.zeros((n, max_steps, 17))
    applied = np.zeros((n, max_steps))
    expert = np.zeros((n, max_steps))
    fsm = np.zeros((n, max_steps), dtype=np.int64)
    length = np.full(n, max_steps)
    fell = np.zeros(n, dtype=bool)
    current = np.stack([w.reset(np.random.default_rng(s)) for w, s in zip(walkers, seeds,
                                                                          strict=True)])
    alive = list(range(n))
    for t in range(max_steps):
        if not alive:
            break
        torques: NDArray[np.float64] | None = None
        if policy is not None:
            torques = np.asarray(policy(current[alive][:, idx]), dtype=np.float64).reshape(-1)
        still = []
        for k, e in enumerate(alive):
            obs[e, t] = current[e]
            info = walkers[e].step(None if torques is None else float(torques[k]))
            applied[e, t], expert[e, t] = info.applied_ankle_nm, info.expert_ankle_nm
            fsm[e, t] = info.fsm_state
            if info.fallen:
                fell[e], length[e] = True, t + 1
            else:
                current[e] = walkers[e].observation()
                still.append(e)
        alive = still
    return [
        Episode(seed=int(s), condition=condition, obs=obs[e, : length[e]].copy(),
                applied_nm=applied[e, : length[e]].copy(), expert_nm=expert[e, : length[e]].copy(),
                fsm=fsm[e, : length[e]].copy(), fell=bool(fell[e]),
                steps_before_fall=int(length[e]),
                distance_m=float(walkers[e].data.qpos[0]))
        for e, s in enumerate(seeds)
    ]


def heel_strikes(fsm: NDArray[np.int64]) -> NDArray[np.int64]:
    """Step indices where the FSM enters right stance (state 0 from state 3): right heel strikes."""
    f = np.asarray(fsm)
    return np.flatnonzero((f[1:] == 0) & (f[:-1] == 3)) + 1


def _lowpass(x: NDArray[np.float64], fs_hz: float, cutoff_hz: float = 6.0) -> NDArray[np.float64]:
    from scipy.signal import butter, filtfilt

    if len(x) < 16:
        return np.asarray(x, dtype=np.float64)
    b, a = butter(2, cutoff_hz / (0.5 * fs_hz))
    return np.asarray(filtfilt(b, a, x), dtype=np.float64)


@dataclass(frozen=True)
class CycleProfile:
    """Mean time-normalised right gait cycle: ``angle_rad``/``torque_nm`` (101,), ``n_cycles``."""

    angle_rad: NDArray[np.float64]
    torque_nm: NDArray[np.float64]
    n_cycles: int
    cycles_angle_rad: NDArray[np.float64]
    """Every cycle used, (n_cycles, 101)."""


def cycle_profiles(ep: Episode, *, control_dt_s: float = 0.01, skip_cycles: int = 2,
                   n_cycles: int = 10, samples: int = 101) -> CycleProfile | None:
    """The episode's mean cycle (module docstring); ``None`` when it completed no cycle."""
    hs = heel_strikes(ep.fsm)[skip_cycles:]
    if len(hs) < 2:
        return None
    fs = 1.0 / control_dt_s
    angle = _lowpass(ep.ankle_angle_rad, fs)
    torque = _lowpass(ep.applied_nm, fs)
    grid = np.linspace(0.0, 1.0, samples)
    a_cyc: list[NDArray[np.float64]] = []
    t_cyc: list[NDArray[np.float64]] = []
    for lo, hi in itertools.pairwise(hs):
        if len(a_cyc) == n_cycles:
            break
        u = np.linspace(0.0, 1.0, hi - lo + 1)
        a_cyc.append(np.interp(grid, u, angle[lo : hi + 1]))
        t_cyc.append(np.interp(grid, u, torque[lo : hi + 1]))
    a, t = np.asarray(a_cyc), np.asarray(t_cyc)
    return CycleProfile(angle_rad=a.mean(axis=0), torque_nm=t.mean(axis=0),
                        n_cycles=len(a_cyc), cycles_angle_rad=a)


def compare(controller: Sequence[Episode], reference: Sequence[Episode]) -> dict[str, float | None]:
    """Angle MAE (deg), torque MAE (N·m) of the mean cycles, and mean steps before a fall.

    The profiles of all episodes are averaged (episode means weighted equally); an MAE is
    ``None`` when the controller completed no full cycle after the warm-up.
    """
    mine = [p for p in (cycle_profiles(e) for e in controller) if p is not None]
    ref = [p for p in (cycle_profiles(e) for e in reference) if p is not None]
    steps = float(np.mean([e.steps_before_fall for e in controller]))
    if not mine or not ref:
        return {"angle_mae_deg": None, "torque_mae_nm": None, "steps_before_fall": steps}
    ma = np.mean([p.angle_rad for p in mine], axis=0)
    mt = np.mean([p.torque_nm for p in mine], axis=0)
    ra = np.mean([p.angle_rad for p in ref], axis=0)
    rt = np.mean([p.torque_nm for p in ref], axis=0)
    return {
        "angle_mae_deg": float(np.degrees(np.mean(np.abs(ma - ra)))),
        "torque_mae_nm": float(np.mean(np.abs(mt - rt))),
        "steps_before_fall": steps,
    }
