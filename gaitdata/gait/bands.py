"""Normative bands: a target curve with mean ± SD (or lower / upper) over the normalised cycle.

:func:`load_bands` reads every curve of a target:

- ``"winter"`` (also ``"winter-slow"``, ``"winter-fast"``): Winter's sagittal hip, knee and ankle
  angles, mean ± SD at 2 % steps, in deg (D. A. Winter, *The Biomechanics and Motor Control of Human
  Gait*; table in ``gaitdata/data/winter_joint_angles.csv``, see its header for the source);
- a CSV file with a header: the first column the cycle time (percent 0–100 when the column name
  says ``percent`` / ``pct`` or a value exceeds 1, else a fraction 0–1), then columns
  ``<curve>_mean`` / ``<curve>_sd`` / ``<curve>_lower`` / ``<curve>_upper`` (or ``mean`` … for one
  curve, or one plain value column per curve: a mean without band). A unit is the curve name's
  last word when it is a unit (``knee_right_deg_mean`` → curve ``knee_right_deg``, unit deg);
- a JSON file: ``{"percent": [...] (or "t_frac"), "unit": "deg", "curves": {"knee_right":
  {"mean": [...], "sd": [...], "unit": "deg"}}}``, or one curve at the top level
  (``{"percent", "mean", "sd" | "lower" + "upper", "unit"}``).

:func:`band_for` picks the curve for a feature: the curves whose name contains the feature's
joint word (hip / knee / ankle / …) and whose side is the feature's or none; several left is an
error naming them (pick one with ``curve=``). :func:`convert_band` converts the band to the
feature's unit (deg ↔ rad) or refuses incompatible units, and says which.

:func:`band_errors` measures each normalised cycle against the band: RMS error over the cycle, over
stance and over swing (split at the cycle's toe off), the mean signed error, and the fraction of the
cycle outside the band.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gaitdata.errors import ConfigError
from gaitdata.gait.sides import side_of_name

__all__ = [
    "BAND_ERROR_COLUMNS",
    "JOINT_WORDS",
    "TargetBand",
    "band_errors",
    "band_for",
    "convert_band",
    "load_bands",
]

FloatArray = NDArray[np.float64]
JOINT_WORDS = ("hip", "knee", "ankle", "pelvis", "trunk", "foot", "shank", "thigh", "elbow",
               "shoulder", "wrist")
"""Joint / segment words a curve and a feature are matched by."""
BAND_ERROR_COLUMNS = ("rms_error", "stance_rms_error", "swing_rms_error", "mean_error",
                      "outside_band_fraction")
"""The per-cycle columns of :func:`band_errors` (prefixed ``target.`` in the cycle table)."""
_UNITS = {"deg": "deg", "degree": "deg", "degrees": "deg", "rad": "rad", "radian": "rad",
          "radians": "rad", "nm": "N·m", "n": "N", "w": "W", "m": "m", "s": "s"}
_STATS = ("mean", "sd", "lower", "upper")
_TIME_KEYS = ("percent", "percent_cycle", "percent_stride", "pct", "t_frac", "cycle", "time")


@dataclass(frozen=True)
class TargetBand:
    """One target curve over the normalised cycle.

    ``t_frac`` (m,) cycle time 0…1 strictly increasing; ``mean`` (m,); ``lower`` / ``upper`` (m,)
    the band (mean ∓ SD when given as SD) or ``None`` (a mean curve only); ``unit`` as declared
    (``None``: undeclared); ``name`` the curve's name; ``source`` where it came from (for messages
    and ``--json``); ``note`` how it was converted, if it was.
    """

    t_frac: FloatArray
    mean: FloatArray
    lower: FloatArray | None
    upper: FloatArray | None
    unit: str | None
    name: str
    source: str
    note: str = ""

    def on_grid(self, n: int) -> tuple[FloatArray, FloatArray | None, FloatArray | None]:
        """``(mean, lower, upper)`` interpolated onto ``n`` points 0 … 1 inclusive."""
        g = np.linspace(0.0, 1.0, int(n))

        def at(v: FloatArray | None) -> FloatArray | None:
            return None if v is None else np.interp(g, self.t_frac, v)

        m = at(self.mean)
        assert m is not None
        return m, at(self.lower), at(self.upper)

    def describe(self) -> dict[str, Any]:
        """What ``--json`` says about the target."""
        return {"name": self.name, "source": self.source, "unit": self.unit,
                "band": self.lower is not None, "note": self.note or None}


def _unit_word(name: str) -> str | None:
    last = name.replace("-", "_").split("_")[-1].lower()
    return _UNITS.get(last)


def _winter(cadence: str) -> dict[str, TargetBand]:
    from importlib import resources

    text = resources.files("gaitdata").joinpath("data/winter_joint_angles.csv").read_text()
    lines = [ln for ln in text.splitlines() if ln and not ln.startswith("#")]
    rows = [r for r in csv.DictReader(lines) if r["cadence"] == cadence]
    if not rows:
        raise ConfigError(
            f"target winter-{cadence}: unknown cadence; use winter, winter-slow or winter-fast"
        )
    t = np.asarray([float(r["percent_stride"]) for r in rows]) / 100.0
    out = {}
    for joint in ("hip", "knee", "ankle"):
        m = np.asarray([float(r[f"{joint}_deg_mean"]) for r in rows])
        sd = np.asarray([float(r[f"{joint}_deg_sd"]) for r in rows])
        out[joint] = TargetBand(t, m, m - sd, m + sd, "deg", f"{joint} (Winter, {cadence} cadence)",
                                "D. A. Winter, The Biomechanics and Motor Control of Human Gait")
    return out


def _time_axis(name: str, values: FloatArray, where: str) -> FloatArray:
    t = np.asarray(values, dtype=np.float64)
    low = name.lower()
    if "percent" in low or "pct" in low or (t.size and float(np.nanmax(t)) > 1.0 + 1e-9):
        t = t / 100.0
    if t.size < 2 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ConfigError(f"{where}: the cycle time ({name}) must be finite and increase strictly")
    if t[0] < -1e-9 or t[-1] > 1.0 + 1e-9:
        raise ConfigError(
            f"{where}: the cycle time runs {t[0]:g}…{t[-1]:g}; expected 0–1 or 0–100 %"
        )
    return t


def _band(t: FloatArray, stats: dict[str, FloatArray], unit: str | None, name: str,
          source: str) -> TargetBand:
    if "mean" not in stats:
        raise ConfigError(f"target {source}: curve {name!r} has no mean (columns: "
                          f"{', '.join(sorted(stats))}); give {name}_mean")
    m = stats["mean"]
    lo = hi = None
    if "sd" in stats:
        lo, hi = m - stats["sd"], m + stats["sd"]
    if "lower" in stats and "upper" in stats:
        lo, hi = stats["lower"], stats["upper"]
    for v in (m, lo, hi):
        if v is not None and v.shape != t.shape:
            raise ConfigError(f"target {source}: curve {name!r} has {v.size} values for "
                              f"{t.size} cycle times")
    return TargetBand(t, m, lo, hi, unit or _unit_word(name), name, source)


def _from_csv(p: Path) -> dict[str, TargetBand]:
    with p.open(newline="") as fh:
        rows = [r for r in csv.reader(ln for ln in fh if not ln.startswith("#")) if r]
    if len(rows) < 3 or len(rows[0]) < 2:
        raise ConfigError(f"target {p}: expected a header and at least 2 rows of (cycle time, "
                          "values)")
    head = [h.strip() for h in rows[0]]
    try:
        arr = np.asarray([[float(x) for x in r] for r in rows[1:]], dtype=np.float64)
    except ValueError as err:
        raise ConfigError(f"target {p}: non-numeric value ({err}); expected numbers under the "
                          "header") from err
    if arr.shape[1] != len(head):
        raise ConfigError(f"target {p}: rows have {arr.shape[1]} values, the header {len(head)}")
    t = _time_axis(head[0], arr[:, 0], f"target {p}")
    groups: dict[str, dict[str, FloatArray]] = {}
    for j, h in enumerate(head[1:], start=1):
        base, _, stat = h.rpartition("_")
        if stat.lower() in _STATS:
            groups.setdefault(base or "value", {})[stat.lower()] = arr[:, j]
        elif h.lower() in _STATS:
            groups.setdefault("value", {})[h.lower()] = arr[:, j]
        else:
            groups.setdefault(h, {})["mean"] = arr[:, j]
    return {k: _band(t, v, None, k, str(p)) for k, v in groups.items()}


def _from_json(p: Path) -> dict[str, TargetBand]:
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ConfigError(f"target {p}: not valid JSON ({err})") from err
    if not isinstance(doc, dict):
        raise ConfigError(f"target {p}: expected a JSON object with percent / curves")
    tkey = next((k for k in _TIME_KEYS if k in doc), None)
    if tkey is None:
        raise ConfigError(f"target {p}: no cycle time; give one of {', '.join(_TIME_KEYS)}")
    try:
        t = _time_axis(tkey, np.asarray(doc[tkey], dtype=np.float64), f"target {p}")
        curves = doc.get("curves") or {"value": {k: doc[k] for k in _STATS if k in doc}}
        if not isinstance(curves, dict):
            raise ConfigError(f"target {p}: 'curves' must be an object of curves by name")
        out = {}
        for name, spec in curves.items():
            if not isinstance(spec, dict):
                raise ConfigError(f"target {p}: curve {name!r} must be an object with mean / sd")
            stats = {k: np.asarray(spec[k], dtype=np.float64) for k in _STATS if k in spec}
            unit = spec.get("unit", doc.get("unit"))
            out[str(name)] = _band(t, stats, str(unit) if unit else None, str(name), str(p))
    except (TypeError, ValueError) as err:
        raise ConfigError(f"target {p}: non-numeric values ({err})") from err
    return out


def load_bands(spec: str | Path) -> dict[str, TargetBand]:
    """Every curve of a target (see the module docstring), by name."""
    s = str(spec)
    if s.startswith("winter") and not Path(s).exists():
        return _winter(s.split("-", 1)[1] if "-" in s else "natural")
    p = Path(s)
    if not p.is_file():
        raise ConfigError(f"target: cannot read {p} (no such file); give winter, a CSV or a JSON "
                          "file")
    if p.suffix.lower() == ".json":
        return _from_json(p)
    return _from_csv(p)


def _words(name: str) -> set[str]:
    return {w for w in name.lower().replace(".", "_").replace("-", "_").split("_") if w}


def band_for(
    bands: dict[str, TargetBand], feature: str, curve: str | None = None
) -> TargetBand:
    """The curve of ``bands`` for ``feature`` (a ``feature.dim`` name), or the one named
    ``curve``; :class:`ConfigError` naming the candidates when none or several fit."""
    if curve is not None:
        if curve not in bands:
            raise ConfigError(f"target: no curve {curve!r}; curves: {', '.join(bands)}")
        return bands[curve]
    if len(bands) == 1:
        return next(iter(bands.values()))
    fwords = _words(feature.rsplit(".", 1)[-1]) | _words(feature)
    fside = side_of_name(feature.rsplit(".", 1)[-1]) or side_of_name(feature)
    joint = [w for w in JOINT_WORDS if any(w in fw for fw in fwords)]
    fit = [
        b for k, b in bands.items()
        if any(j in k.lower() for j in joint)
        and side_of_name(k) in (None, fside)
    ]
    if len(fit) > 1 and fside is not None:
        sided = [b for b in fit if side_of_name(b.name) == fside]
        fit = sided or fit
    if len(fit) == 1:
        return fit[0]
    listed = ", ".join(bands)
    why = f"{len(fit)} curves fit" if fit else "no curve names its joint"
    raise ConfigError(
        f"target {next(iter(bands.values())).source}: {why} for {feature} (curves: {listed}); "
        "pick one with --target-curve NAME"
    )


def convert_band(band: TargetBand, unit: str | None, feature: str) -> TargetBand:
    """``band`` in the feature's ``unit``: the same unit as is, deg ↔ rad converted (``note`` says
    so); an undeclared unit on either side is taken as the other's (the note says so); other
    mismatches are refused."""
    tu = _UNITS.get((band.unit or "").lower(), band.unit)
    fu = _UNITS.get((unit or "").lower(), unit)
    if tu is None or fu is None:
        if tu is None and fu is None:
            return band
        return replace(band, note=(f"the target declares no unit: taken as {fu}" if tu is None
                                   else f"{feature} declares no unit: the target is in {tu}"))
    if tu == fu:
        return band
    factor = {("deg", "rad"): math.pi / 180.0, ("rad", "deg"): 180.0 / math.pi}.get((tu, fu))
    if factor is None:
        raise ConfigError(
            f"target {band.source}: curve {band.name!r} is in {tu} but {feature} is in {fu}; "
            "give a target in the feature's unit (or one convertible to it: deg ↔ rad)"
        )

    def scale(v: FloatArray | None) -> FloatArray | None:
        return None if v is None else v * factor

    m = scale(band.mean)
    assert m is not None
    return replace(band, mean=m, lower=scale(band.lower), upper=scale(band.upper), unit=fu,
                   note=f"converted from {tu} to {fu} (the unit of {feature})")


def band_errors(
    curves: ArrayLike, band: TargetBand, stance_fraction: ArrayLike
) -> dict[str, FloatArray]:
    """Per cycle, the errors of ``curves`` (c, n) — normalised cycles on 0 … 1 inclusive, in the
    band's unit — against ``band``: ``rms_error`` over the cycle, ``stance_rms_error`` /
    ``swing_rms_error`` before / from the cycle's toe off (``stance_fraction`` (c,); NaN without
    one), ``mean_error`` (actual − target), ``outside_band_fraction`` (NaN without a band). Each
    (c,)."""
    c = np.atleast_2d(np.asarray(curves, dtype=np.float64))
    n = c.shape[1]
    m, lo, hi = band.on_grid(n)
    g = np.linspace(0.0, 1.0, n)
    st = np.broadcast_to(np.asarray(stance_fraction, dtype=np.float64), (c.shape[0],))
    e = c - m
    out: dict[str, FloatArray] = {k: np.full(c.shape[0], np.nan) for k in BAND_ERROR_COLUMNS}
    with np.errstate(invalid="ignore"):
        for i in range(c.shape[0]):
            ok = np.isfinite(e[i])
            if not ok.any():
                continue
            out["rms_error"][i] = math.sqrt(float(np.mean(e[i][ok] ** 2)))
            out["mean_error"][i] = float(np.mean(e[i][ok]))
            if np.isfinite(st[i]):
                for key, sel in (("stance_rms_error", g < st[i]), ("swing_rms_error", g >= st[i])):
                    s = sel & ok
                    if s.any():
                        out[key][i] = math.sqrt(float(np.mean(e[i][s] ** 2)))
            if lo is not None and hi is not None:
                x = c[i][ok]
                out["outside_band_fraction"][i] = float(
                    np.mean((x < np.minimum(lo, hi)[ok]) | (x > np.maximum(lo, hi)[ok]))
                )
    return out
