"""Recordings + a mapping -> one LeRobot v3.0 dataset (``gait ingest``).

The pipeline, in three passes::

    validate   mapping file; the output folder is free (or, with append, holds a dataset with the
               same fps and features); every source exists, is listed once, opens, and — when its
               reader offers ``validate(fields, *, time, events)`` — fits the mapping: all problems
               of all files in one error. (A reader without ``validate`` checks the mapping at the
               start of ``read``, before it decodes any data.)
    read+align one source at a time -> FileResult (episodes as numpy arrays): a pure function of
               (path, mapping), run in a process pool when workers > 1
    write      episode by episode into one DatasetWriter; leaving the writer without an error
               renames the finished dataset into place, any error leaves no dataset behind

Memory holds at most ``workers`` decoded files at a time, whatever the number of sources.
"""

from __future__ import annotations

import contextlib
import hashlib
import itertools
import re
import sys
import threading
import time
from collections import deque
from collections.abc import Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gaitdata.align import AlignedEpisode, Span, align, flag_edges
from gaitdata.errors import ConfigError, GaitDataError, MappingError, SourceError
from gaitdata.mapping import DEFAULT_COLUMNS, EVENT_FEATURE_PREFIX, Mapping, key_path
from gaitdata.plausibility import implausible_units, interpolated_gaps
from gaitdata.profiling import phase, profiling
from gaitdata.recording import EventSpec, FieldRef, Recording
from gaitdata.sources import open_reader, reader_module
from gaitdata.util import to_jsonable

if TYPE_CHECKING:
    from gaitdata.lerobot import Dataset, DatasetWriter, Feature

__all__ = [
    "FileResult",
    "IngestSummary",
    "SourceInfo",
    "ingest",
    "ingest_with_summary",
    "load_mapping",
    "process_file",
    "read_recording",
    "write_file_episodes",
]

PathLike = str | Path


# ---------------------------------------------------------------------- results
@dataclass(frozen=True)
class SourceInfo:
    """One input recording as stored in ``meta/gaitdata.json``."""

    path: str
    format: str
    sha256: str
    size_bytes: int

    def to_dict(self) -> dict[str, Any]:
        return {
            "path": self.path,
            "format": self.format,
            "sha256": self.sha256,
            "size_bytes": self.size_bytes,
        }


@dataclass
class FileResult:
    """What reading and aligning one source produced (returned by :func:`process_file`)."""

    path: str
    format: str
    episodes: list[AlignedEpisode]
    dropped: list[Span] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    events_outside: dict[str, int] = field(default_factory=dict)
    metadata: dict[str, Any] = field(default_factory=dict)


