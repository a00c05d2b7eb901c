"""The knee-prosthesis tuning problem of papers/offline-policy-iteration-knee-prosthesis.txt.

Shared constants of the data layer, the learners and the replay simulator, in SI units:

- four FSM phases (Sec. II): stance flexion, stance extension, swing flexion, swing extension;
- per phase the impedance I = [K, B, θe] (eq. 1) with the torque law T = K(θ − θe) + Bω (eq. 2);
  K in N·m/rad, B in N·m·s/rad, θe in rad;
- per phase the state x = [ΔP, ΔD] (eq. 3): peak error in rad, duration error as a fraction of the
  gait cycle (the paper's ±2 % is 0.02);
- per phase the action u = ΔI (eq. 4), bounded per update by Table I (converted from degrees).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "ACTION_NAMES",
    "IMPEDANCE_PARAMS",
    "NOMINAL_IMPEDANCE",
    "NORMATIVE_TOE_OFF_FRAC",
    "PHASES",
    "PHASE_STATE",
    "SAFE_RANGE",
    "STATE_NAMES",
    "TABLE_I_BOUNDS",
    "action_bounds",
    "all_action_bounds",
    "control_points",
    "impedance_from_deg",
    "impedance_to_deg",
    "normative_knee_curve",
    "target_points",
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

_DEG = math.pi / 180.0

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
            [k[0] / _DEG, k[1] / _DEG],
            [b[0] / _DEG, b[1] / _DEG],
            [t[0] * _DEG, t[1] * _DEG],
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
# Normative target points (paper Fig. 1c: "target points were set to resemble the corresponding
# points in normative knee kinematics measured in able-bodied individuals").


def normative_knee_curve(
    cadence: str = "natural",
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Winter's normative knee flexion over the stride (embedded table, 2 % steps).

    Returns ``(t_frac, knee_rad_mean, knee_rad_sd)``, each of shape (51,): time as a fraction of the
    cycle from heel strike (0…1), knee flexion in rad (flexion positive).
    """
    import csv
    from importlib import resources

    rows = []
    text = resources.files("gaitdata").joinpath("data/winter_joint_angles.csv").read_text()
    lines = [ln for ln in text.splitlines() if ln and not ln.startswith("#")]
    for rec in csv.DictReader(lines):
        if rec["cadence"] == cadence:
            rows.append(
                (
                    float(rec["percent_stride"]),
                    float(rec["knee_deg_mean"]),
                    float(rec["knee_deg_sd"]),
                )
            )
    if not rows:
        raise KeyError(f"unknown cadence {cadence!r}: expected slow, natural or fast")
    arr = np.asarray(rows, dtype=np.float64)
    return arr[:, 0] / 100.0, np.deg2rad(arr[:, 1]), np.deg2rad(arr[:, 2])


NORMATIVE_TOE_OFF_FRAC = 0.60
"""Toe off at 60 % of the stride in able-bodied walking (Winter), the stance/swing boundary."""


