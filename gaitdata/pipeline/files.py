"""One source file: check it fits the mapping, read and align it, write its episodes.

Everything that talks to a reader (:mod:`gaitdata.sources`) is here:

    validate_sources     open every source, let its reader check the mapping; all problems of all
                         files in one error (the infos have no sha256 yet: :mod:`.hashing`)
    process_file         read the mapped fields of one source and align them -> FileResult
                         (episodes as numpy arrays): a pure function of (path, mapping)
    write_file_episodes  one source's episodes into a DatasetWriter (the dataset's own or, on a
                         cluster, a worker's part writer)

A reader's problem about a mapped field is suffixed with the mapping file and key path. A reader
exception that is not a :class:`GaitDataError` (a reader bug on a file it accepted) reaches the
user as one ``SourceError`` line; with ``GAITDATA_RAISE_READER_CRASHES=1`` in the environment it
propagates with its own type instead, so a fuzzer tells a crash from a clean refusal.
"""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gaitdata.align import AlignedEpisode, align, flag_edges
from gaitdata.errors import GaitDataError, MappingError, SourceError
from gaitdata.mapping import Mapping, key_path
from gaitdata.pipeline.groups import FileGroup, file_groups
from gaitdata.pipeline.hashing import sha256_path
from gaitdata.pipeline.summary import FileResult, SourceInfo
from gaitdata.plausibility import implausible_units, interpolated_gaps
from gaitdata.profiling import phase
from gaitdata.recording import EventSpec, FieldRef, Recording
from gaitdata.sources import open_reader, reader_module
from gaitdata.util import to_jsonable

RAISE_READER_CRASHES = "GAITDATA_RAISE_READER_CRASHES"

if TYPE_CHECKING:
    from gaitdata.lerobot import DatasetWriter

__all__ = [
    "RAISE_READER_CRASHES",
    "PathLike",
    "load_mapping",
    "place_event_times",
    "process_file",
    "read_recording",
    "validate_sources",
    "write_file_episodes",
]

PathLike = str | Path


def load_mapping(mapping: Mapping | PathLike | dict[str, Any]) -> Mapping:
    """A :class:`Mapping` from a Mapping, a TOML path or a dict (validated)."""
    if isinstance(mapping, Mapping):
        return mapping
    if isinstance(mapping, dict):
        return Mapping.from_dict(mapping)
    return Mapping.load(Path(mapping))


def read_recording(
    path: PathLike, *, msg_dir: PathLike | None = None, fields: Sequence[FieldRef] | None = None
) -> Recording:
    """Read a recording of any supported format into columns (every numeric field by default)."""
    reader = open_reader(path, msg_dir=msg_dir)
    try:
        return reader.read(list(fields) if fields is not None else None)
    finally:
        reader.close()


def process_file(
    path: PathLike, mapping: Mapping, *, msg_dir: PathLike | None = None, salvage: bool = False
) -> FileResult:
    """Read the mapped fields of one source (and of its ``[episode] files``) and align them: a
    pure function of (path, mapping)."""
    p = Path(path)
    rec: Recording | None = None
    for group in file_groups(p, mapping):
        part = _read_group(group, mapping, msg_dir=msg_dir, salvage=salvage)
        if rec is None:
            rec = part
        else:
            _merge(rec, part, group)
    assert rec is not None
    bad_units = implausible_units(p, rec, mapping, reader_module(p))
    if bad_units:  # a unit that cannot be right: refuse rather than write wrong numbers
        raise MappingError(bad_units)
    rec.warnings.extend(place_event_times(rec, mapping))
    unit_hints = [*_unit_hints(p, rec, mapping), *_rate_hints(p, rec, mapping)]
    with phase("align"):
        try:
            result = align(rec, mapping)
        except MappingError as err:
            raise MappingError(_annotate(err.problems, mapping)) from err
    spans = [(e.start_ns, e.end_ns) for e in result.episodes]
    unit_hints += interpolated_gaps(p, rec, mapping, spans)  # silent interpolation, said
    return FileResult(
        path=str(p),
        format=rec.format,
        episodes=result.episodes,
        dropped=result.dropped,
        warnings=[*rec.warnings, *result.warnings, *unit_hints],
        events_outside=result.events_outside,
        metadata=to_jsonable(rec.metadata),
    )