@dataclass
class IngestSummary:
    """The closing summary of an ingest: what went in, what came out, what was left out."""

    out: str
    appended: bool
    files: list[dict[str, Any]] = field(default_factory=list)
    episodes: int = 0
    frames: int = 0
    total_episodes: int = 0
    total_frames: int = 0
    dropped: list[dict[str, Any]] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    elapsed_s: float = 0.0
    #: with ``profile=True``: seconds and entries per phase (:mod:`gaitdata.profiling`)
    profile: dict[str, dict[str, float]] | None = None
    skipped: list[dict[str, Any]] = field(default_factory=list)
    """Bad-input files left out (``skip_bad``): ``{"path", "error": [lines]}``."""

    def to_dict(self) -> dict[str, Any]:
        extra = {"profile": self.profile} if self.profile is not None else {}
        return {
            **extra,
            "out": self.out,
            "appended": self.appended,
            "episodes": self.episodes,
            "frames": self.frames,
            "total_episodes": self.total_episodes,
            "total_frames": self.total_frames,
            "files": self.files,
            "dropped": self.dropped,
            "warnings": self.warnings,
            "skipped": self.skipped,
            "elapsed_s": self.elapsed_s,
        }

    def lines(self, max_items: int = 20) -> list[str]:
        """The human-readable summary, one line each (at most ``max_items`` spans / warnings)."""
        verb = "appended to" if self.appended else "wrote"
        out = [
            f"{verb} {self.out}: {self.episodes} episode(s), {self.frames} frame(s) from "
            f"{len(self.files)} file(s) in {self.elapsed_s:.2f} s"
        ]
        if self.appended:
            out.append(
                f"dataset now holds {self.total_episodes} episode(s), {self.total_frames} frame(s)"
            )
        for f in self.files:
            out.append(
                f"  {f['path']} [{f['format']}]: {f['episodes']} episode(s), {f['frames']} frame(s)"
            )
        if self.dropped:
            total = sum(d["duration_s"] for d in self.dropped)
            out.append(f"dropped or trimmed: {len(self.dropped)} span(s), {total:.3f} s in all")
            for d in self.dropped[:max_items]:
                out.append(f"  {d['file']}: {d['duration_s']:.3f} s: {d['reason']}")
            if len(self.dropped) > max_items:
                out.append(f"  ... and {len(self.dropped) - max_items} more (all in --json)")
        if self.skipped:
            out.append(f"skipped (bad input): {len(self.skipped)} file(s)")
            out.extend(f"  {s['path']}: {s['error'][0]}" for s in self.skipped[:max_items])
        if self.warnings:
            out.append(f"warnings: {len(self.warnings)}")
            out.extend(f"  {w}" for w in self.warnings[:max_items])
            if len(self.warnings) > max_items:
                out.append(f"  ... and {len(self.warnings) - max_items} more (all in --json)")
        if self.profile is not None:
            out.append(f"profile (wall clock, {self.elapsed_s:.3f} s in all; nested phases "
                       "count in their parent too):")
            width = max((len(k) for k in self.profile), default=5)
            for name, p in self.profile.items():
                share = 100.0 * p["seconds"] / self.elapsed_s if self.elapsed_s else 0.0
                out.append(f"  {name:<{width}} {p['seconds']:8.3f} s {share:5.1f} %  "
                           f"({int(p['calls'])}x)")
        return out


# ---------------------------------------------------------------------- helpers
def load_mapping(mapping: Mapping | PathLike | dict[str, Any]) -> Mapping:
    """A :class:`Mapping` from a Mapping, a TOML path or a dict (validated)."""
    if isinstance(mapping, Mapping):
        return mapping
    if isinstance(mapping, dict):
        return Mapping.from_dict(mapping)
    return Mapping.load(Path(mapping))


def _sha256(path: Path) -> tuple[str, int]:
    """sha256 and size of a file, or of a folder (its files in sorted order, names included)."""
    h = hashlib.sha256()
    size = 0
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    for f in files:
        if path.is_dir():
            h.update(f.relative_to(path).as_posix().encode() + b"\0")
        with f.open("rb") as fh:
            while chunk := fh.read(1 << 20):
                h.update(chunk)
                size += len(chunk)
    return h.hexdigest(), size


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


def _process_for_pool(
    path: str, mapping: Mapping, msg_dir: str | None, salvage: bool
) -> FileResult:
    return process_file(path, mapping, msg_dir=msg_dir, salvage=salvage)


def _regroup(err: GaitDataError) -> GaitDataError:
    """An error that crossed a process boundary, with its one-line problems restored."""
    problems = [line for p in err.problems for line in p.split("\n")]
    new = type(err)(problems)
    new.__cause__ = err
    return new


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


def _warm_up_imports() -> None:
    """Import the dataset writer (pyarrow, pandas: ~0.5 s of module code) in a thread while the
    sources are validated and the first one is read (which mostly runs outside the GIL)."""
    import importlib

    if "gaitdata.lerobot" not in sys.modules:
        threading.Thread(
            target=importlib.import_module, args=("gaitdata.lerobot",), daemon=True
        ).start()


