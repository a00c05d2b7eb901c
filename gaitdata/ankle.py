"""The ankle-orthosis assist-as-needed problem of papers/rl-aan-gait-training-adhdp.txt.

Shared constants of the data layer, the ADHDP learner and the ``ankle-aan`` simulator, SI inside:

- per stride the state S = [e_φ, e_p, e_rms] (eq. 5): e_φ as a fraction of the gait cycle, e_p and
  e_rms in rad (actual − target at the swing dorsiflexion peaks; RMS over the swing);
- the stage cost r of eq. (6) with λ = (1, 1.5, 1.5), evaluated in the paper's *display* units
  (e_φ in % of the cycle, angles in deg) — the tier thresholds η and ceilings ζ of eq. (10)–(11)
  are numbers in those units (a 3° peak error costs 13.5);
- the action d (rad), the width of the impedance force field (eq. 1) that the actor sets as
  d = ρ·sigmoid (eq. 13), ρ = 20°; τ_max = 5 N·m; deadband θ_db = 2°.
"""

from __future__ import annotations

import csv
import math
from importlib import resources

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gaitdata.gait.targets import stage_cost

__all__ = [
    "ACTION_NAMES",
    "ANKLE_RANGE_RAD",
    "COST_DISPLAY_SCALE",
    "COST_WEIGHTS",
    "DEADBAND_RAD",
    "RHO_RAD",
    "STATE_NAMES",
    "STATE_SCALE",
    "STATE_UNITS",
    "TAU_MAX_NM",
    "impedance_torque",
    "normative_ankle_curve",
    "stride_cost",
]

STATE_NAMES: tuple[str, ...] = ("e_phi", "e_p_rad", "e_rms_rad")
"""Per-stride state of eq. 5 (e_φ: fraction of the cycle; e_p, e_rms: rad)."""
STATE_UNITS: tuple[str, ...] = ("1", "rad", "rad")
"""SI units of :data:`STATE_NAMES`."""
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


def impedance_torque(
    dtheta_rad: ArrayLike,
    d_rad: ArrayLike,
    tau_max_nm: float = TAU_MAX_NM,
    deadband_rad: float = DEADBAND_RAD,
) -> NDArray[np.float64]:
    """Orthosis torque of eq. 1 (N·m), towards the reference: Δθ = θ_sr − θ_sm (rad), d > 0 (rad).

    τ = sign(Δθ̃)·τ_max·[1 − exp(−(Δθ̃/d)²)], Δθ̃ = sign(Δθ)(|Δθ| − θ_db) outside the deadband and 0
    inside (eq. 1b). Eq. 1a gives the magnitude; the sign makes the field pull towards the
    reference. |τ| < τ_max always.
    """
    dth = np.asarray(dtheta_rad, dtype=np.float64)
    d = np.asarray(d_rad, dtype=np.float64)
    excess = np.maximum(np.abs(dth) - deadband_rad, 0.0)
    return np.asarray(np.sign(dth) * tau_max_nm * (1.0 - np.exp(-((excess / d) ** 2))))


def normative_ankle_curve(
    cadence: str = "natural",
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Winter's normative ankle angle over the stride (embedded table, 2 % steps).

    Returns ``(t_frac, ankle_rad_mean, ankle_rad_sd)``, each (51,): time as a fraction of the cycle
    from heel strike, ankle angle in rad (dorsiflexion positive).
    """
    text = resources.files("gaitdata").joinpath("data/winter_joint_angles.csv").read_text()
    lines = [ln for ln in text.splitlines() if ln and not ln.startswith("#")]
    rows = [
        (float(r["percent_stride"]), float(r["ankle_deg_mean"]), float(r["ankle_deg_sd"]))
        for r in csv.DictReader(lines)
        if r["cadence"] == cadence
    ]
    if not rows:
        raise KeyError(f"unknown cadence {cadence!r}: expected slow, natural or fast")
    arr = np.asarray(rows, dtype=np.float64)
    return arr[:, 0] / 100.0, np.deg2rad(arr[:, 1]), np.deg2rad(arr[:, 2])

STATE_SCALE: tuple[float, float, float] = (0.05, math.radians(3.0), math.radians(3.0))
"""Typical per-stride magnitudes of S (5 % of the cycle, 3°, 3°): the learners' input scale."""