def _read_group(
    group: FileGroup, mapping: Mapping, *, msg_dir: PathLike | None, salvage: bool
) -> Recording:
    """Read one file of a trial: its fields and events (topics without the ``@name:`` prefix)."""
    p = group.path
    fields, reader_events, own_flags = _requests(p, group.fields, group.events)
    try:
        with phase("read"):
            reader = open_reader(p, msg_dir=msg_dir)
            try:
                rec = reader.read(fields, time=group.time(mapping), events=reader_events,
                                  salvage=salvage)
            finally:
                reader.close()
    except GaitDataError as err:
        annotated = type(err)(_annotate(err.problems, mapping))
        annotated.exit_code = err.exit_code
        raise annotated from err
    except Exception as err:  # a reader failing on a file it accepted: still one line for the user
        if os.environ.get(RAISE_READER_CRASHES) == "1":  # fuzzers / debugging: the real type
            raise
        raise SourceError(f"{p}: could not be read ({type(err).__name__}: {err})") from err
    mapped = set(group.fields)
    for ev in own_flags:
        ref = FieldRef(ev.topic, ev.field)
        s = rec.series[ref]
        rec.events[ev.name] = flag_edges(s.times(mapping.clock), s.values)
        if ref not in mapped:
            del rec.series[ref]
    return rec


def _merge(rec: Recording, part: Recording, group: FileGroup) -> None:
    """Add one ``[episode] files`` recording to the source's: its series under their mapped
    ``@name:topic`` references, its events, warnings and (under ``files``) its path."""
    for ref, series in part.series.items():
        rec.series[group.mapped(ref)] = series
    rec.events.update(part.events)
    rec.event_labels.update(part.event_labels)
    rec.warnings.extend(part.warnings)
    files = rec.metadata.setdefault("files", {})
    sha, size = sha256_path(group.path)
    files[group.name or ""] = {"path": str(group.path), "format": part.format, "sha256": sha,
                               "size_bytes": size}


_UNIX_MIN_S = 946_684_800
"""2000-01-01T00:00:00Z: a time base that starts earlier is not Unix time (it counts from the
start of the recording or from a device boot)."""


