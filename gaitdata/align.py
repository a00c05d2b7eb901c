"""Resampling a :class:`~gaitdata.recording.Recording` onto the dataset's whole-number fps grid.

Rules (the mapping contract, applied in this order, all in int64 nanoseconds):

1. **Clock.** Each series uses ``Series.times(mapping.clock)``: the header stamp where the message
   has one, else the log time (``clock = "log"`` always uses log time), with a warning per topic
   that has none (TF keeps its stamps inside the ``transforms`` array). A series whose header
   stamps are all zero (never set by the driver) uses its log time, with a warning.
2. **Clock jumps.** A timestamp that is more than the *reorder tolerance* earlier than the one
   before it (in the order the file delivers the samples) is a backwards clock jump (a controller
   restart, a sim-time reset). The recording is cut there into *clock epochs* that never mix. The
   tolerance is :data:`DEFAULT_REORDER_TOLERANCE_S`, or ``episode_gap_s`` when that is smaller
   (smaller steps back are messages delivered out of order, see 3). When every series' log time
   is monotonic, the jumps of all series are matched in log time (a jump seen by several topics
   is one cut); otherwise each series is cut at its own jumps and epoch *k* is the *k*-th segment
   of every series.
3. **Order and duplicates.** Inside an epoch samples are sorted by time (stable). Of several
   samples with the same timestamp the one delivered *last* by the file is kept (a re-sent message
   replaces the earlier one); the others are counted in the warnings.
4. **Common span.** Frames exist only in ``[max(first stamps), min(last stamps)]`` over every
   mapped series: values are never extrapolated. What lies outside is reported as a trimmed span.
   One exception, by definition of the interpolation: a field whose dimensions all use ``hold`` is
   a piecewise-constant state (impedance parameters published on change, an FSM state) whose value
   persists after its last sample, so it needs a sample at or before the first frame but does not
   end the span (the other fields do; a mapping of held fields only ends at the last sample), and
   its silences between changes are never gaps (rule 5).
5. **Gaps.** With ``episode_gap_s``, an interval longer than that between two consecutive samples
   of any mapped series, inside the common span, is cut out: the episode ends at the sample before
   the gap and the next one starts at the sample after it. Without ``episode_gap_s`` there is no
   gap split (each clock epoch of each file is one episode). Pieces shorter than :data:`MIN_FRAMES`
   frames are dropped and reported.
6. **Grid.** Frame ``k`` of an episode starting at ``t0`` is at ``t0 + (k * 10**9) // fps`` ns
   (exact integer arithmetic), for every ``k`` with a frame time ``<= `` the span end.
7. **Interpolation** per dimension: ``linear`` (``np.interp`` between the neighbouring samples),
   ``hold`` (the last sample at or before the frame time), ``nearest`` (the closer of the two
   neighbours; a tie goes to the earlier sample). Then ``value * scale + offset`` (float features)
   and a cast to the feature dtype: int64 requires whole-number samples, bool is "nonzero and not
   NaN".
8. **Events** (``Recording.events``, int64 ns on the same clock): an event inside an episode's span
   sets the per-frame bool feature ``events.<name>`` at the nearest frame and its exact time, in
   seconds from the episode's first frame, goes into the episode metadata. Events outside every
   episode are counted; when *every* time event of a name is outside every episode the time bases
   do not match and alignment fails (:class:`~gaitdata.errors.MappingError` naming both ranges and
   the ``[events]`` keys that fix it).

Everything is vectorised (``np.searchsorted`` / ``np.interp``); the only Python loops run over
series, epochs and episodes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import MappingError
from gaitdata.mapping import EVENT_FEATURE_PREFIX, DimSpec, Mapping, key_path
from gaitdata.recording import EventSpec, FieldRef, Recording, Series

__all__ = [
    "DEFAULT_REORDER_TOLERANCE_S",
    "MIN_FRAMES",
    "AlignedEpisode",
    "Alignment",
    "Span",
    "align",
    "flag_edges",
    "frame_times",
    "resample",
    "sort_dedupe",
]

NS_PER_S = 1_000_000_000
DEFAULT_REORDER_TOLERANCE_S = 0.1
"""A step back in time by more than this (or ``episode_gap_s`` if smaller) is a clock jump."""
MIN_FRAMES = 1
"""Pieces of recording shorter than this many frames are dropped (and reported)."""

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class Span:
    """A time interval [start_ns, end_ns] on the mapping's clock that did not become frames."""

    start_ns: int
    end_ns: int
    reason: str

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) / NS_PER_S

    def to_dict(self) -> dict[str, Any]:
        return {
            "start_ns": self.start_ns,
            "end_ns": self.end_ns,
            "duration_s": self.duration_s,
            "reason": self.reason,
        }


