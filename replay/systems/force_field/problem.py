"""The force-field assist-as-needed problem (papers/bayesian-optimization-aan-upper-limb.txt).

A planar end-effector robot guides the hand along two semicircles of radius r = 0.1 m through the
guide points P1…P5 (sec. 2.2, 2.4) inside a radial force field of stiffness λ (eq. 1). After each
training trial the outcome is J = EG − β·TE (eq. 10). The tuning problem, one update per trial:

- state (3,): the last trial's EG (J), TE (m, shown in mm), J;
- action (1,): the stiffness λ of the next trial, absolute, inside [0.1, 1.0] (eq. 9: below 0.1
  the field is unstable, above 1.0 too weak to feel) — action bounds and safe range alike;
- no convergence band: the protocol is a fixed 21 trials (6 initial + 15 optimised).
"""

from __future__ import annotations

import numpy as np

from gaitdata.problems.spec import Dim, ProblemSpec

__all__ = ["FORCE_FIELD", "GUIDE_POINTS_M", "LAMBDA_RANGE", "RADIUS_M"]

PAPER = "bayesian-optimization-aan-upper-limb.txt"

RADIUS_M = 0.1
"""Radius r of the two semicircles (sec. 2.2)."""
GUIDE_POINTS_M = np.array([[0.1, 0.2], [0.2, 0.3], [0.3, 0.2], [0.4, 0.1], [0.5, 0.2]])
"""P1…P5 of the reference trajectory (sec. 2.4), (5, 2) m."""
GUIDE_POINTS_M.setflags(write=False)
LAMBDA_RANGE = (0.1, 1.0)
"""The stiffness hyper-parameter's range (eq. 9)."""

FORCE_FIELD = ProblemSpec(
    name="force-field",
    description=(
        "assist-as-needed upper-limb training: the force field's stiffness λ per trial -> "
        "J = EG − β·TE (engagement minus weighted trajectory error)"
    ),
    paper=PAPER,
    state=(
        Dim("eg_j", "J", label="engagement EG"),
        Dim("te_m", "m", "mm", 1000.0, "trajectory error TE"),
        Dim("j", "J", label="J = EG − β·TE"),
    ),
    action=(Dim("stiffness_lambda", "1", label="stiffness λ"),),
    action_mode="absolute",
    action_bounds=np.array([LAMBDA_RANGE]),
    safe_range=np.array([LAMBDA_RANGE]),
    nominal=np.array([0.55]),
    converge_within=21,
    hold_updates=0,
)
"""The force-field problem: see the module docstring."""
