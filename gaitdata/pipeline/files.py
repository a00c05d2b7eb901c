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
    """Read the mapped fields of one source and align them: a pure function of (path, mapping)."""
    p = Path(path)
    fields, reader_events, own_flags = _requests(p, mapping)
    try:
        with phase("read"):
            reader = open_reader(p, msg_dir=msg_dir)
            try:
                rec = reader.read(fields, time=mapping.time, events=reader_events, salvage=salvage)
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
    bad_units = implausible_units(p, rec, mapping, reader_module(p))
    if bad_units:  # a unit that cannot be right: refuse rather than write wrong numbers
        raise MappingError(bad_units)
    mapped = set(mapping.field_refs())
    for ev in own_flags:
        ref = FieldRef(ev.topic, ev.field)
        s = rec.series[ref]
        rec.events[ev.name] = flag_edges(s.times(mapping.clock), s.values)
        if ref not in mapped:
            del rec.series[ref]
    unit_hints = [*_unit_hints(p, rec, mapping), *_rate_hints(p, rec, mapping)]
    with phase("align"):
        result = align(rec, mapping)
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
    path: Path, mapping: Mapping
) -> tuple[list[FieldRef], list[EventSpec], list[EventSpec]]:
    """What to ask the reader for: (fields, events it converts, flag events converted here).

    ROS messages carry no event table, so a ``kind = "flag"`` event on a ROS recording is read as
    one more field and its rising edges are found here, on the mapping's clock. The other readers
    convert their own events (see :class:`~gaitdata.recording.EventSpec`).
    """
    fields = mapping.field_refs()
    events = list(mapping.events)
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
            where.setdefault(f"[events] {ev.name}", []).append(key_path("events", ev.name))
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
            validate = getattr(reader, "validate", None)
            if validate is not None:
                fields, events, _ = _requests(p, mapping)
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
        infos.append(SourceInfo(path=str(p), format=fmt, sha256="", size_bytes=0))
    if source_problems:
        raise SourceError(source_problems + mapping_problems)
    if mapping_problems:
        raise MappingError(mapping_problems)
    return infos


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