@dataclass
class AlignedEpisode:
    """One episode on the fps grid.

    ``data`` maps each feature name to an array of shape (T, k) in the feature's dtype, and each
    event feature ``events.<name>`` to a bool array of shape (T,). ``start_ns`` is the time of
    frame 0 and ``end_ns`` the end of the common span (``>=`` the last frame time), both int ns on
    the clock.
    ``events_s`` holds the exact event times in seconds from frame 0.
    """

    start_ns: int
    end_ns: int
    data: dict[str, NDArray[Any]]
    events_s: dict[str, list[float]]
    epoch: int = 0

    @property
    def n_frames(self) -> int:
        return int(next(iter(self.data.values())).shape[0]) if self.data else 0


@dataclass
class Alignment:
    """The result of :func:`align`: episodes, what was left out, and what was repaired."""

    episodes: list[AlignedEpisode]
    dropped: list[Span] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    events_outside: dict[str, int] = field(default_factory=dict)


# ---------------------------------------------------------------------- building blocks
def frame_times(start_ns: int, end_ns: int, fps: int) -> IntArray:
    """Frame times ``start + (k * 10**9) // fps`` (int64 ns) for every k with time ``<= end_ns``.

    Shape (T,), T = floor((end - start) * fps / 1e9) + 1 (0 when ``end < start``).
    """
    if end_ns < start_ns:
        return np.zeros(0, dtype=np.int64)
    n = (int(end_ns - start_ns) * fps) // NS_PER_S + 1
    k = np.arange(n, dtype=np.int64)
    return np.int64(start_ns) + (k * np.int64(NS_PER_S)) // np.int64(fps)


def sort_dedupe(t_ns: IntArray, values: NDArray[Any]) -> tuple[IntArray, NDArray[Any], int, int]:
    """Sort samples by time (stable) and keep the last-delivered sample of equal stamps.

    Returns ``(t_sorted, values_sorted, n_out_of_order, n_duplicates)``; ``t_sorted`` is strictly
    increasing. ``n_out_of_order`` counts the samples earlier than their predecessor in file order.
    """
    t = np.asarray(t_ns, dtype=np.int64)
    n_back = int(np.count_nonzero(np.diff(t) < 0)) if t.size > 1 else 0
    if n_back:
        order = np.argsort(t, kind="stable")
        t = t[order]
        values = values[order]
    if t.size > 1:
        keep = np.empty(t.size, dtype=bool)
        # the last of each run of equal stamps (the stable sort kept the file order)
        keep[:-1] = t[1:] != t[:-1]
        keep[-1] = True
        n_dup = int(t.size - np.count_nonzero(keep))
        if n_dup:
            t = t[keep]
            values = values[keep]
    else:
        n_dup = 0
    return t, values, n_back, n_dup


