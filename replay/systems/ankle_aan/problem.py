"""The ankle-orthosis assist-as-needed problem (papers/rl-aan-gait-training-adhdp.txt) as data.

- state (3,): per stride S = [e_φ (fraction of the cycle, shown in %), e_p (rad, shown in °),
  e_rms (rad, shown in °)] (eq. 5);
- action = settings (1,): the force-field width d (rad, shown in °) of eq. 1, set absolutely
  each stride by the actor as d = ρ·sigmoid (eq. 13): bounded to [0, ρ], ρ = 20°;
- no success band (the paper's goal is the subject's learning, judged B vs P, not convergence of
  the state): no convergence gate;
- signal ranges per stride: the ankle angle within −30°…25° (range of motion) and the orthosis
  torque |τ| ≤ τ_max = 5 N·m (eq. 1).
"""

from __future__ import annotations

import math

import numpy as np

from gaitdata.ankle import ACTION_NAMES, ANKLE_RANGE_RAD, RHO_RAD, STATE_NAMES, TAU_MAX_NM
from gaitdata.problems.spec import Dim, ProblemSpec, SignalRange

__all__ = ["ANKLE_AAN"]

_DEG = 180.0 / math.pi
PAPER = "rl-aan-gait-training-adhdp.txt"

ANKLE_AAN = ProblemSpec(
    name="ankle-aan",
    description=(
        "assist-as-needed ankle orthosis in swing: per-stride [e_φ, e_p, e_rms] -> force-field "
        "width d of the impedance law (ADHDP actor-critic, three-tier control goal)"
    ),
    paper=PAPER,
    state=(
        Dim(STATE_NAMES[0], "1", "%", 100.0, "phase error e_φ"),
        Dim(STATE_NAMES[1], "rad", "°", _DEG, "peak error e_p"),
        Dim(STATE_NAMES[2], "rad", "°", _DEG, "RMS error e_rms"),
    ),
    action=(Dim(ACTION_NAMES[0], "rad", "°", _DEG, "force-field width d"),),
    action_mode="absolute",
    action_bounds=np.array([[0.0, RHO_RAD]]),
    safe_range=np.array([[0.0, RHO_RAD]]),
    nominal=np.array([math.radians(5.0)]),
    signal_ranges=(
        SignalRange(
            gate="ankle_range", what="ankle angle", signal="ankle_rad", unit="rad",
            low=ANKLE_RANGE_RAD[0], high=ANKLE_RANGE_RAD[1], low_signal="ankle_min_rad",
            high_signal="ankle_max_rad", display_unit="°", display_scale=_DEG,
        ),
        SignalRange(
            gate="orthosis_torque", what="orthosis torque |τ|", signal="torque_abs_max_nm",
            unit="N·m", high=TAU_MAX_NM,
        ),
    ),
)
