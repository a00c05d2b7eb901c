"""Problem specs: one declarative, typed description per tuning problem.

:class:`ProblemSpec` names the state a policy sees, the action it returns, the settings in force,
their SI and display units, per-update bounds, safe ranges, the success band and the signal ranges
that must hold. Gates, validation, reports and plots are drawn from it. One instance per system:
:data:`KNEE_FSM` (papers/offline-policy-iteration-knee-prosthesis.txt), :data:`HIP_LIFT`
(papers/therapist-taught-gmm-gmr-foot-drop.txt), :data:`TRANSTIBIAL`
(papers/il-vs-rl-transtibial-prosthesis-mujoco.txt), :data:`FORCE_FIELD`
(papers/bayesian-optimization-aan-upper-limb.txt) and :data:`ANKLE_AAN`
(papers/rl-aan-gait-training-adhdp.txt), each next to its constants.
"""

from __future__ import annotations

from gaitdata.problems.ankle_aan import ANKLE_AAN
from gaitdata.problems.force_field import FORCE_FIELD
from gaitdata.problems.hip_lift import HIP_LIFT
from gaitdata.problems.knee import KNEE_FSM
from gaitdata.problems.spec import Dim, ProblemSpec, SignalRange, dims
from gaitdata.problems.transtibial import TRANSTIBIAL

__all__ = [
    "ANKLE_AAN",
    "FORCE_FIELD",
    "HIP_LIFT",
    "KNEE_FSM",
    "TRANSTIBIAL",
    "Dim",
    "ProblemSpec",
    "SignalRange",
    "dims",
]