def flag_edges(t_ns: IntArray, values: NDArray[Any]) -> IntArray:
    """Times (int64 ns, shape (E,)) of the rising edges of a logged per-sample flag.

    Samples are sorted and de-duplicated as in :func:`sort_dedupe`. Nonzero is true, NaN is false;
    an edge is a true sample after a false one, and a flag already true at the first sample counts
    as an edge there (the same rule as the lab-format readers).
    """
    from gaitdata.sources._lab_common import rising_edges_ns

    t, v, _, _ = sort_dedupe(np.asarray(t_ns, dtype=np.int64), np.asarray(values))
    edges: IntArray = rising_edges_ns(v, t)
    return edges


def _hold_index(t_ns: IntArray, grid_ns: IntArray) -> NDArray[np.intp]:
    """Index of the last sample at or before each grid time (grid inside [t[0], t[-1]])."""
    idx = np.searchsorted(t_ns, grid_ns, side="right") - 1
    return np.clip(idx, 0, t_ns.size - 1)


def _nearest_index(t_ns: IntArray, grid_ns: IntArray) -> NDArray[np.intp]:
    """Index of the sample nearest each grid time; ties go to the earlier sample."""
    right = np.clip(np.searchsorted(t_ns, grid_ns, side="left"), 0, t_ns.size - 1)
    left = np.clip(right - 1, 0, t_ns.size - 1)
    d_left = np.abs(grid_ns - t_ns[left])
    d_right = np.abs(t_ns[right] - grid_ns)
    return np.where(d_left <= d_right, left, right)


def resample(t_ns: IntArray, values: NDArray[Any], grid_ns: IntArray, interp: str) -> NDArray[Any]:
    """Values of one series (strictly increasing ``t_ns``, shape (N,)) at ``grid_ns`` (shape (T,)).

    ``grid_ns`` must lie inside ``[t_ns[0], t_ns[-1]]`` (the common span): nothing is extrapolated.
    ``linear`` returns float64; ``hold`` and ``nearest`` return samples in the source dtype.
    """
    if t_ns.size == 0:
        raise ValueError("resample: a series without samples")
    if grid_ns.size and (
        grid_ns[0] < t_ns[0] or (interp != "hold" and grid_ns[-1] > t_ns[-1])
    ):
        raise ValueError("resample: frame times outside the series' span (no extrapolation)")
    if interp == "linear":
        if t_ns.size == 1:
            return np.full(grid_ns.shape, float(values[0]), dtype=np.float64)
        # Relative int64 differences are exact in float64 for spans below ~104 days.
        t0 = t_ns[0]
        x = (grid_ns - t0).astype(np.float64)
        xp = (t_ns - t0).astype(np.float64)
        out: FloatArray = np.interp(x, xp, np.asarray(values, dtype=np.float64))
        return out
    if interp == "hold":
        return values[_hold_index(t_ns, grid_ns)]
    if interp == "nearest":
        return values[_nearest_index(t_ns, grid_ns)]
    raise ValueError(f"resample: unknown interpolation {interp!r}")


def _cast(values: NDArray[Any], dim: DimSpec, where: str) -> NDArray[Any]:
    """Apply scale/offset (float features) and cast to the feature dtype."""
    if dim.dtype in ("float32", "float64"):
        v = np.asarray(values, dtype=np.float64)
        if dim.scale != 1.0 or dim.offset != 0.0:
            v = v * dim.scale + dim.offset
        return v.astype(dim.dtype)
    if dim.dtype == "bool":
        if values.dtype == np.bool_:
            return values
        v = np.asarray(values, dtype=np.float64)
        flags: NDArray[np.bool_] = (v != 0) & ~np.isnan(v)
        return flags
    # int64
    if values.dtype.kind in "iub":
        return values.astype(np.int64)
    v = np.asarray(values, dtype=np.float64)
    bad = ~np.isfinite(v) | (v != np.round(v))
    if bad.any():
        example = float(v[np.argmax(bad)])
        raise MappingError(
            f"{where}: dtype int64 but the samples are not whole numbers (e.g. {example:.10g}); "
            f'map it with dtype = "float32" or "float64"'
        )
    return v.astype(np.int64)


