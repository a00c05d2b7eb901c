"""Units that cannot be right: checks of a read recording against what its mapping declares.

Run by the ingest on every source after reading, before anything is aligned or written; each
check returns one line per problem (the ingest raises them as one :class:`MappingError`, exit 2):

- **angles**: a dimension declared ``unit = "rad"`` (or ``"deg"``) whose name, field or key names
  a joint angle (``knee``, ``hip``, ``ankle``, ``angle``, ``flexion`` …) must stay within one turn
  (|value| ≤ 2π rad, 360°) after ``scale`` and ``offset``: a knee angle left in degrees but
  declared ``rad`` runs to 66 "rad" and is refused, naming the scale that converts it (a
  monotonic series is a cumulative angle, such as an oscillator's phase, and passes);
- **time base**: for files whose time base the mapping declares (MATLAB, tables), the sample rate
  the ``[time] unit`` implies is compared with ``fps``: when it is 10× or more away from ``fps``
  and another time unit would bring it within 10×, the unit is wrong (a seconds vector declared
  ``ms`` implies 250 kHz for a 250 Hz log) and the line names the implied rate and the unit that
  fits.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from gaitdata.mapping import TIME_SCALE, DimSpec, Mapping, key_path
from gaitdata.recording import Recording

__all__ = [
    "ANGLE_WORDS",
    "GAP_FACTOR",
    "check_angles",
    "check_float32_range",
    "check_fsm_codes",
    "check_time_rates",
    "implausible_units",
    "interpolated_gaps",
]

ANGLE_WORDS = re.compile(
    r"knee|hip|ankle|elbow|shoulder|wrist|angle|flex|extension|dorsi|plantar|abduct|adduct"
    r"|pitch|roll|yaw|theta|phi",
    re.IGNORECASE,
)
"""A dimension whose name, field or key matches this holds a joint / segment angle."""

_TURN = {"rad": 2.0 * math.pi, "deg": 360.0}
GAP_FACTOR = 5.0
"""An interval between samples this many times the median step (and ≥ 3 frames) is a gap."""
_RATE_FACTOR = 10.0
"""A time base implying a rate this many times away from fps, when another unit fits, is wrong."""


def _is_angle(dim: DimSpec) -> bool:
    words = " ".join(x for x in (dim.name, dim.ref.field, dim.ref.key or "") if x)
    return bool(ANGLE_WORDS.search(words))


def _robust_extremes(v: np.ndarray) -> tuple[float, float] | None:
    f = v[np.isfinite(v)]
    if f.size == 0:
        return None
    return float(np.percentile(f, 0.5)), float(np.percentile(f, 99.5))


def check_angles(path: Path, rec: Recording, mapping: Mapping) -> list[str]:
    """One line per angle dimension whose values (after scale/offset) exceed one turn."""
    out: list[str] = []
    for feat in mapping.features.values():
        if not feat.dtype.startswith("float"):
            continue
        for dim in feat.dims:
            unit = (dim.unit or "").strip().lower()
            if unit not in _TURN or not _is_angle(dim):
                continue
            s = rec.series.get(dim.ref)
            if s is None or s.values.size == 0 or s.values.dtype.kind not in "fiub":
                continue
            v = np.asarray(s.values, dtype=np.float64) * dim.scale + dim.offset
            finite = v[np.isfinite(v)]
            if not finite.size or float(np.abs(finite).max()) <= _TURN[unit]:
                continue  # the common case, without sorting anything
            ext = _robust_extremes(v)
            if ext is None or max(abs(ext[0]), abs(ext[1])) <= _TURN[unit]:
                continue
            d = np.diff(v[np.isfinite(v)])
            if d.size and (np.all(d >= 0) or np.all(d <= 0)):
                continue  # a cumulative (unwrapped) angle, e.g. an oscillator's phase
            lo, hi = ext
            if unit == "rad":
                fix = (f"if it is in degrees, add scale = {math.pi / 180.0!r} (π/180) to convert "
                       "it to rad")
            else:
                fix = "check its scale (a raw encoder count or a cumulative angle?)"
            out.append(
                f"{path}: {key_path('features', feat.name, dim.name)}: {dim.ref} is declared "
                f'unit = "{dim.unit}" but runs from {lo:.4g} to {hi:.4g} {unit}, more than a '
                f"full turn, which no joint angle does; {fix}"
            )
    return out


def check_time_rates(path: Path, rec: Recording, mapping: Mapping) -> list[str]:
    """One line per time base whose declared unit puts its sample rate ≥ 10× away from ``fps``
    when another unit would put it within 10× (module docstring)."""
    t = mapping.time
    if t is None or not (t.field or t.per_topic) or t.rate_hz is not None:
        return []
    seen: dict[int, str] = {}
    for feat in mapping.features.values():
        for dim in feat.dims:
            s = rec.series.get(dim.ref)
            if s is None or s.t_log_ns.size < 3:
                continue
            d = np.diff(s.t_log_ns)
            d = d[d > 0]
            if d.size == 0:
                continue
            step = int(np.median(d))
            seen.setdefault(step, str(dim.ref))
    out: list[str] = []
    fps = float(mapping.fps)
    for step, where in seen.items():
        rate = 1e9 / step
        off = abs(math.log10(rate / fps))
        if off < math.log10(_RATE_FACTOR):
            continue
        fits = []
        for u, per_s in TIME_SCALE.items():
            if u == t.unit:
                continue
            alt = rate * per_s / TIME_SCALE[t.unit]
            alt_off = abs(math.log10(alt / fps))
            if alt_off < math.log10(_RATE_FACTOR) and alt_off < off:
                fits.append((alt_off, u, alt))
        if not fits:
            continue
        _, u, alt = min(fits)
        out.append(
            f"{path}: [time] unit = \"{t.unit}\" implies a sample rate of {_hz(rate)} for "
            f"{where}, {rate / fps if rate > fps else fps / rate:.0f}× "
            f"{'above' if rate > fps else 'below'} fps = {mapping.fps}; read as \"{u}\" it "
            f"would be {_hz(alt)}: set [time] unit = \"{u}\" (or fix fps)"
        )
    return out


def _hz(rate: float) -> str:
    if rate >= 1e6:
        return f"{rate / 1e6:.4g} MHz"
    if rate >= 1e3:
        return f"{rate / 1e3:.4g} kHz"
    return f"{rate:.4g} Hz"


def check_fsm_codes(path: Path, rec: Recording, mapping: Mapping) -> list[str]:
    """The ``[fsm]`` feature's logged values that are none of its ``codes`` (one line)."""
    if mapping.fsm is None:
        return []
    name = mapping.fsm.feature
    dims = [
        (f, d) for f in mapping.features.values() for d in f.dims
        if name == f.name or name == f"{f.name}.{d.name}"
    ]
    if len(dims) != 1:
        return []
    _feat, dim = dims[0]
    s = rec.series.get(dim.ref)
    if s is None or s.values.size == 0 or s.values.dtype.kind not in "fiub":
        return []
    v = np.asarray(s.values, dtype=np.float64) * dim.scale + dim.offset
    seen = np.unique(v[np.isfinite(v)])
    codes = mapping.fsm.as_dict()
    bad = [x for x in seen.tolist() if x != round(x) or int(x) not in codes]
    if not bad:
        return []
    shown = ", ".join(f"{x:g}" for x in bad[:8]) + (" …" if len(bad) > 8 else "")
    return [
        f"{path}: fsm.codes: {dim.ref} ({name}) logs {shown}, which [fsm] codes does not name "
        f"(codes: {', '.join(str(c) for c in sorted(codes))}); add them (\"none\" for states "
        "outside the gait phases)"
    ]