def place_event_times(rec: Recording, mapping: Mapping) -> list[str]:
    """Put every time event of ``rec`` on the recording's time base and split labelled ones.

    Per ``[events]`` entry of ``kind = "time"`` (see :class:`~gaitdata.recording.EventSpec`):
    ``time_base = "start"`` adds the recording's first sample time (the earliest first stamp of
    the mapped series on the mapping's clock), ``"unix"`` checks that both the events and the
    recording are on Unix time, then ``offset_s`` is added. An entry with ``split_by`` becomes one
    event per ``labels`` name (its times where the label matches; ``"none"`` drops them).
    Changes ``rec.events`` in place; returns notes for the ingest summary. Raises
    :class:`MappingError` for a base that cannot fit and for labels the mapping does not name.
    """
    import numpy as np

    problems: list[str] = []
    notes: list[str] = []
    firsts = [int(s.times(mapping.clock)[0]) for s in rec.series.values() if len(s.t_log_ns)]
    start_ns = min(firsts) if firsts else 0
    for spec in mapping.events:
        key = key_path("events", spec.name)
        if spec.kind != "time" or spec.name not in rec.events:
            continue
        t = np.asarray(rec.events[spec.name], dtype=np.int64)
        labels = rec.event_labels.get(spec.name)
        if spec.time_base == "start":
            t = t + np.int64(start_ns)
            if spec.offset_s == 0.0 and start_ns:
                notes.append(f"{rec.path}: [events] {spec.name}: times counted from the "
                             f"recording's start, {start_ns / 1e9:.6f} s on its time base "
                             f"({key}.time_base = \"start\")")
        elif spec.time_base == "unix":
            if start_ns < _UNIX_MIN_S * 1_000_000_000:
                problems.append(
                    f"{rec.path}: [events] {spec.name}: {key}.time_base = \"unix\", but the "
                    f"recording's time base starts at {start_ns / 1e9:.6f} s, not at a Unix time; "
                    'use time_base = "start" if the events count from the recording\'s start, '
                    "or offset_s"
                )
                continue
            if t.size and int(t.min()) < _UNIX_MIN_S * 1_000_000_000:
                problems.append(
                    f"{rec.path}: [events] {spec.name}: {key}.time_base = \"unix\", but the "
                    f"event times start at {t.min() / 1e9:.6f} s, not a Unix time; use "
                    'time_base = "start" or "column"'
                )
                continue
        if spec.offset_s:
            t = t + np.int64(round(spec.offset_s * 1e9))
        if spec.split_by is None:
            rec.events[spec.name] = t
            continue
        del rec.events[spec.name]
        if labels is None or len(labels) != len(t):
            problems.append(
                f"{rec.path}: [events] {spec.name}: the {rec.format} reader gave no label per "
                f"event for split_by = {spec.split_by!r}; remove {key}.split_by and map one "
                "event field per side"
            )
            continue
        names = dict(spec.labels)
        lab = np.asarray(labels).astype(str)
        seen, counts = np.unique(lab, return_counts=True)
        unknown = [f"{v!r} ({c}x)" for v, c in zip(seen.tolist(), counts.tolist(), strict=True)
                   if v not in names]
        if unknown:
            have = ", ".join(f"{v!r} ({c}x)" for v, c in
                             zip(seen.tolist(), counts.tolist(), strict=True))
            problems.append(
                f"{rec.path}: [events] {spec.name}: {spec.split_by} holds label(s) "
                f"{', '.join(unknown)} that {key}.labels does not name (labels in the file: "
                f'{have}); add each to labels (or map it to "none" to drop those events)'
            )
            continue
        for out in spec.outputs:
            sel = np.isin(lab, [k for k, v in names.items() if v == out])
            rec.events[out] = np.sort(t[sel])
    if problems:
        raise MappingError(problems)
    return notes


def _unit_hints(path: Path, rec: Recording, mapping: Mapping) -> list[str]:
    """One warning per mapped dimension without ``unit`` whose field states one in the file."""
    out = []
    for feat in mapping.features.values():
        for dim in feat.dims:
            s = rec.series.get(dim.ref)
            if dim.unit is None and s is not None and s.unit:
                out.append(
                    f"{path}: {key_path('features', feat.name, dim.name)}: the file gives unit "
                    f"{s.unit!r} for {dim.ref}, the mapping none; add unit = \"{s.unit}\" "
                    "to record it in the dataset"
                )
    return out


_SPARSE_FACTOR = 20
"""A linearly interpolated field sampled this many times below fps is suspicious (time unit)."""


def _rate_hints(path: Path, rec: Recording, mapping: Mapping) -> list[str]:
    """MATLAB / table files (time units declared in ``[time]`` or guessed from names): a warning
    per interpolated (``linear``) dimension whose median sample rate is more than
    :data:`_SPARSE_FACTOR` times below ``fps``, usually a time base read in the wrong unit
    (milliseconds read as seconds stretch a 500 Hz log to 0.5 Hz)."""
    import numpy as np

    if reader_module(path) not in ("matlab", "table"):  # clocks the file states itself
        return []
    out = []
    for feat in mapping.features.values():
        for dim in feat.dims:
            s = rec.series.get(dim.ref)
            if dim.interp != "linear" or s is None or len(s.t_log_ns) < 3:
                continue
            step_ns = float(np.median(np.diff(s.times(mapping.clock))))
            if step_ns <= 0 or 1e9 / step_ns * _SPARSE_FACTOR >= mapping.fps:
                continue
            out.append(
                f"{path}: {key_path('features', feat.name, dim.name)}: {dim.ref} is sampled at "
                f"{1e9 / step_ns:.4g} Hz, {mapping.fps / (1e9 / step_ns):.0f}× below fps "
                f"{mapping.fps}: check the [time] unit (ms read as s stretches time 1000×)"
            )
    return out