# ---------------------------------------------------------------------- clock epochs
@dataclass
class _Prepared:
    """One series cut into clock epochs: epoch -> (sorted times, values)."""

    ref: FieldRef
    epochs: dict[int, tuple[IntArray, NDArray[Any]]]
    hold_only: bool = False  # every dimension on this field uses interp = "hold"


def _jumps(t: IntArray, tol_ns: int) -> NDArray[np.intp]:
    """Indices i (>= 1) where t[i] < t[i-1] - tol_ns: the first sample after a backwards jump."""
    if t.size < 2:
        return np.zeros(0, dtype=np.intp)
    return np.flatnonzero(np.diff(t) < -tol_ns) + 1


def _epochs_of(
    series: dict[FieldRef, Series], times: dict[FieldRef, IntArray], tol_ns: int
) -> tuple[dict[FieldRef, NDArray[np.intp]], int]:
    """Epoch number of every sample of every series, and the number of clock jumps found."""
    jumps = {ref: _jumps(times[ref], tol_ns) for ref in series}
    if not any(j.size for j in jumps.values()):
        return {ref: np.zeros(s.values.shape[0], dtype=np.intp) for ref, s in series.items()}, 0
    log_monotonic = all(_jumps(s.t_log_ns, tol_ns).size == 0 for s in series.values())
    out: dict[FieldRef, NDArray[np.intp]] = {}
    if log_monotonic:
        # Match jumps across series in log time; one jump seen by several topics is one cut.
        marks = np.sort(
            np.concatenate([series[r].t_log_ns[j] for r, j in jumps.items() if j.size])
        )
        merged = [int(marks[0])]
        for m in marks[1:]:
            if int(m) - merged[-1] > tol_ns:
                merged.append(int(m))
        bounds = np.asarray(merged, dtype=np.int64)
        for ref, s in series.items():
            j = jumps[ref]
            if j.size == 0:
                out[ref] = np.searchsorted(bounds, s.t_log_ns, side="right").astype(np.intp)
                continue
            own = np.zeros(s.values.shape[0], dtype=np.intp)
            own[j] = 1
            own = np.cumsum(own)  # 0 before the first own jump, k after the k-th
            epoch_after = np.searchsorted(bounds, s.t_log_ns[j], side="right")  # 1..M
            table = np.concatenate([[epoch_after[0] - 1], epoch_after]).astype(np.intp)
            out[ref] = table[own]
        return out, len(merged)
    # The log clock itself jumps: the k-th segment of every series is epoch k.
    n = 0
    for ref, s in series.items():
        own = np.zeros(s.values.shape[0], dtype=np.intp)
        own[jumps[ref]] = 1
        out[ref] = np.cumsum(own)
        n = max(n, int(jumps[ref].size))
    return out, n


