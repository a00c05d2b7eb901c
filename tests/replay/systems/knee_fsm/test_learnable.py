"""The simulated tuning problem is solvable as the paper's was (offline quadratic policy iteration).

Two exploratory sessions (70 updates × 7 cycles each: the paper's N = 140 tuples per phase) ->
one QuadraticPolicyIteration per phase (γ = 0.8, Rx = diag(10, 1), Table I bounds) -> closed
loop from three initial impedance sets the training never used: every phase's peak error enters
±2° within 10 updates (4 cycles each) and stays there; the durations stay within ±2 % (the
swing-extension duration within ±3 %, see the test).
"""

from __future__ import annotations

import math

import numpy as np

from learners import QuadraticPolicyIteration
from replay.systems.knee_fsm.physics import SAFE_RANGE, KneeFSMBatch
from replay.systems.knee_fsm.problem import PHASES, action_bounds
from replay.systems.knee_fsm.protocol import collect_tuples

DEG = math.pi / 180.0


def test_offline_policy_iteration_tunes_the_simulated_knee() -> None:
    x, u, xn = collect_tuples(subject=0, sessions=2, updates=70, cycles_per_update=7, seed=0)
    assert x.shape == (140, 8) and u.shape == (140, 12)
    policies = [
        QuadraticPolicyIteration(gamma=0.8, Rx=(10.0, 1.0), action_bounds=action_bounds(p)).fit(
            (x[:, 2 * k : 2 * k + 2], u[:, 3 * k : 3 * k + 3], xn[:, 2 * k : 2 * k + 2])
        )
        for k, p in enumerate(PHASES)
    ]
    starts = np.random.default_rng(99).uniform(SAFE_RANGE[:, 0], SAFE_RANGE[:, 1], size=(3, 12))
    sim = KneeFSMBatch(3, seed=1000, subjects=[0, 0, 0])
    imp = starts.copy()
    obs = [sim.run(imp, 4).errors.mean(axis=1)]
    bounds = np.concatenate([action_bounds(p) for p in PHASES])
    for _ in range(15):
        xk = obs[-1]
        step = np.hstack([policies[k].predict(xk[:, 2 * k : 2 * k + 2]) for k in range(4)])
        assert np.all(step >= bounds[:, 0] - 1e-12) and np.all(step <= bounds[:, 1] + 1e-12)
        imp = imp + step
        obs.append(sim.run(imp, 4).errors.mean(axis=1))
    h = np.stack(obs, axis=1)  # (3 starts, 16, 8)
    after = h[:, 10:]
    # every phase's peak error inside ±2° from update 10 on, from all three starts
    assert np.all(np.abs(after[..., 0::2]) <= 2 * DEG), np.round(after[..., 0::2] / DEG, 2)
    # stance and swing-flexion durations inside ±2 %; the swing-extension duration (weighted 1/10
    # of its peak in Rx, as in the paper) may drift to ~2.5 % while the peak is corrected
    assert np.all(np.abs(after[..., 1:6:2]) <= 0.02), np.round(after[..., 1::2] * 100, 2)
    assert np.all(np.abs(after[..., 7]) <= 0.03), np.round(after[..., 7] * 100, 2)
    # the policy did the work: peaks are closer to target than at the start
    assert np.abs(h[:, -1, 0::2]).mean() < np.abs(h[:, 0, 0::2]).mean()