def _hash_sources(
    infos: list[SourceInfo], stop: threading.Event
) -> Future[list[SourceInfo]]:
    """The infos with sha256 and size, computed by a worker thread (hashlib and file reads release
    the GIL: the sources are hashed while the first one is read). ``stop`` ends it early."""
    import concurrent.futures
    import contextvars
    import dataclasses

    def work() -> list[SourceInfo]:
        out = []
        with phase("hash sources (worker thread)"):
            for info in infos:
                if stop.is_set():
                    break
                sha, size = _sha256(Path(info.path))
                out.append(dataclasses.replace(info, sha256=sha, size_bytes=size))
        return out

    pool = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="gaitdata-hash")
    try:
        return pool.submit(contextvars.copy_context().run, work)
    finally:
        pool.shutdown(wait=False)


def _validate_sources(
    sources: Sequence[Path], mapping: Mapping, msg_dir: PathLike | None
) -> list[SourceInfo]:
    """Open every source, let its reader check the mapping. All problems at once. (The returned
    infos have no sha256 yet: :func:`_hash_sources`.)"""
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


def _features(mapping: Mapping) -> dict[str, Feature]:
    from gaitdata.lerobot import Feature

    feats: dict[str, Feature] = {}
    for name, spec in mapping.features.items():
        extra: dict[str, Any] = {
            "unit": spec.units,
            "source": [str(d.ref) for d in spec.dims],
            "interp": [d.interp for d in spec.dims],
        }
        feats[name] = Feature(dtype=spec.dtype, shape=spec.shape, names=spec.names, extra=extra)
    for ev in mapping.events:
        feats[EVENT_FEATURE_PREFIX + ev.name] = Feature(
            dtype="bool",
            shape=(1,),
            names=[ev.name],
            extra={"event": ev.name, "source": f"{ev.topic}:{ev.field}", "kind": ev.kind},
        )
    return feats


def _check_append_target(out: Path, mapping: Mapping, features: dict[str, Feature]) -> None:
    """An existing dataset must have the mapping's fps and features (names, dtypes, shapes)."""
    from gaitdata.lerobot import Dataset

    ds = Dataset.open(out)
    problems: list[str] = []
    if ds.fps != mapping.fps:
        problems.append(f"{out}: the dataset runs at {ds.fps} fps, the mapping at {mapping.fps}")
    have = {k: v for k, v in ds.features.items() if k not in DEFAULT_COLUMNS}
    for name, feat in features.items():
        old = have.get(name)
        if old is None:
            problems.append(f"{out}: the dataset has no feature {name!r}; the mapping adds it")
            continue
        if old.get("dtype") != feat.dtype or tuple(old.get("shape", ())) != tuple(feat.shape):
            problems.append(
                f"{out}: feature {name!r} is {old.get('dtype')} {list(old.get('shape', ()))} in "
                f"the dataset but {feat.dtype} {list(feat.shape)} in the mapping"
            )
        elif old.get("names") is not None and list(old["names"]) != list(feat.names or []):
            problems.append(
                f"{out}: feature {name!r} has dimensions {list(old['names'])} in the dataset but "
                f"{list(feat.names or [])} in the mapping"
            )
    for name in have:
        if name not in features:
            problems.append(f"{out}: the dataset has feature {name!r}, which the mapping lacks")
    if problems:
        raise MappingError([*problems, f"{out}: append with the mapping the dataset was made with"])


def _results(
    sources: Sequence[SourceInfo],
    mapping: Mapping,
    msg_dir: PathLike | None,
    salvage: bool,
    workers: int,
) -> Iterator[FileResult]:
    """FileResults in source order; at most ``workers`` files decoded at any time."""
    if workers <= 1 or len(sources) <= 1:
        for s in sources:
            yield process_file(s.path, mapping, msg_dir=msg_dir, salvage=salvage)
        return
    import multiprocessing

    ctx = multiprocessing.get_context("spawn")
    md = str(msg_dir) if msg_dir is not None else None
    workers = min(workers, len(sources))
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        todo = iter(sources)
        pending: deque[Future[FileResult]] = deque()
        try:
            for s in todo:
                pending.append(pool.submit(_process_for_pool, s.path, mapping, md, salvage))
                if len(pending) >= workers:
                    break
            while pending:
                fut = pending.popleft()
                try:
                    res = fut.result()
                except GaitDataError as err:
                    raise _regroup(err) from err
                nxt = next(todo, None)
                if nxt is not None:
                    pending.append(pool.submit(_process_for_pool, nxt.path, mapping, md, salvage))
                yield res
        finally:
            for fut in pending:
                fut.cancel()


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


