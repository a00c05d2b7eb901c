"""Offline learners for gait policies: one estimator per module, one contract (learners.base).

>>> import learners
>>> pol = learners.QuadraticPolicyIteration(gamma=0.8).fit(tuples)       # doctest: +SKIP
>>> pol.save("policies/knee-pi"); pol = learners.load("policies/knee-pi")  # doctest: +SKIP

Importing this package imports numpy only; cvxpy, matplotlib (and torch for later learners) are
imported by the code that needs them.
"""

from __future__ import annotations

from learners.adhdp import ADHDP
from learners.base import (
    DATA_KINDS,
    REGISTRY,
    Learner,
    cli_learner,
    cli_learners,
    load,
    register,
)
from learners.baselines import GreedySearch, RandomSearch
from learners.bc import BehaviourCloning
from learners.bo import BayesianOptimizer
from learners.gmr import GMR
from learners.gp import GaussianProcess
from learners.mixture import Mixture
from learners.optimize import OPTIMIZERS, AskTellOptimizer, load_optimizer
from learners.phased import PhasedPolicy, from_config
from learners.qp import BoxQP
from learners.qpi import QuadraticPolicyIteration
from learners.tiers import TierLaw

__all__ = [
    "ADHDP",
    "DATA_KINDS",
    "GMR",
    "OPTIMIZERS",
    "REGISTRY",
    "AskTellOptimizer",
    "BayesianOptimizer",
    "BehaviourCloning",
    "BoxQP",
    "GaussianProcess",
    "GreedySearch",
    "Learner",
    "Mixture",
    "PhasedPolicy",
    "QuadraticPolicyIteration",
    "RandomSearch",
    "TierLaw",
    "cli_learner",
    "cli_learners",
    "from_config",
    "load",
    "load_optimizer",
    "register",
]
