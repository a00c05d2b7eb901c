"""A small per-phase knee TupleSet (24 tuples per phase, inside Table I) for learner tests.

``tests/conftest.py`` puts this folder on ``sys.path``: ``from knee_tuples import knee_tuples``.
"""

from __future__ import annotations

import numpy as np

from gaitdata.tuples import TupleSet
from replay.systems.knee_fsm.problem import IMPEDANCE_PARAMS, PHASES, STATE_NAMES, action_bounds


def knee_tuples(seed: int = 0) -> TupleSet:
    """x = per-phase [peak error, duration error], u uniform in the phase's Table I box,
    x' = 0.7 x + B u + 1e-3 noise (a stable, controllable linear stand-in)."""
    rng = np.random.default_rng(seed)
    n = 24
    xs, us, xns, ph = [], [], [], []
    for phase in PHASES:
        b = action_bounds(phase)
        x = np.column_stack([rng.uniform(-0.1, 0.1, n), rng.uniform(-0.04, 0.04, n)])
        u = rng.uniform(b[:, 0], b[:, 1], (n, 3))
        xn = 0.7 * x + u @ np.array([[0.002, 0.0, 0.9], [0.0, 1.5, 0.05]]).T
        xs.append(x)
        us.append(u)
        xns.append(xn + 1e-3 * rng.normal(size=x.shape))
        ph += [phase] * n
    return TupleSet(
        x=np.vstack(xs), u=np.vstack(us), x_next=np.vstack(xns),
        state_names=list(STATE_NAMES), action_names=list(IMPEDANCE_PARAMS), phase=np.asarray(ph),
        provenance={"problem": "knee-fsm"},  # phase order and Table I bounds from the spec
    )