# ---------------------------------------------------------------------- the entry points
def ingest_with_summary(
    sources: Sequence[PathLike] | PathLike,
    *,
    mapping: Mapping | PathLike | dict[str, Any],
    out: PathLike,
    append: bool = False,
    msg_dir: PathLike | None = None,
    workers: int = 1,
    salvage: bool = False,
    progress: bool = True,
    profile: bool = False,
    cluster: str | Any | None = None,
    skip_bad: bool = False,
) -> tuple[Dataset, IngestSummary]:
    """Ingest ``sources`` into the dataset at ``out``; returns the opened dataset and the summary.

    ``mapping``: a :class:`Mapping`, a TOML path or a dict. ``append``: add episodes to an
    existing dataset at ``out`` (created when absent); otherwise ``out`` must not exist.
    ``workers``: read and align that many files in parallel processes. ``salvage``: let readers
    keep every complete chunk / committed row of a damaged file (what was lost is in the
    warnings). ``profile``: time the phases (open, hash, read raw bytes, decode, sort, align,
    write, finalise) into ``summary.profile`` (:mod:`gaitdata.profiling`; this process only).
    ``cluster``: ``"local:N"``, ``"tcp://HOST:PORT"`` or a ``distributed.Client``:
    read, align and write the files on that dask cluster (:mod:`gaitdata.cluster`; workers need
    the output folder on a shared file system; ``workers`` is then unused). ``skip_bad`` (with
    ``cluster``): leave a bad-input file out and list it in ``summary.skipped`` instead of failing.

    Raises :class:`MappingError` / :class:`SourceError` / :class:`ConfigError` with one line per
    problem; nothing is written then, and an existing dataset is never damaged.
    """
    kwargs: dict[str, Any] = {
        "mapping": mapping, "out": out, "append": append, "msg_dir": msg_dir,
        "workers": workers, "salvage": salvage, "progress": progress,
        "cluster": cluster, "skip_bad": skip_bad,
    }
    if not profile:
        return _ingest(sources, **kwargs)
    with profiling() as prof:
        ds, summary = _ingest(sources, **kwargs)
    summary.profile = prof.to_dict()
    return ds, summary