# ---------------------------------------------------------------------- the alignment
def align(recording: Recording, mapping: Mapping) -> Alignment:
    """Resample ``recording`` onto ``mapping.fps`` frames (rules in the module docstring).

    Raises :class:`MappingError` when a mapped field is missing from the recording or its samples
    do not fit the feature dtype.
    """
    name = str(recording.path)
    refs = mapping.field_refs()
    missing = [str(r) for r in refs if r not in recording.series]
    if missing:
        raise MappingError([f"{name}: the reader returned no series for {m}" for m in missing])
    series = {r: recording.series[r] for r in refs}
    result = Alignment(episodes=[])
    for ref, s in series.items():
        if s.values.shape[0] != s.t_log_ns.shape[0]:
            raise MappingError(
                f"{name}: {ref}: {s.values.shape[0]} values but {s.t_log_ns.shape[0]} timestamps"
            )
    empty = [
        str(r)
        for r, s in series.items()
        if s.values.shape[0] == 0
        or (s.values.dtype.kind == "f" and not np.isfinite(s.values).any())
    ]
    if empty:
        result.warnings.append(
            f"{name}: no episodes: mapped field(s) without (finite) samples: {', '.join(empty)}"
        )
        return result

    gap_ns = round(mapping.episode_gap_s * NS_PER_S) if mapping.episode_gap_s is not None else None
    tol_ns = round(DEFAULT_REORDER_TOLERANCE_S * NS_PER_S)
    if gap_ns is not None:
        tol_ns = min(tol_ns, gap_ns)
    times: dict[FieldRef, IntArray] = {}
    for ref, s in series.items():
        t = s.times(mapping.clock)
        if t is s.t_header_ns and t.size > 1 and not t.any():
            result.warnings.append(
                f"{name}: {ref}: every header stamp is zero (never set): using its log time"
            )
            t = s.t_log_ns
        times[ref] = t
    on_header = {ref for ref, s in series.items() if times[ref] is s.t_header_ns}
    mixed_clocks = 0 < len(on_header) < len(series)
    result.warnings.extend(_header_fallbacks(recording, mapping, series))
    epoch_of, n_jumps = _epochs_of(series, times, tol_ns)
    if n_jumps:
        result.warnings.append(
            f"{name}: {n_jumps} backwards clock jump(s) on the {mapping.clock} clock: "
            "split into separate episodes"
        )

    interps: dict[FieldRef, set[str]] = {}
    for feat in mapping.features.values():
        for d in feat.dims:
            interps.setdefault(d.ref, set()).add(d.interp)
    hold_only = {r for r, kinds in interps.items() if kinds == {"hold"}}
    prepared: list[_Prepared] = []
    n_epochs = max(int(e.max()) for e in epoch_of.values()) + 1
    for ref, s in series.items():
        t_all = times[ref]
        ep = epoch_of[ref]
        values = s.values
        if values.dtype.kind == "f":
            finite = np.isfinite(values)
            n_bad = int(values.size - np.count_nonzero(finite))
            if n_bad:  # a NaN / inf sample is a missing sample: interpolate across it
                result.warnings.append(
                    f"{name}: {ref}: {n_bad} NaN/inf sample(s) ignored (treated as missing)"
                )
                t_all, values, ep = t_all[finite], values[finite], ep[finite]
        p = _Prepared(ref=ref, epochs={}, hold_only=ref in hold_only)
        n_back = n_dup = 0
        for e in range(n_epochs):
            sel = ep == e if n_epochs > 1 else slice(None)
            t_e, v_e, nb, nd = sort_dedupe(t_all[sel], values[sel])
            n_back += nb
            n_dup += nd
            if t_e.size:
                p.epochs[e] = (t_e, v_e)
        if n_back:
            result.warnings.append(f"{name}: {ref}: {n_back} out-of-order sample(s) sorted by time")
        if n_dup:
            result.warnings.append(
                f"{name}: {ref}: {n_dup} sample(s) with a repeated timestamp dropped "
                "(kept the last one logged)"
            )
        prepared.append(p)

    for e in range(n_epochs):
        _align_epoch(e, prepared, mapping, recording, gap_ns, result, mixed_clocks)
    _place_events(recording, mapping, result)
    return result


_HEADER_FORMATS = ("ros1", "ros2", "mcap")
"""Formats whose messages may carry a header stamp (the others have one clock)."""


