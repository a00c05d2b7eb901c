"""The treadmill walker of the hip-lift simulator: leg geometry, foot drop and toe clearance.

Sagittal plane, treadmill frame (x forward, y up, the hip's mean position x = 0). Each leg is a
thigh, a shank and a rigid foot driven by Winter's normative hip, knee and ankle angles
(``gaitdata/data/winter_joint_angles.csv``, natural cadence) at its own gait phase; the sound leg
runs half a cycle after the affected one. Anthropometry (Winter's Table 4.1, fractions of the
height H): thigh 0.245 H, shank 0.246 H, foot 0.152 H with the ankle 0.039 H above the sole,
the heel 0.038 H behind and the toe tip 0.114 H ahead of it (the ball at 0.75 of that), the toe
tip 25 mm above the sole line (shoe toe spring and the marker; calibrates the sound foot's
mid-swing minimum toe clearance to ~12 mm, real walkers ~15 mm).

Hip height: the pelvis rides on the stance leg(s): ``y_hip = max over stance legs of
−min(heel, ball, toe)`` relative to the hip (no pelvic tilt or list). The rope's lift ``y_lift``
(the patient model in :mod:`.physics`) raises the pelvis by extending the
stance leg, so it raises the SWING foot only; a foot in stance stays on the belt. Toe clearance of
a foot is the height of its toe tip above the belt, ``y_hip + toe_y (+ y_lift in swing)``;
negative values are geometric penetration, i.e. the toe scuffs.

Foot drop (the paper's elastic cord between heel and calf): in the affected leg's swing the ankle
cannot dorsiflex above ``−drop`` (plantarflexion ``drop`` per subject, 15–21° by default), so the
toe hangs low in mid-swing (``min(α_normal, −drop)``). Measured (20 episodes × 10 cycles of
subject 0): the sound foot's mid-swing minimum ~12 mm (8 mm lowest), the dropped foot's ~−32 mm
(−40 mm lowest): it scuffs in every swing unassisted. Gait-to-gait variability: per leg and cycle
the hip, knee and ankle excursions are scaled by ``1 + kinematic_sd·N(0, 1)`` and the cord's drop
varies by ``drop_sd_deg``.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from importlib import resources

import numpy as np
from numpy.typing import NDArray

__all__ = ["GRID", "LegTables", "Subjects", "hip_height", "leg_tables", "toe_and_support"]

Array = NDArray[np.float64]
GRID = 2000
"""Phase samples per cycle of the precomputed angle tables."""

THIGH, SHANK = 0.245, 0.246
TOE, HEEL, ANKLE_HEIGHT, BALL = 0.114, 0.038, 0.039, 0.75
TOE_SPRING_M = 0.025
FLATTEN = 0.10


@dataclass(frozen=True)
class LegTables:
    """Per phase (GRID,): hip, knee, ankle angles (rad) of a normal leg, from heel strike."""

    hip_rad: Array
    knee_rad: Array
    ankle_rad: Array


def leg_tables(cadence: str = "natural") -> LegTables:
    """Winter's angles, periodic linear interpolation onto :data:`GRID` phase samples."""
    text = resources.files("gaitdata").joinpath("data/winter_joint_angles.csv").read_text()
    lines = [ln for ln in text.splitlines() if ln and not ln.startswith("#")]
    rows = [
        (float(r["percent_stride"]), float(r["hip_deg_mean"]), float(r["knee_deg_mean"]),
         float(r["ankle_deg_mean"]))
        for r in csv.DictReader(lines) if r["cadence"] == cadence
    ]
    a = np.asarray(rows, dtype=np.float64)
    s = np.arange(GRID) / GRID
    per = [np.interp(s, a[:, 0] / 100.0, np.deg2rad(a[:, j]), period=1.0) for j in (1, 2, 3)]
    return LegTables(*per)


def _foot(hip: Array, knee: Array, ankle: Array, h: Array) -> tuple[Array, Array, Array, Array]:
    """(toe_x, toe_y, support_y, ankle_y) relative to the hip, m; ``h`` the height (broadcast)."""
    psi = hip - knee  # shank from vertical
    ax = h * (THIGH * np.sin(hip) + SHANK * np.sin(psi))
    ay = -h * (THIGH * np.cos(hip) + SHANK * np.cos(psi))
    b = psi + ankle  # foot direction from horizontal (toe up positive)
    cb, sb = np.cos(b), np.sin(b)
    ha = h * ANKLE_HEIGHT
    toe_x = ax + h * TOE * cb + (ha - TOE_SPRING_M) * sb
    toe_y = ay + h * TOE * sb - (ha - TOE_SPRING_M) * cb
    ball_y = ay + h * TOE * BALL * sb - ha * cb
    heel_y = ay - h * HEEL * sb - ha * cb
    return toe_x, toe_y, np.minimum(np.minimum(ball_y, heel_y), toe_y), ay


@dataclass(frozen=True)
class Subjects:
    """Subject parameters, one entry per episode (E,): SI."""

    height_m: Array
    cycle_s: Array
    stance_fraction: Array
    drop_rad: Array


def toe_and_support(
    tables: LegTables,
    phase: Array,
    h: Array,
    stance_fraction: Array,
    drop_rad: Array | None,
    scale: tuple[Array, Array, Array] | None = None,
) -> tuple[Array, Array, Array, Array]:
    """One leg at ``phase`` in [0, 1): (toe_x, toe_y, support_y, in_stance) relative to the hip.

    ``drop_rad``: the foot-drop plantarflexion applied in swing (None: a normal foot).
    ``scale``: per-sample factors of the hip, knee and ankle excursions about their cycle means
    (gait-to-gait variability; None: 1).
    """
    i = np.minimum((phase * GRID).astype(np.int64), GRID - 1)
    hip, knee, ankle = tables.hip_rad[i], tables.knee_rad[i], tables.ankle_rad[i]
    if scale is not None:
        means = (tables.hip_rad.mean(), tables.knee_rad.mean(), tables.ankle_rad.mean())
        hip = means[0] + scale[0] * (hip - means[0])
        knee = means[1] + scale[1] * (knee - means[1])
        ankle = means[2] + scale[2] * (ankle - means[2])
    stance = phase < stance_fraction
    if drop_rad is not None:
        dropped = np.minimum(ankle, -drop_rad)
        # in swing the cord holds the toe down; the foot lands toe first and is pressed flat
        # over the first 10 % of the cycle (linear blend back to the normal ankle)
        w = np.where(stance, np.clip(1.0 - phase / FLATTEN, 0.0, 1.0), 1.0)
        ankle = ankle + w * (dropped - ankle)
    tx, ty, sup, _ = _foot(hip, knee, ankle, h)
    return tx, ty, sup, stance.astype(np.float64)


def hip_height(sup_a: Array, st_a: Array, sup_b: Array, st_b: Array) -> Array:
    """Hip height above the belt from the stance legs' lowest sole points (E,), m."""
    lo = np.full(sup_a.shape, -np.inf)
    ya = np.where(st_a > 0, -sup_a, lo)
    yb = np.where(st_b > 0, -sup_b, lo)
    y = np.maximum(ya, yb)
    # no leg in stance cannot happen with stance fraction > 0.5; guard with the lower sole
    fallback = -np.minimum(sup_a, sup_b)
    return np.where(np.isfinite(y), y, fallback)