def _ingest(
    sources: Sequence[PathLike] | PathLike,
    *,
    mapping: Mapping | PathLike | dict[str, Any],
    out: PathLike,
    append: bool,
    msg_dir: PathLike | None,
    workers: int,
    salvage: bool,
    progress: bool,
    cluster: str | Any | None,
    skip_bad: bool,
) -> tuple[Dataset, IngestSummary]:
    t_start = time.perf_counter()
    _warm_up_imports()
    if isinstance(sources, str | Path):
        sources = [sources]
    paths = [Path(s) for s in sources]
    if not paths:
        raise ConfigError("no source recordings given; pass one or more files or bag folders")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigError(f"workers: {workers!r} is not a positive integer")
    if skip_bad and cluster is None:
        raise ConfigError("skip_bad (--skip-bad) goes with cluster (--cluster)")
    if isinstance(cluster, str):
        from gaitdata.cluster import parse_cluster

        parse_cluster(cluster)
    m = load_mapping(mapping)
    out_p = Path(out)
    exists = out_p.exists()
    if exists and not out_p.is_dir():
        raise ConfigError(
            f"{out_p}: is a file, not a dataset folder; choose a new output folder for --out"
        )
    if exists and not append:
        raise ConfigError(
            f"{out_p}: already exists; pass append=True to add episodes to it, "
            "or choose a new output folder"
        )
    if exists and not (out_p / "meta" / "info.json").is_file():
        what = "an empty folder" if not any(out_p.iterdir()) else "a folder"
        raise ConfigError(
            f"{out_p}: {what} without a dataset (no meta/info.json); --append adds to a dataset "
            "written by gait ingest: for a new dataset give --out a path that does not exist yet"
        )
    if exists:
        _check_append_target(out_p, m, _features(m))
    with phase("validate sources"):
        unhashed = _validate_sources(paths, m, msg_dir)
    stop_hashing = threading.Event()
    # a cluster ingest hashes each file on the worker that reads it (gaitdata.cluster)
    hashing = _hash_sources(unhashed, stop_hashing) if cluster is None else None

    task = m.task_for(paths[0])
    summary = IngestSummary(out=str(out_p), appended=exists)
    from tqdm import tqdm

    bar = tqdm(
        total=len(unhashed),
        desc="ingest",
        unit="file",
        file=sys.stderr,
        disable=not progress or not sys.stderr.isatty(),
        leave=False,
    )
    try:
        # the first file is read and aligned while the sources are hashed; the writer (whose
        # provenance lists every source's sha256) starts once both are done
        if hashing is not None:
            results = _results(unhashed, m, msg_dir, salvage, workers)
            first = next(results)
            with phase("hash sources (wait)"):
                infos = hashing.result()
        else:
            infos = unhashed
        from gaitdata.lerobot import DatasetWriter

        gaitdata_meta: dict[str, Any] = {
            "mapping": m.to_dict(),
            "mapping_file": m.source,
            "sources": [i.to_dict() for i in infos],
        }
        with DatasetWriter(
            out_p,
            fps=m.fps,
            features=_features(m),
            robot_type=m.robot_type,
            mode="append" if exists else "create",
            gaitdata_meta=gaitdata_meta,
        ) as writer:
            summary.warnings.extend(getattr(writer, "stale_removed", []))
            why_empty: list[str] = []  # per file without episodes: why
            if hashing is None:
                why_empty = _ingest_on_cluster(
                    cluster, writer, infos, m, task, summary, bar, msg_dir, salvage, skip_bad,
                    announce=progress,
                )
            else:
                every = itertools.chain([first], results)
                for info, res in zip(infos, every, strict=True):
                    with phase("write episodes"):
                        frames = write_file_episodes(writer, res, info, mapping=m, task=task)
                    why_empty.extend(_account(summary, info, res, frames))
                    bar.update(1)
                    bar.set_postfix(episodes=summary.episodes, frames=summary.frames)
                    res.episodes.clear()  # free the arrays before the next file arrives
            if summary.episodes == 0:
                raise SourceError(
                    [
                        "no frames to write: no source gave a common time span of the mapped "
                        "fields; nothing was written",
                        *why_empty,
                    ]
                )
            with phase("finalise dataset"):
                writer.close()
    except OSError as err:  # disk full, permissions: the writer has already cleaned up
        raise ConfigError(
            f"{out_p}: cannot write the dataset ({err.strerror or err}); nothing was written"
        ) from err
    finally:
        stop_hashing.set()  # an error before the hashes were needed: do not hash the rest
        bar.close()
    from gaitdata.lerobot import Dataset

    with phase("open the result"):
        ds = Dataset.open(out_p)
    summary.total_episodes = int(ds.num_episodes)
    summary.total_frames = int(ds.num_frames)
    summary.elapsed_s = time.perf_counter() - t_start
    return ds, summary


