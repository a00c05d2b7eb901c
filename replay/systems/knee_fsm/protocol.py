"""The exploratory behaviour policy that drives simulated data-collection sessions.

The paper's offline tuples came from sessions in which an online learner (dHDP) was still learning:
impedance updates that partly corrected the errors and partly explored. :class:`BehaviourPolicy`
plays that role: per phase a weak, imperfect proportional correction of the peak error through the
equilibrium angle, plus uniform exploration over the Table I step bounds, clipped to those bounds,
and a pull back towards :data:`.physics.NOMINAL_IMPEDANCE` whenever a parameter leaves
:data:`.physics.SAFE_RANGE`, so a session stays safe while covering the action box.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from replay.systems.knee_fsm.physics import NOMINAL_IMPEDANCE, SAFE_RANGE, KneeFSMBatch, SimConfig
from replay.systems.knee_fsm.problem import all_action_bounds

__all__ = ["BehaviourPolicy", "collect_tuples", "explore_sessions", "step_bounds"]


def step_bounds() -> NDArray[np.float64]:
    """Table I per-update bounds as (12, 2) SI, phase-major (:data:`.problem.ACTION_NAMES`)."""
    return all_action_bounds()


class BehaviourPolicy:
    """Exploratory impedance updates u (12,) SI for an observation x (8,) (eq. 3 per phase).

    ``explore`` in [0, 1]: the exploration amplitude as a fraction of each Table I bound.
    ``gain``: the proportional correction Δθe = −gain · ΔP (rad/rad), deliberately weak.
    Deterministic for a given ``seed``.
    """

    def __init__(self, *, seed: int = 0, explore: float = 1.0, gain: float = 0.3) -> None:
        if not 0.0 <= explore <= 1.0:
            raise ConfigError(f"BehaviourPolicy explore={explore}: expected a fraction in [0, 1]")
        if not 0.0 <= gain <= 2.0:
            raise ConfigError(f"BehaviourPolicy gain={gain}: expected 0 <= gain <= 2")
        self.explore = float(explore)
        self.gain = float(gain)
        self.bounds = step_bounds()
        self._rng = np.random.default_rng(seed)

    def act(self, x: NDArray[np.float64], impedance: NDArray[np.float64]) -> NDArray[np.float64]:
        """The next update u (12,) SI given the state x (8,) and the current impedance (12,)."""
        x = np.nan_to_num(np.asarray(x, dtype=np.float64), nan=0.0)
        imp = np.asarray(impedance, dtype=np.float64)
        lo, hi = self.bounds[:, 0], self.bounds[:, 1]
        u = self._rng.uniform(lo, hi) * self.explore
        u[2::3] += -self.gain * x[0::2]  # θe correction of the peak error, per phase
        # back towards nominal when outside the safe range
        outside = (imp < SAFE_RANGE[:, 0]) | (imp > SAFE_RANGE[:, 1])
        u = np.where(outside, np.sign(NOMINAL_IMPEDANCE - imp) * hi, u)
        return np.asarray(np.clip(u, lo, hi))


def collect_tuples(
    *,
    subject: int = 0,
    sessions: int = 2,
    updates: int = 35,
    cycles_per_update: int = 7,
    seed: int = 0,
    config: SimConfig | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Tuples (x, u, x') straight from the simulator, without a bag (the paper's offline data).

    ``sessions`` sessions of one subject in one batch, each from an initial impedance drawn inside
    SAFE_RANGE, with :class:`BehaviourPolicy` updates; x and x' are the mean errors (eq. 3) of the
    ``cycles_per_update`` cycles before and after the update u. Returns x (N, 8), u (N, 12),
    x' (N, 8) with N = sessions · updates, phase-major (the per-phase tuples are columns
    ``2p:2p+2`` of x and ``3p:3p+3`` of u).
    """
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(subject, 7)))
    imp = rng.uniform(SAFE_RANGE[:, 0], SAFE_RANGE[:, 1], size=(sessions, 12))
    sim = KneeFSMBatch(sessions, seed=seed, config=config, subjects=[subject] * sessions)
    policies = [BehaviourPolicy(seed=int(rng.integers(0, 2**31 - 1))) for _ in range(sessions)]
    x, u, xn, _ = explore_sessions(sim, imp, policies, updates, cycles_per_update)
    return x, u, xn


def explore_sessions(
    sim: KneeFSMBatch,
    impedance: NDArray[np.float64],
    policies: Sequence[BehaviourPolicy],
    updates: int,
    cycles_per_update: int,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Run ``updates`` exploratory updates on every walker of ``sim`` at once.

    ``impedance`` (n, 12) SI is each walker's initial setting, ``policies[i]`` drives walker i.
    Returns x (N, 8), u (N, 12), x' (N, 8) and the impedance in force when u was chosen (N, 12),
    N = n · updates, walker-major (walker i's tuples are rows ``i·updates … (i+1)·updates − 1``).
    """
    n = len(policies)
    imp = np.array(impedance, dtype=np.float64)
    x = sim.run(imp, cycles_per_update).errors.mean(axis=1)
    xs, us, xns, ss = [], [], [], []
    for _ in range(updates):
        u = np.stack([policies[i].act(x[i], imp[i]) for i in range(n)])
        ss.append(imp.copy())
        imp = imp + u
        xn = sim.run(imp, cycles_per_update).errors.mean(axis=1)
        xs.append(x)
        us.append(u)
        xns.append(xn)
        x = xn

    def cat(a: list[NDArray[np.float64]]) -> NDArray[np.float64]:
        return np.asarray(np.stack(a, axis=1).reshape(n * updates, -1))

    return cat(xs), cat(us), cat(xns), cat(ss)