def _requests(
    path: Path, fields: list[FieldRef], events: list[EventSpec]
) -> tuple[list[FieldRef], list[EventSpec], list[EventSpec]]:
    """What to ask the reader of ``path`` for: (fields, events it converts, flag events converted
    here).

    ROS messages carry no event table, so a ``kind = "flag"`` event on a ROS recording is read as
    one more field and its rising edges are found here, on the mapping's clock. The other readers
    convert their own events (see :class:`~gaitdata.recording.EventSpec`).
    """
    if reader_module(path) != "ros":
        return fields, events, []
    own = [e for e in events if e.kind == "flag"]
    extra = [FieldRef(e.topic, e.field) for e in own]
    return list(dict.fromkeys([*fields, *extra])), [e for e in events if e.kind != "flag"], own


def _mapping_key_paths(
    mapping: Mapping, *, events: bool
) -> list[tuple[re.Pattern[str], str]]:
    """Per mapped ``topic:field`` (of the features and ``[time]``, or of the ``[events]``), a
    pattern finding it in a reader's problem line and the mapping key paths that name it
    (``features."observation.state".knee``, ``events.hs``)."""
    where: dict[str, list[str]] = {}

    def add(topic: str, fld: str, path: str, key: str | None = None) -> None:
        needle = f"{topic}:{fld}" if topic else fld  # tables have one stream: the bare column
        where.setdefault(needle, []).append(path)
        if key is not None:  # ROS readers say "topic:field (key 'knee')"
            where.setdefault(f"{needle} (key {key!r})", []).append(path)

    if events:
        for ev in mapping.events:
            add(ev.topic, ev.field, key_path("events", ev.name))
            for name in dict.fromkeys([ev.name, *ev.outputs]):
                where.setdefault(f"[events] {name}", []).append(key_path("events", ev.name))
    else:
        for feat in mapping.features.values():
            for dim in feat.dims:
                add(dim.ref.topic, dim.ref.field, key_path("features", feat.name, dim.name),
                    dim.ref.key)
        if mapping.time is not None:
            where.setdefault("[time]", []).append("time")
    # longest first, so "t:position[1]" wins over "t:position"; the needle must stand alone
    return [
        (re.compile(r"(?:^|[\s(])" + re.escape(needle) + r"(?=$|[\s:;,()])"), ", ".join(paths))
        for needle, paths in sorted(where.items(), key=lambda kv: -len(kv[0]))
    ]


def _annotate(problems: list[str], mapping: Mapping) -> list[str]:
    """Each reader problem about a mapped field, suffixed with the mapping file and key path
    (a problem of an ``[events]`` entry is matched against the events only)."""
    feature_keys = _mapping_key_paths(mapping, events=False)
    event_keys = _mapping_key_paths(mapping, events=True)
    src = mapping.source if mapping.source is not None else "mapping"
    out = []
    for line in problems:
        keys = event_keys if "[events] " in line else [*feature_keys, *event_keys]
        for pattern, paths in keys:
            if pattern.search(line):
                line = f"{line} [{src}: {paths}]"
                break
        out.append(line)
    return out