def _ingest_on_cluster(
    cluster: str | Any,
    writer: DatasetWriter,
    infos: Sequence[SourceInfo],
    mapping: Mapping,
    task: str,
    summary: IngestSummary,
    bar: Any,
    msg_dir: PathLike | None,
    salvage: bool,
    skip_bad: bool,
    *,
    announce: bool,
) -> list[str]:
    """The per-file loop on a dask cluster (:mod:`gaitdata.cluster`); returns why files gave no
    episodes, as the local loop."""
    import functools

    from gaitdata import cluster as dc

    md = str(Path(msg_dir).resolve()) if msg_dir is not None else None
    jobs = [dc.FileJob(i, i.path, str(Path(i.path).resolve())) for i in infos]
    why_empty: list[str] = []

    done: list[SourceInfo] = []

    def on_file(info: SourceInfo, res: FileResult, frames: int) -> None:
        done.append(info)
        why_empty.extend(_account(summary, info, res, frames))
        bar.update(1)
        bar.set_postfix(episodes=summary.episodes, frames=summary.frames)

    def on_bad(info: SourceInfo, err: GaitDataError) -> None:
        summary.skipped.append({"path": info.path, "error": list(err.problems)})
        bar.update(1)

    with dc.connect(cluster, announce=announce) as session:
        dc.check_shared_folder(session, writer.staging, [j.path for j in jobs])
        dc.ingest_files(
            session,
            writer,
            jobs,
            task=task,
            process=functools.partial(process_file, mapping=mapping, msg_dir=md, salvage=salvage),
            write_episodes=functools.partial(write_file_episodes, mapping=mapping, task=task),
            on_file=on_file,
            on_bad=on_bad if skip_bad else None,
            finish_info=_hashed,
        )
    writer.set_meta("sources", [i.to_dict() for i in done])  # hashed on the workers
    if summary.skipped:
        writer.set_meta("skipped", summary.skipped)
    return why_empty


def _hashed(info: SourceInfo, path: str) -> SourceInfo:
    """``info`` with the sha256 and size of the source at ``path`` (on a cluster worker)."""
    sha, size = _sha256(Path(path))
    return SourceInfo(path=info.path, format=info.format, sha256=sha, size_bytes=size)


def _account(
    summary: IngestSummary, info: SourceInfo, res: FileResult, frames: int
) -> list[str]:
    """Add one file's result to the summary; returns why it gave no episodes (empty if it did)."""
    why_none: list[str] = []
    if not res.episodes:
        why = [d.reason for d in res.dropped] + [w for w in res.warnings if "no episodes" in w]
        why_none = [f"{info.path}: {r}" for r in why or ["no common time span"]]
        summary.warnings.append(
            f"{info.path}: gave no episodes ({'; '.join(why) or 'no common time span'})"
        )
    summary.files.append(
        {
            "path": info.path,
            "format": res.format,
            "sha256": info.sha256,
            "size_bytes": info.size_bytes,
            "episodes": len(res.episodes),
            "frames": frames,
        }
    )
    summary.episodes += len(res.episodes)
    summary.frames += frames
    for d in res.dropped:
        summary.dropped.append({"file": info.path, **d.to_dict()})
    summary.warnings.extend(res.warnings)
    for name, n in res.events_outside.items():
        summary.warnings.append(f"{info.path}: {n} {name!r} event(s) outside every episode")
    return why_none


def ingest(
    sources: Sequence[PathLike] | PathLike,
    *,
    mapping: Mapping | PathLike | dict[str, Any],
    out: PathLike,
    append: bool = False,
    msg_dir: PathLike | None = None,
    workers: int = 1,
    salvage: bool = False,
    progress: bool = True,
    profile: bool = False,
    cluster: str | Any | None = None,
    skip_bad: bool = False,
) -> Dataset:
    """Ingest ``sources`` through ``mapping`` into the LeRobot v3.0 dataset at ``out``.

    Same arguments as :func:`ingest_with_summary`; the summary is attached as ``dataset.summary``.
    """
    ds, summary = ingest_with_summary(
        sources,
        mapping=mapping,
        out=out,
        append=append,
        msg_dir=msg_dir,
        workers=workers,
        salvage=salvage,
        progress=progress,
        profile=profile,
        cluster=cluster,
        skip_bad=skip_bad,
    )
    with contextlib.suppress(AttributeError):  # a slotted Dataset: use ingest_with_summary
        ds.summary = summary  # type: ignore[attr-defined]
    return ds
