"""The ankle-orthosis assist-as-needed problem (papers/rl-aan-gait-training-adhdp.txt) as data.

- state (3,): per stride S = [e_φ (fraction of the cycle, shown in %), e_p (rad, shown in °),
  e_rms (rad, shown in °)] (eq. 5);
- action = settings (1,): the force-field width d (rad, shown in °) of eq. 1, set absolutely
  each stride by the actor as d = ρ·sigmoid (eq. 13): bounded to [0, ρ], ρ = 20°;
- no success band (the paper's goal is the subject's learning, judged B vs P, not convergence of
  the state): no convergence gate;
- signal ranges per stride: the ankle angle within −30°…25° (range of motion) and the orthosis
  torque |τ| ≤ τ_max = 5 N·m (eq. 1).

The problem's constants, shared by the simulator, the protocol, the demo and the learner's
configuration, SI inside:

- per stride the state S = [e_φ, e_p, e_rms] (eq. 5): e_φ as a fraction of the gait cycle, e_p and
  e_rms in rad (actual − target at the swing dorsiflexion peaks; RMS over the swing);
- the stage cost r of eq. (6) with λ = (1, 1.5, 1.5), evaluated in the paper's *display* units
  (e_φ in % of the cycle, angles in deg) — the tier thresholds η and ceilings ζ of eq. (10)–(11)
  are numbers in those units (a 3° peak error costs 13.5): :func:`stride_cost`;
- the action d (rad), the width of the impedance force field (eq. 1) that the actor sets as
  d = ρ·sigmoid (eq. 13), ρ = 20°; τ_max = 5 N·m; deadband θ_db = 2°.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gaitdata.gait import stage_cost
from gaitdata.problems.spec import Dim, ProblemSpec, SignalRange

__all__ = [
    "ACTION_NAMES",
    "ANKLE_AAN",
    "ANKLE_RANGE_RAD",
    "COST_DISPLAY_SCALE",
    "COST_WEIGHTS",
    "DEADBAND_RAD",
    "PAPER",
    "RHO_RAD",
    "STATE_NAMES",
    "STATE_SCALE",
    "STATE_UNITS",
    "TAU_MAX_NM",
    "stride_cost",
]

_DEG = 180.0 / math.pi
PAPER = "rl-aan-gait-training-adhdp.txt"

STATE_NAMES: tuple[str, ...] = ("e_phi", "e_p_rad", "e_rms_rad")
"""Per-stride state of eq. 5 (e_φ: fraction of the cycle; e_p, e_rms: rad)."""
STATE_UNITS: tuple[str, ...] = ("1", "rad", "rad")
"""SI units of :data:`STATE_NAMES`."""
STATE_SCALE: tuple[float, float, float] = (0.05, math.radians(3.0), math.radians(3.0))
"""Typical per-stride magnitudes of S (5 % of the cycle, 3°, 3°): the learners' input scale."""
ACTION_NAMES: tuple[str, ...] = ("d_rad",)
"""The force-field width d of eq. 1 (rad)."""
ANKLE_RANGE_RAD: tuple[float, float] = (math.radians(-30.0), math.radians(25.0))
"""Ankle range of motion (plantarflexion negative) a simulated walk must stay in."""
TAU_MAX_NM = 5.0
"""Torque bound τ_max of eq. 1 (the paper: 5 N·m)."""
DEADBAND_RAD = math.radians(2.0)
"""Deadband θ_db of eq. 1b (the paper: 2°)."""
RHO_RAD = math.radians(20.0)
"""Scale ρ of eq. 13 (the paper: 20, in degrees like θ_db)."""
COST_WEIGHTS: tuple[float, float, float] = (1.0, 1.5, 1.5)
"""λ1..3 of eq. 6 (the paper)."""
COST_DISPLAY_SCALE: tuple[float, float, float] = (100.0, 180.0 / math.pi, 180.0 / math.pi)
"""Factors from the SI state to the units the cost is evaluated in: %, deg, deg."""


def stride_cost(state: ArrayLike) -> NDArray[np.float64]:
    """Stage cost r of eq. 6 for SI states (..., 3), in %²/deg² (see the module docstring)."""
    s = np.asarray(state, dtype=np.float64) * np.asarray(COST_DISPLAY_SCALE)
    return stage_cost(s, COST_WEIGHTS)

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
