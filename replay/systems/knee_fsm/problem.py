"""The knee-prosthesis tuning problem (papers/offline-policy-iteration-knee-prosthesis.txt) as data.

The knee's constants, in SI units (once ``gaitdata.knee``): the four FSM phases :data:`PHASES`
(Sec. II: stance flexion, stance extension, swing flexion, swing extension) and their logged codes
:data:`PHASE_STATE`; per phase the impedance I = [K, B, θe] (eq. 1, :data:`IMPEDANCE_PARAMS`; K in
N·m/rad, B in N·m·s/rad, θe in rad) with the torque law T = K(θ − θe) + Bω (eq. 2); per phase the
state x = [ΔP, ΔD] (eq. 3, :data:`STATE_NAMES`: peak error in rad, duration error as a fraction of
the gait cycle, the paper's ±2 % is 0.02); per phase the action u = ΔI (eq. 4), bounded per update
by Table I (:data:`TABLE_I_BOUNDS`, converted from degrees); the simulated device's nominal
impedance and safe range.

Every knee number the gates, the validation and the report use comes from :data:`KNEE_FSM`:

- state (8,): per phase [peak error (rad, shown in °), duration error (fraction of the cycle, shown
  in %)] (eq. 3), phase-major STF, STE, SWF, SWE;
- action (12,): per phase impedance increments [ΔK, ΔB, Δθe] (eq. 4), bounded per update by
  Table I (:func:`all_action_bounds`), added to the impedance in force;
- settings (12,): the impedance I = [K, B, θe] per phase (eq. 1), inside the simulator's
  :data:`SAFE_RANGE` around :data:`NOMINAL_IMPEDANCE`; shown in the
  paper's practical units (N·m/°, N·m·s/°, °);
- success band ±2° peak, ±2 % duration (Sec. IV), entered by update 10 and kept;
- the knee angle within −5°…80° in every simulated cycle.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.problems.spec import Dim, ProblemSpec, SignalRange

__all__ = [
    "ACTION_NAMES",
    "IMPEDANCE_PARAMS",
    "KNEE_FSM",
    "NOMINAL_IMPEDANCE",
    "PHASES",
    "PHASE_STATE",
    "PHASE_TITLES",
    "RECIPE_TUPLES",
    "REPORT_CAPTIONS",
    "SAFE_RANGE",
    "STATE_NAMES",
    "TABLE_I_BOUNDS",
    "action_bounds",
    "all_action_bounds",
    "impedance_from_deg",
    "impedance_to_deg",
    "knee_impedance_dims",
    "knee_state_dims",
]

PHASES: tuple[str, ...] = ("STF", "STE", "SWF", "SWE")
"""FSM phases in cycle order; a cycle starts at heel strike, in STF."""

PHASE_STATE: dict[str, int] = {p: i for i, p in enumerate(PHASES)}
"""Integer FSM state logged by devices and our simulator: STF=0, STE=1, SWF=2, SWE=3."""

IMPEDANCE_PARAMS: tuple[str, ...] = (
    "stiffness_nm_per_rad",
    "damping_nms_per_rad",
    "equilibrium_rad",
)
"""Per-phase impedance parameters, in the order of the action vector u = [ΔK, ΔB, Δθe]."""

STATE_NAMES: tuple[str, ...] = ("peak_error_rad", "duration_error")
"""Per-phase state x = [ΔP, ΔD] (eq. 3); ΔD is a fraction of the gait cycle."""

ACTION_NAMES: tuple[str, ...] = tuple(f"{p}.{q}" for p in PHASES for q in IMPEDANCE_PARAMS)
"""The 12 impedance parameters, phase-major: STF.stiffness_nm_per_rad, STF.damping_…, …"""

_RAD_PER_DEG = math.pi / 180.0

# Table I, "Bounds on the actions", as (low, high) per phase for
# [K (N·m/deg), B (N·m·s/deg), θe (deg)],
# converted to SI: a per-degree quantity is multiplied by 180/π, an angle by π/180.
_TABLE_I_DEG: dict[str, tuple[tuple[float, float], tuple[float, float], tuple[float, float]]] = {
    "STF": ((-0.1, 0.1), (-0.001, 0.001), (-1.0, 1.0)),
    "STE": ((-0.1, 0.1), (-0.001, 0.001), (-1.0, 1.0)),
    "SWF": ((-0.01, 0.01), (-0.001, 0.001), (-2.0, 2.0)),
    "SWE": ((-0.01, 0.01), (-0.001, 0.001), (-1.0, 1.0)),
}

TABLE_I_BOUNDS: dict[str, NDArray[np.float64]] = {
    phase: np.array(
        [
            [k[0] / _RAD_PER_DEG, k[1] / _RAD_PER_DEG],
            [b[0] / _RAD_PER_DEG, b[1] / _RAD_PER_DEG],
            [t[0] * _RAD_PER_DEG, t[1] * _RAD_PER_DEG],
        ],
        dtype=np.float64,
    )
    for phase, (k, b, t) in _TABLE_I_DEG.items()
}
"""Per-update action bounds, shape (3, 2) per phase: rows [ΔK, ΔB, Δθe], columns (low, high), SI."""


def all_action_bounds() -> NDArray[np.float64]:
    """Table I bounds of all 12 parameters, shape (12, 2) (low, high), SI, in
    :data:`ACTION_NAMES` order (a new array)."""
    return np.concatenate([TABLE_I_BOUNDS[p] for p in PHASES], axis=0)


def action_bounds(phase: str) -> NDArray[np.float64]:
    """Table I bounds of one phase as an array of shape (3, 2) in SI units (a copy)."""
    try:
        return TABLE_I_BOUNDS[phase].copy()
    except KeyError:
        raise KeyError(
            f"unknown FSM phase {phase!r}: expected one of {', '.join(PHASES)}"
        ) from None


# ---------------------------------------------------------------------------------------------
# The impedance the simulated device starts from and the range it may be tuned in (the knee-fsm
# simulator's; validation draws initial impedances inside it and gates on it).

# Impedance per phase in the paper's practical units [K (N·m/deg), B (N·m·s/deg), θe (deg)].
_NOMINAL_DEG = np.array(
    [
        [3.50, 0.060, 11.5],  # STF
        [3.50, 0.060, 10.0],  # STE
        [0.70, 0.004, 52.0],  # SWF
        [0.45, 0.035, 7.5],  # SWE
    ]
)
# The safe range (validation samples initial impedances inside it and gates on it), same units.
_SAFE_LOW_DEG = np.array(
    [
        [2.8, 0.040, 7.5],
        [2.8, 0.040, 6.0],
        [0.55, 0.002, 47.0],
        [0.38, 0.030, 3.5],
    ]
)
_SAFE_HIGH_DEG = np.array(
    [
        [4.2, 0.080, 15.5],
        [4.2, 0.080, 14.0],
        [0.85, 0.006, 57.0],
        [0.52, 0.040, 11.5],
    ]
)
# per-deg -> per-rad, deg -> rad
_UNIT_SCALE = np.array([1.0 / _RAD_PER_DEG, 1.0 / _RAD_PER_DEG, _RAD_PER_DEG])


def impedance_from_deg(imp_deg: NDArray[np.float64]) -> NDArray[np.float64]:
    """[K N·m/deg, B N·m·s/deg, θe deg] per phase, (..., 4, 3) or (..., 12) -> SI (..., 12)."""
    a = np.asarray(imp_deg, dtype=np.float64)
    shaped = a.reshape((*a.shape[:-2], 12)) if a.shape[-2:] == (4, 3) else a
    return np.asarray(shaped * np.tile(_UNIT_SCALE, 4), dtype=np.float64)


def impedance_to_deg(imp_si: NDArray[np.float64]) -> NDArray[np.float64]:
    """Inverse of :func:`impedance_from_deg`: SI (..., 12) -> practical units (..., 12)."""
    return np.asarray(np.asarray(imp_si, dtype=np.float64) / np.tile(_UNIT_SCALE, 4))


NOMINAL_IMPEDANCE: NDArray[np.float64] = impedance_from_deg(_NOMINAL_DEG)
"""Nominal impedance (12,), SI, in :data:`ACTION_NAMES` order."""

SAFE_RANGE: NDArray[np.float64] = np.stack(
    [impedance_from_deg(_SAFE_LOW_DEG), impedance_from_deg(_SAFE_HIGH_DEG)], axis=1
)
"""Safe impedance range (12, 2), SI, columns (low, high), in ACTION_NAMES order."""


_TO_DEG = 180.0 / math.pi
_PER_DEG = math.pi / 180.0

PAPER = "offline-policy-iteration-knee-prosthesis.txt"

_IMPEDANCE_UNITS = (
    ("N·m/rad", "N·m/°", _PER_DEG, "stiffness K"),
    ("N·m·s/rad", "N·m·s/°", _PER_DEG, "damping B"),
    ("rad", "°", _TO_DEG, "equilibrium θe"),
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
                out.append(Dim(f"{p}.{s}", "rad", "°", _TO_DEG, "peak error"))
            else:
                out.append(Dim(f"{p}.{s}", "1", "%", 100.0, "duration error"))
    return tuple(out)


def knee_impedance_dims(prefix: str = "") -> tuple[Dim, ...]:
    """The 12 impedance dims in :data:`ACTION_NAMES` order (SI, shown per degree)."""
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
    tolerance=np.tile([2.0 / _TO_DEG, 0.02], len(PHASES)),
    converge_within=10,
    hold_updates=10,
    phase_titles=PHASE_TITLES,
    signal_ranges=(
        SignalRange(
            gate="knee_range_of_motion",
            what="knee angle",
            signal="knee_angle_rad",
            unit="rad",
            low=-5.0 / _TO_DEG,
            high=80.0 / _TO_DEG,
            low_signal="knee_min_rad",
            high_signal="knee_max_rad",
            display_unit="°",
            display_scale=_TO_DEG,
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

REPORT_CAPTIONS: dict[str, str] = {
    "state": "The state over the updates, tolerance band shaded, deadline dotted (paper Fig. 4).",
    "settings": "The settings in force over the updates, safe range dashed (paper Fig. 5).",
    "knee": "Knee angle over the gait cycle before and after tuning, with the normative curve and "
    "the target points (paper Fig. 3).",
    "gate.action_bounds": " (Table I)",
    "action_bound": "Table I per-update bound",
}
"""The hook ``knee-fsm.report_captions`` (:mod:`replay.report`, :mod:`replay.gates`): plot captions
by plot role, the suffix of the ``action_bounds`` gate's description and the name of the per-update
bound the open-loop action errors are scaled by."""
