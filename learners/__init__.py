"""Offline learners for gait policies: one estimator per module, one contract (learners.base).

>>> import learners
>>> pol = learners.QuadraticPolicyIteration(gamma=0.8).fit(tuples)       # doctest: +SKIP
>>> pol.save("policies/knee-pi"); pol = learners.load("policies/knee-pi")  # doctest: +SKIP

Importing this package imports numpy only; cvxpy, matplotlib (and torch for later learners) are
imported by the code that needs them.
"""

from __future__ import annotations

from learners.base import REGISTRY, Learner, cli_learner, load
from learners.bc import BehaviourCloning, FrameData
from learners.phased import PhasedPolicy
from learners.qp import BoxQP
from learners.qpi import QuadraticPolicyIteration

__all__ = [
    "REGISTRY",
    "BehaviourCloning",
    "BoxQP",
    "FrameData",
    "Learner",
    "PhasedPolicy",
    "QuadraticPolicyIteration",
    "cli_learner",
    "load",
]
