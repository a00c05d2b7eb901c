"""The knee-prosthesis tuning problem (papers/offline-policy-iteration-knee-prosthesis.txt) as data.

Every knee number the gates, the validation and the report use comes from :data:`KNEE_FSM`:

- state (8,): per phase [peak error (rad, shown in °), duration error (fraction of the cycle, shown
  in %)] (eq. 3), phase-major STF, STE, SWF, SWE;
- action (12,): per phase impedance increments [ΔK, ΔB, Δθe] (eq. 4), bounded per update by
  Table I (:func:`gaitdata.knee.all_action_bounds`), added to the impedance in force;
- settings (12,): the impedance I = [K, B, θe] per phase (eq. 1), inside the simulator's
  :data:`~gaitdata.knee.SAFE_RANGE` around :data:`~gaitdata.knee.NOMINAL_IMPEDANCE`; shown in the
  paper's practical units (N·m/°, N·m·s/°, °);
- success band ±2° peak, ±2 % duration (Sec. IV), entered by update 10 and kept;
- the knee angle within −5°…80° in every simulated cycle.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from gaitdata.knee import (
    ACTION_NAMES,
    NOMINAL_IMPEDANCE,
    PHASES,
    SAFE_RANGE,
    STATE_NAMES,
    all_action_bounds,
)
from gaitdata.problems.spec import Dim, ProblemSpec, SignalRange

__all__ = ["KNEE_FSM", "RECIPE_TUPLES", "knee_impedance_dims", "knee_state_dims"]

_DEG = 180.0 / math.pi
_PER_DEG = math.pi / 180.0

PAPER = "offline-policy-iteration-knee-prosthesis.txt"

_IMPEDANCE_UNITS = (
    ("N·m/rad", "N·m/°", _PER_DEG, "stiffness K"),
    ("N·m·s/rad", "N·m·s/°", _PER_DEG, "damping B"),
    ("rad", "°", _DEG, "equilibrium θe"),
)
PHASE_TITLES = {
    "STF": "stance flexion (STF)",
    "STE": "stance extension (STE)",
    "SWF": "swing flexion (SWF)",
    "SWE": "swing extension (SWE)",
}


def knee_state_dims() -> tuple[Dim, ...]:
    """The 8 per-phase error dims, phase-major (``STF.peak_error_rad``, ``STF.duration_error``…)."""
    out = []
    for p in PHASES:
        for s in STATE_NAMES:
            if s.endswith("_rad"):
                out.append(Dim(f"{p}.{s}", "rad", "°", _DEG, "peak error"))
            else:
                out.append(Dim(f"{p}.{s}", "1", "%", 100.0, "duration error"))
    return tuple(out)


def knee_impedance_dims(prefix: str = "") -> tuple[Dim, ...]:
    """The 12 impedance dims in :data:`~gaitdata.knee.ACTION_NAMES` order (SI, shown per degree)."""
    return tuple(
        Dim(prefix + name, *_IMPEDANCE_UNITS[j % 3]) for j, name in enumerate(ACTION_NAMES)
    )


KNEE_FSM = ProblemSpec(
    name="knee-fsm",
    description=(
        "4-phase FSM impedance control of a powered knee prosthesis: per-phase peak and duration "
        "errors -> impedance increments (12)"
    ),
    paper=PAPER,
    phases=PHASES,
    state=knee_state_dims(),
    action=knee_impedance_dims(),
    settings=knee_impedance_dims(),
    action_mode="increment",
    action_bounds=all_action_bounds(),
    safe_range=SAFE_RANGE,
    nominal=NOMINAL_IMPEDANCE,
    tolerance=np.tile([2.0 / _DEG, 0.02], len(PHASES)),
    converge_within=10,
    hold_updates=10,
    phase_titles=PHASE_TITLES,
    signal_ranges=(
        SignalRange(
            gate="knee_range_of_motion",
            what="knee angle",
            signal="knee_angle_rad",
            unit="rad",
            low=-5.0 / _DEG,
            high=80.0 / _DEG,
            low_signal="knee_min_rad",
            high_signal="knee_max_rad",
            display_unit="°",
            display_scale=_DEG,
        ),
    ),
)
"""The knee problem: see the module docstring."""

RECIPE_TUPLES: dict[str, Any] = {
    "knee": "observation.state.knee_angle",
    "contact": "observation.state.load_z",
    "fsm": "observation.fsm_phase",
    "threshold": 0.01,
    "action": "action",
    "average": 7,
    "normalize": True,
}
"""Tuple extraction for the knee recipe's features (datasets/knee-fsm-sim/mapping.toml).

``threshold`` 0.01 (1 % of the load range): the simulated load cell is clean, and a low contact
threshold puts the detected heel strike within a frame of the controller's own (where the impedance
changes); at the 10 % default it lags by 3–4 frames at 200 Hz, beyond the ±2-frame boundary
tolerance of the cycle table, so every update would count as a change inside a cycle and no window
would qualify for a tuple. ``normalize``: the learners fit normalised tuples; open-loop replay uses
``{**RECIPE_TUPLES, "normalize": False}`` (physical units)."""
