"""Offline learners for gait policies: one estimator per module, one contract (learners.base).

>>> import learners
>>> pol = learners.QuadraticPolicyIteration(gamma=0.8).fit(tuples)       # doctest: +SKIP
>>> pol.save("policies/knee-pi"); pol = learners.load("policies/knee-pi")  # doctest: +SKIP

The learners and ask/tell optimisers are entries of the registry (:mod:`gaitdata.registry`, kinds
``learners`` and ``optimizers``; the built-ins declared in the project's pyproject.toml);
:func:`check_learner` runs the learner contract on any of them. Importing this package imports
nothing above the standard library: every name below is imported on first use (PEP 562), and
numpy, cvxpy, matplotlib and torch by the code that needs them.
"""

from __future__ import annotations

import importlib
import importlib.util
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from learners.adhdp import ADHDP
    from learners.base import (
        DATA_KINDS,
        REGISTRY,
        Learner,
        cli_learner,
        cli_learners,
        learner_classes,
        load,
        register,
    )
    from learners.baselines import GreedySearch, RandomSearch
    from learners.bc import BehaviourCloning
    from learners.bo import BayesianOptimizer
    from learners.check import check_learner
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
    "check_learner",
    "cli_learner",
    "cli_learners",
    "from_config",
    "learner_classes",
    "load",
    "load_optimizer",
    "register",
]

_LAZY: dict[str, str] = {
    "ADHDP": "learners.adhdp",
    "DATA_KINDS": "learners.base",
    "REGISTRY": "learners.base",
    "Learner": "learners.base",
    "cli_learner": "learners.base",
    "cli_learners": "learners.base",
    "learner_classes": "learners.base",
    "load": "learners.base",
    "register": "learners.base",
    "GreedySearch": "learners.baselines",
    "RandomSearch": "learners.baselines",
    "BehaviourCloning": "learners.bc",
    "BayesianOptimizer": "learners.bo",
    "check_learner": "learners.check",
    "GMR": "learners.gmr",
    "GaussianProcess": "learners.gp",
    "Mixture": "learners.mixture",
    "OPTIMIZERS": "learners.optimize",
    "AskTellOptimizer": "learners.optimize",
    "load_optimizer": "learners.optimize",
    "PhasedPolicy": "learners.phased",
    "from_config": "learners.phased",
    "BoxQP": "learners.qp",
    "QuadraticPolicyIteration": "learners.qpi",
    "TierLaw": "learners.tiers",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    if not name.startswith("_") and importlib.util.find_spec(f"learners.{name}") is not None:
        return importlib.import_module(f"learners.{name}")  # a submodule: learners.bo, ...
    raise AttributeError(f"module 'learners' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