def control_points(
    t_frac: NDArray[np.float64],
    knee_rad: NDArray[np.float64],
    toe_off_frac: float,
    phase: NDArray[np.int64] | None = None,
) -> NDArray[np.float64]:
    """The four control points of one gait cycle (paper Fig. 1c), shape (4, 2).

    Rows in :data:`PHASES` order; columns ``(knee angle in rad, time as a fraction of the cycle)``.
    With ``phase`` (n,) — the FSM state of each sample, :data:`PHASE_STATE` codes — each control
    point is the extreme inside its phase: maximum for STF and SWF, minimum for STE and SWE. Without
    it (a normative curve, a log without FSM state) the phases are found from the curve:

    - STF: maximum knee flexion in the first half of stance (``t < toe_off_frac / 2``);
    - STE: minimum knee angle between that peak and toe off;
    - SWF: maximum knee flexion in swing (``t >= toe_off_frac``);
    - SWE: minimum knee angle between the swing peak and the next heel strike.

    ``t_frac`` (n,) increasing in [0, 1); ``knee_rad`` (n,); extremes are taken on the samples as
    given (resample finely first for sub-sample resolution). A phase without samples gives NaN.
    """
    t = np.asarray(t_frac, dtype=np.float64)
    q = np.asarray(knee_rad, dtype=np.float64)
    out = np.full((4, 2), np.nan)

    def pick(mask: NDArray[np.bool_], fn: str) -> int | None:
        idx = np.flatnonzero(mask)
        if idx.size == 0:
            return None
        sub = q[idx]
        return int(idx[np.argmax(sub) if fn == "max" else np.argmin(sub)])

    if phase is not None:
        ph = np.asarray(phase)
        for k, fn in enumerate(("max", "min", "max", "min")):
            i = pick(ph == k, fn)
            if i is not None:
                out[k] = q[i], t[i]
        return out

    i_stf = pick(t < 0.5 * toe_off_frac, "max")
    if i_stf is not None:
        out[0] = q[i_stf], t[i_stf]
        i_ste = pick((t >= t[i_stf]) & (t < toe_off_frac), "min")
        if i_ste is not None:
            out[1] = q[i_ste], t[i_ste]
    i_swf = pick(t >= toe_off_frac, "max")
    if i_swf is not None:
        out[2] = q[i_swf], t[i_swf]
        i_swe = pick(t >= t[i_swf], "min")
        if i_swe is not None:
            out[3] = q[i_swe], t[i_swe]
    return out


def target_points(cadence: str = "natural", n: int = 1001) -> NDArray[np.float64]:
    """Normative target points, shape (4, 2): per phase (knee angle in rad, time fraction).

    Computed by :func:`control_points` on Winter's curve resampled to ``n`` points with a periodic
    cubic spline; for natural cadence about (21.7°, 14 %), (7.7°, 40 %), (64.9°, 72 %),
    (0.5°, 98 %).
    """
    from scipy.interpolate import CubicSpline

    t, q, _ = normative_knee_curve(cadence)
    q = q.copy()
    q[-1] = q[0]  # close the cycle for the periodic spline (100 % is the next heel strike)
    spline = CubicSpline(t, q, bc_type="periodic")
    tf = np.linspace(0.0, 1.0, n, endpoint=False)
    return control_points(tf, spline(tf), NORMATIVE_TOE_OFF_FRAC)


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
_UNIT_SCALE = np.array([1.0 / _DEG, 1.0 / _DEG, _DEG])  # per-deg -> per-rad, deg -> rad


def impedance_from_deg(imp_deg: NDArray[np.float64]) -> NDArray[np.float64]:
    """[K N·m/deg, B N·m·s/deg, θe deg] per phase, (..., 4, 3) or (..., 12) -> SI (..., 12)."""
    a = np.asarray(imp_deg, dtype=np.float64)
    shaped = a.reshape((*a.shape[:-2], 12)) if a.shape[-2:] == (4, 3) else a
    return np.asarray(shaped * np.tile(_UNIT_SCALE, 4), dtype=np.float64)


def impedance_to_deg(imp_si: NDArray[np.float64]) -> NDArray[np.float64]:
    """Inverse of :func:`impedance_from_deg`: SI (..., 12) -> practical units (..., 12)."""
    return np.asarray(np.asarray(imp_si, dtype=np.float64) / np.tile(_UNIT_SCALE, 4))


NOMINAL_IMPEDANCE: NDArray[np.float64] = impedance_from_deg(_NOMINAL_DEG)
"""Nominal impedance (12,), SI, in :data:`gaitdata.knee.ACTION_NAMES` order."""

SAFE_RANGE: NDArray[np.float64] = np.stack(
    [impedance_from_deg(_SAFE_LOW_DEG), impedance_from_deg(_SAFE_HIGH_DEG)], axis=1
)
"""Safe impedance range (12, 2), SI, columns (low, high), in ACTION_NAMES order."""