def check_float32_range(path: Path, rec: Recording, mapping: Mapping) -> list[str]:
    """float32 dimensions whose finite values (after scale/offset) overflow float32 (they would
    be written as ±inf)."""
    limit = float(np.finfo(np.float32).max)
    out = []
    for feat in mapping.features.values():
        if feat.dtype != "float32":
            continue
        for dim in feat.dims:
            s = rec.series.get(dim.ref)
            if s is None or s.values.size == 0 or s.values.dtype.kind not in "fiu":
                continue
            v = np.asarray(s.values, dtype=np.float64) * dim.scale + dim.offset
            big = np.isfinite(v) & (np.abs(v) > limit)
            if big.any():
                out.append(
                    f"{path}: {key_path('features', feat.name, dim.name)}: {dim.ref} holds "
                    f"{int(big.sum())} value(s) beyond the float32 range (up to "
                    f"{float(np.abs(v[big]).max()):.3g}); they would be written as inf: use "
                    'dtype = "float64" or a scale'
                )
    return out


def implausible_units(path: Path, rec: Recording, mapping: Mapping, fmt: str) -> list[str]:
    """Every unit problem of one read source (``fmt`` the reader module: ``matlab``, ``table``
    get the time-base check, every format the angle check), and logged FSM states that the
    mapping's ``[fsm] codes`` do not name."""
    problems = [
        *check_angles(path, rec, mapping),
        *check_fsm_codes(path, rec, mapping),
        *check_float32_range(path, rec, mapping),
    ]
    if fmt in ("matlab", "table"):
        problems += check_time_rates(path, rec, mapping)
    return problems


