"""Target trajectories and per-cycle errors against them.

- Normative curves as data: Winter's knee flexion over the stride (:func:`normative_knee_curve`),
  the able-bodied toe-off fraction :data:`NORMATIVE_TOE_OFF_FRAC`, a target cycle from a name or a
  CSV (:func:`load_target_cycle`);
- a per-cycle state from a reference trajectory, S = [e_φ, e_p, e_rms]
  (papers/rl-aan-gait-training-adhdp.txt eq. 5, :func:`cycle_state`), and the quadratic stage cost
  of eq. (6) (:func:`stage_cost`).

A system's own targets (a knee's control points, an orthosis's target swing) live with the system.
Cycle time is a fraction of the cycle (0 … 1) throughout.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gaitdata.errors import ConfigError

__all__ = [
    "NORMATIVE_TOE_OFF_FRAC",
    "cycle_state",
    "cycle_states",
    "load_target_cycle",
    "normative_knee_curve",
    "stage_cost",
]

FloatArray = NDArray[np.float64]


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


def load_target_cycle(spec: str | Path) -> tuple[FloatArray, FloatArray]:
    """A normalised target cycle ``(t_frac (m,), values (m,))``.

    ``spec``: ``"winter"`` (Winter's natural-cadence knee flexion, rad; also ``"winter-slow"``,
    ``"winter-fast"``) or a CSV path with a header and two columns: cycle time (fraction 0–1, or
    percent 0–100 when the column name contains ``percent``/``pct`` or values exceed 1) and the
    value in SI units (rad for an angle).
    """
    s = str(spec)
    if s.startswith("winter"):
        cadence = s.split("-", 1)[1] if "-" in s else "natural"
        try:
            t, q, _ = normative_knee_curve(cadence)
        except KeyError as err:
            raise ConfigError(
                f"target: {err.args[0]}; use winter, winter-slow or winter-fast"
            ) from err
        return t, q
    p = Path(s)
    try:
        with p.open(newline="") as fh:
            rows = list(csv.reader(fh))
    except OSError as err:
        raise ConfigError(
            f"target: cannot read {p} ({err.strerror}); give 'winter' or a CSV path"
        ) from err
    if len(rows) < 3 or len(rows[0]) < 2:
        raise ConfigError(
            f"target {p}: expected a header and at least 2 rows of (cycle time, value)"
        )
    try:
        arr = np.asarray([[float(r[0]), float(r[1])] for r in rows[1:] if r], dtype=np.float64)
    except ValueError as err:
        raise ConfigError(
            f"target {p}: non-numeric value ({err}); expected (cycle time, value)"
        ) from err
    t = arr[:, 0]
    if "percent" in rows[0][0].lower() or "pct" in rows[0][0].lower() or t.max() > 1.0 + 1e-9:
        t = t / 100.0
    if np.any(np.diff(t) <= 0):
        raise ConfigError(f"target {p}: cycle time must increase strictly")
    return t, arr[:, 1]


def cycle_state(
    t_frac: ArrayLike,
    actual: ArrayLike,
    target: ArrayLike,
    toe_off_frac: float = NORMATIVE_TOE_OFF_FRAC,
) -> FloatArray:
    """Per-cycle state S = [e_φ, e_p, e_rms] of eq. (5), shape (3,).

    On one cycle sampled at ``t_frac`` (m,) with the actual and target trajectories (m,): e_φ the
    phase difference (fraction of the cycle) and e_p the angle difference (actual − target) at the
    swing maxima, e_rms the RMS error over the swing (``t >= toe_off_frac``).
    """
    t = np.asarray(t_frac, dtype=np.float64)
    a = np.asarray(actual, dtype=np.float64)
    r = np.asarray(target, dtype=np.float64)
    sw = np.flatnonzero(t >= toe_off_frac)
    if sw.size == 0:
        return np.full(3, np.nan)
    ia = sw[np.nanargmax(a[sw])]
    ir = sw[np.nanargmax(r[sw])]
    e_rms = float(np.sqrt(np.nanmean((a[sw] - r[sw]) ** 2)))
    return np.array([t[ia] - t[ir], a[ia] - r[ir], e_rms])


def cycle_states(
    curves: ArrayLike,
    target: ArrayLike,
    toe_off_frac: float | ArrayLike = NORMATIVE_TOE_OFF_FRAC,
) -> FloatArray:
    """S = [e_φ, e_p, e_rms] (eq. 5) of every normalised cycle: ``curves`` (c, n) on an even grid
    0 … 1 inclusive (as from :func:`gaitdata.gait.dataset.cycle_curves`), ``target`` (n,) on the
    same grid; ``toe_off_frac`` scalar or (c,) (e.g. the cycle table's ``stance_fraction``).
    Returns (c, 3)."""
    c = np.atleast_2d(np.asarray(curves, dtype=np.float64))
    r = np.asarray(target, dtype=np.float64)
    t = np.linspace(0.0, 1.0, c.shape[1])
    toe = np.broadcast_to(np.asarray(toe_off_frac, dtype=np.float64), (c.shape[0],))
    return np.array([cycle_state(t, c[i], r, float(toe[i])) for i in range(c.shape[0])]).reshape(
        -1, 3
    )


def stage_cost(
    state: ArrayLike, weights: tuple[float, float, float] = (1.0, 1.5, 1.5)
) -> FloatArray:
    """Stage cost of eq. (6): r = λ1 e_φ² + λ2 e_p² + λ3 e_rms², for states (..., 3); default
    λ = (1, 1.5, 1.5) as in the paper. Returns shape (...)."""
    s = np.asarray(state, dtype=np.float64)
    w = np.asarray(weights, dtype=np.float64)
    return np.asarray(np.sum(w * s**2, axis=-1), dtype=np.float64)