def validate_sources(
    sources: Sequence[Path], mapping: Mapping, msg_dir: PathLike | None
) -> list[SourceInfo]:
    """Open every source, let its reader check the mapping. All problems at once. (The returned
    infos have no sha256 yet: :func:`~gaitdata.pipeline.hashing.hash_sources`.)"""
    source_problems: list[str] = []
    mapping_problems: list[str] = []
    infos: list[SourceInfo] = []
    seen: dict[Path, Path] = {}
    for p in sources:
        key = p.resolve()
        if key in seen:
            source_problems.append(f"{p}: listed twice (also as {seen[key]}); list it once")
            continue
        seen[key] = p
        if not p.exists():
            source_problems.append(f"{p}: no such file or folder")
            continue
        try:
            fmt = reader_module(p)
            reader = open_reader(p, msg_dir=msg_dir)
        except GaitDataError as err:
            source_problems.extend(err.problems)
            continue
        try:
            groups = file_groups(p, mapping)
            validate = getattr(reader, "validate", None)
            if validate is not None:
                fields, events, _ = _requests(p, groups[0].fields, groups[0].events)
                validate(fields, time=mapping.time, events=events)
            fmt = getattr(reader, "format", fmt)
        except MappingError as err:
            mapping_problems.extend(_annotate(err.problems, mapping))
            continue
        except GaitDataError as err:
            source_problems.extend(_annotate(err.problems, mapping))
            continue
        finally:
            reader.close()
        for group in groups[1:]:
            _validate_companion(group, mapping, msg_dir, source_problems, mapping_problems)
        infos.append(SourceInfo(path=str(p), format=fmt, sha256="", size_bytes=0))
    if source_problems:
        raise SourceError(source_problems + mapping_problems)
    if mapping_problems:
        raise MappingError(mapping_problems)
    return infos


def _validate_companion(
    group: FileGroup,
    mapping: Mapping,
    msg_dir: PathLike | None,
    source_problems: list[str],
    mapping_problems: list[str],
) -> None:
    """Check one ``[episode] files`` file of a source: it exists and its reader accepts the
    fields and events the mapping takes from it."""
    if not group.path.exists():
        source_problems.append(
            f"{group.path}: no such file, the [episode] files entry {group.name!r} of "
            f"{group.source} ({key_path('episode', 'files', group.name or '')}); every source "
            "needs its own"
        )
        return
    try:
        reader = open_reader(group.path, msg_dir=msg_dir)
    except GaitDataError as err:
        source_problems.extend(err.problems)
        return
    try:
        validate = getattr(reader, "validate", None)
        if validate is not None:
            fields, events, _ = _requests(group.path, group.fields, group.events)
            validate(fields, time=group.time(mapping), events=events)
    except MappingError as err:
        mapping_problems.extend(_annotate(err.problems, mapping))
    except GaitDataError as err:
        source_problems.extend(_annotate(err.problems, mapping))
    finally:
        reader.close()


def _episode_metadata(
    res: FileResult, ep: AlignedEpisode, info: SourceInfo, mapping: Mapping
) -> dict[str, Any]:
    meta: dict[str, Any] = dict(res.metadata)
    meta.update(
        {
            "source": info.path,
            "source_sha256": info.sha256,
            "format": res.format,
            "clock": mapping.clock if res.format in ("ros1", "ros2", "mcap") else "file",
            "start_ns": ep.start_ns,
            "span_ns": [ep.start_ns, ep.end_ns],
            "clock_epoch": ep.epoch,
            "events": ep.events_s,
        }
    )
    return meta


def write_file_episodes(
    writer: DatasetWriter, res: FileResult, info: SourceInfo, *, mapping: Mapping, task: str
) -> int:
    """Write one source's episodes into ``writer`` — the dataset's own, or (cluster ingest) a
    worker's part writer of one data file in the staging folder. Returns the frames written."""
    frames = 0
    for ep in res.episodes:
        writer.add_episode(ep.data, task=task, metadata=_episode_metadata(res, ep, info, mapping))
        frames += ep.n_frames
    return frames