def interpolated_gaps(
    path: Path, rec: Recording, mapping: Mapping, spans: list[tuple[int, int]]
) -> list[str]:
    """One note per mapped (not ``hold``) series that the ingest interpolated across a gap inside
    an episode (``spans``: each episode's (start_ns, end_ns)): an interval longer than
    :data:`GAP_FACTOR` × its median step and 3 frame periods. ``episode_gap_s`` would cut there."""
    frame_ns = 3 * 1_000_000_000 / mapping.fps
    out: list[str] = []
    seen: set[str] = set()
    for feat in mapping.features.values():
        for dim in feat.dims:
            s = rec.series.get(dim.ref)
            if dim.interp == "hold" or s is None or s.t_log_ns.size < 3 or str(dim.ref) in seen:
                continue
            seen.add(str(dim.ref))
            t = s.times(mapping.clock)
            d = np.diff(t)
            if np.any(d < 0):  # header stamps need not be in log order
                t = np.sort(t)
                d = np.diff(t)
            pos = d[d > 0]
            if pos.size == 0 or not spans:
                continue
            limit = max(GAP_FACTOR * float(np.median(pos)), frame_ns)
            idx = np.flatnonzero(d > limit)
            starts = np.asarray([a for a, _ in spans], dtype=np.int64)
            ends = np.asarray([b for _, b in spans], dtype=np.int64)
            order = np.argsort(starts)
            starts, ends = starts[order], ends[order]
            k = np.searchsorted(starts, t[idx], side="right") - 1  # the span a gap starts in
            ok = (k >= 0) & (t[idx + 1] <= ends[np.clip(k, 0, None)])
            inside = idx[ok]
            if inside.size == 0:
                continue
            longest = int(inside[np.argmax(d[inside])])
            t0 = min(a for a, _ in spans)
            out.append(
                f"{path}: {key_path('features', feat.name, dim.name)}: {dim.ref} has "
                f"{len(inside)} gap(s) inside the episodes that were interpolated across "
                f"({dim.interp}), the longest {d[longest] / 1e9:.3f} s at "
                f"t = {(t[longest] - t0) / 1e9:.3f} s (median step "
                f"{float(np.median(pos)) / 1e6:.3g} ms); set episode_gap_s to cut episodes there"
            )
    return out