def _header_fallbacks(
    recording: Recording, mapping: Mapping, series: dict[FieldRef, Series]
) -> list[str]:
    """With ``clock = "header"``: one line per topic whose mapped fields have no top-level
    header stamp, so that their log time is used — said, not silent (a TF message's stamps sit
    inside its ``transforms`` array, one per element, and are not the message's clock)."""
    if mapping.clock != "header" or recording.format not in _HEADER_FORMATS:
        return []
    by_topic: dict[str, list[FieldRef]] = {}
    for ref, s in series.items():
        if s.t_header_ns is None:
            by_topic.setdefault(ref.topic, []).append(ref)
    out = []
    for topic, refs in by_topic.items():
        inside = [r.field.split("[", 1)[0] for r in refs if "[" in r.field]
        where = (f" (stamps inside an array, such as {inside[0]}[].header.stamp, are per "
                 "element, not the message's)" if inside else "")
        out.append(
            f"{recording.path}: {topic}: clock = \"header\", but its messages have no "
            f"top-level header stamp{where}: its log time is used for "
            f"{', '.join(r.field for r in refs[:3])}{' ...' if len(refs) > 3 else ''}; set "
            'clock = "log" to use the log time throughout'
        )
    return out


def _align_epoch(
    epoch: int,
    prepared: list[_Prepared],
    mapping: Mapping,
    recording: Recording,
    gap_ns: int | None,
    result: Alignment,
    mixed_clocks: bool = False,
) -> None:
    name = str(recording.path)
    absent = [str(p.ref) for p in prepared if epoch not in p.epochs]
    if absent:
        spans = [p.epochs[epoch][0] for p in prepared if epoch in p.epochs]
        if spans:
            lo = min(int(t[0]) for t in spans)
            hi = max(int(t[-1]) for t in spans)
            result.dropped.append(
                Span(lo, hi, f"clock epoch {epoch}: no samples of {', '.join(absent)}")
            )
        return
    first = {p.ref: int(p.epochs[epoch][0][0]) for p in prepared}
    strict = [p for p in prepared if not p.hold_only] or prepared
    last = {p.ref: int(p.epochs[epoch][0][-1]) for p in strict}
    start = max(first.values())
    # only held states: each is defined until the last sample of any of them
    only_held = all(p.hold_only for p in prepared)
    end = max(last.values()) if only_held else min(last.values())
    lo, hi = min(first.values()), max(last.values())
    if start > end:
        hint = (
            " (header stamps and log times are mixed: some mapped types have no header; "
            'if the clocks differ, use clock = "log")'
            if mixed_clocks
            else ""
        )
        late = max(first, key=lambda r: first[r])
        early = min(last, key=lambda r: last[r])
        n_early = len(next(p for p in prepared if p.ref == early).epochs[epoch][0])
        few = f" ({early} has only {n_early} sample(s))" if n_early < 3 else ""
        result.dropped.append(
            Span(
                lo,
                hi,
                f"no common time span: {early} ends {(first[late] - last[early]) / 1e9:.6g} s "
                f"before {late} starts{few}{hint}",
            )
        )
        return
    if start > lo:
        late = max(first, key=lambda r: first[r])
        result.dropped.append(Span(lo, start, f"head trimmed: {late} starts last"))
    if hi > end:
        early = min(last, key=lambda r: last[r])
        result.dropped.append(Span(end, hi, f"tail trimmed: {early} ends first"))

    pieces = [(start, end)]
    if gap_ns is not None:
        gaps: list[tuple[int, int, str]] = []
        for p in prepared:
            if p.hold_only:  # a held state is silent between changes: never a gap
                continue
            t = p.epochs[epoch][0]
            i = np.flatnonzero(np.diff(t) > gap_ns)
            for a, b in zip(t[i].tolist(), t[i + 1].tolist(), strict=True):
                if b > start and a < end:
                    gaps.append((max(a, start), min(b, end), str(p.ref)))
        pieces = []
        cursor = start
        for a, b, ref in sorted(gaps):
            if a > cursor:
                pieces.append((cursor, a))
            if b > cursor:
                result.dropped.append(
                    Span(a, b, f"gap of {(b - a) / NS_PER_S:.3f} s in {ref} (> episode_gap_s)")
                )
                cursor = max(cursor, b)
        if cursor <= end:
            pieces.append((cursor, end))

    cache: dict[tuple[FieldRef, str], NDArray[Any]] = {}
    by_ref = {p.ref: p.epochs[epoch] for p in prepared}
    for a, b in pieces:
        grid = frame_times(a, b, mapping.fps)
        if grid.size < MIN_FRAMES:
            result.dropped.append(Span(a, b, f"shorter than {MIN_FRAMES} frames"))
            continue
        cache.clear()
        data: dict[str, NDArray[Any]] = {}
        for fname, feat in mapping.features.items():
            cols = []
            for dim in feat.dims:
                key = (dim.ref, dim.interp)
                if key not in cache:
                    t, v = by_ref[dim.ref]
                    cache[key] = resample(t, v, grid, dim.interp)
                where = f"{name}: {dim.ref} ({key_path('features', fname, dim.name)})"
                cols.append(_cast(cache[key], dim, where))
            data[fname] = np.stack(cols, axis=1).astype(feat.dtype, copy=False)
        result.episodes.append(
            AlignedEpisode(start_ns=a, end_ns=b, data=data, events_s={}, epoch=epoch)
        )


def _place_events(recording: Recording, mapping: Mapping, result: Alignment) -> None:
    """Per-frame event flags and exact event times (seconds from frame 0) for every episode.

    A time event (``kind = "time"``: stored times, maybe on another clock) whose every time falls
    outside every episode (while there are episodes) is a time-base mismatch, not a detail:
    :class:`MappingError` names the event, both time ranges and the mapping keys that fix it
    (``time_base``, ``offset_s``, ``unit``). Flags are edges of a mapped signal, on its clock:
    those outside are counted (a warning)."""
    problems: list[str] = []
    for spec in mapping.events:
        for name in spec.outputs:
            times = np.sort(np.asarray(recording.events.get(name, ()), dtype=np.int64))
            if name not in recording.events:
                result.warnings.append(
                    f"{recording.path}: the reader returned no times for event {name!r}"
                )
            inside = np.zeros(times.size, dtype=bool)
            for ep in result.episodes:
                n = ep.n_frames
                grid = frame_times(ep.start_ns, ep.end_ns, mapping.fps)[:n]
                lo = np.searchsorted(times, ep.start_ns, side="left")
                hi = np.searchsorted(times, ep.end_ns, side="right")
                t_in = times[lo:hi]
                inside[lo:hi] = True
                flags = np.zeros(n, dtype=bool)
                if t_in.size:
                    flags[_nearest_index(grid, t_in)] = True
                ep.data[EVENT_FEATURE_PREFIX + name] = flags
                ep.events_s[name] = ((t_in - ep.start_ns) / NS_PER_S).tolist()
            outside = int(times.size - np.count_nonzero(inside))
            if outside and outside == times.size and result.episodes and spec.kind == "time":
                problems.append(_all_outside(recording, spec, name, times, result.episodes))
            elif outside:
                result.events_outside[name] = outside
    if problems:
        raise MappingError(problems)


def _all_outside(
    recording: Recording,
    spec: EventSpec,
    name: str,
    times: NDArray[np.int64],
    episodes: list[AlignedEpisode],
) -> str:
    """The one-line error for an event whose every time lies outside every episode."""
    lo = min(e.start_ns for e in episodes) / NS_PER_S
    hi = max(e.end_ns for e in episodes) / NS_PER_S
    t0, t1 = float(times[0]) / NS_PER_S, float(times[-1]) / NS_PER_S
    key = key_path("events", spec.name)
    fix = (f'set {key}.time_base ("column" | "start" | "unix"; now "{spec.time_base}"), '
           f"{key}.offset_s (now {spec.offset_s:g}; {lo - t0:+.6f} s would move the first event "
           f"to the first frame) or {key}.unit to the time base the events are stored in")
    return (f"{recording.path}: [events] {name}: all {times.size} event(s) lie outside every "
            f"episode: events {t0:.6f} .. {t1:.6f} s, episodes {lo:.6f} .. {hi:.6f} s on the "
            f"recording's time base; {fix}")
