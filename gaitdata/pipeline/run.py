"""The entry points: :func:`ingest` and :func:`ingest_with_summary` (the passes: see
:mod:`gaitdata.pipeline`)."""

from __future__ import annotations

import contextlib
import itertools
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gaitdata.errors import ConfigError, MappingError, SourceError
from gaitdata.mapping import DEFAULT_COLUMNS, EVENT_FEATURE_PREFIX, Mapping
from gaitdata.pipeline.files import PathLike, load_mapping, validate_sources
from gaitdata.pipeline.hashing import hash_sources
from gaitdata.pipeline.local import process_files, write_files
from gaitdata.pipeline.summary import IngestSummary, SourceInfo
from gaitdata.profiling import phase, profiling

if TYPE_CHECKING:
    from gaitdata.lerobot import Dataset, Feature

__all__ = ["ingest", "ingest_with_summary"]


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
    allow_duplicate: bool = False,
) -> tuple[Dataset, IngestSummary]:
    """Ingest ``sources`` into the dataset at ``out``; returns the opened dataset and the summary.

    ``mapping``: a :class:`Mapping`, a TOML path or a dict. ``append``: add episodes to an
    existing dataset at ``out`` (created when absent); otherwise ``out`` must not exist.
    ``workers``: read and align that many files in parallel processes. ``salvage``: let readers
    keep every complete chunk / committed row of a damaged file (what was lost is in the
    warnings). ``profile``: time the phases (open, hash, read raw bytes, decode, sort, align,
    write, finalise) into ``summary.profile`` (:mod:`gaitdata.profiling`; this process only).
    ``cluster``: ``"local:N"``, ``"tcp://HOST:PORT"`` or a ``distributed.Client``:
    read, align and write the files on that dask cluster (:mod:`gaitdata.pipeline.cluster`;
    workers need the output folder on a shared file system; ``workers`` is then unused).
    ``skip_bad`` (with ``cluster``): leave a bad-input file out and list it in ``summary.skipped``
    instead of failing. ``allow_duplicate``: with ``append``, add a source whose content (sha256)
    the dataset already holds (refused by default: its episodes would be in the dataset twice).

    Raises :class:`MappingError` / :class:`SourceError` / :class:`ConfigError` with one line per
    problem; nothing is written then, and an existing dataset is never damaged.
    """
    kwargs: dict[str, Any] = {
        "mapping": mapping, "out": out, "append": append, "msg_dir": msg_dir,
        "workers": workers, "salvage": salvage, "progress": progress,
        "cluster": cluster, "skip_bad": skip_bad, "allow_duplicate": allow_duplicate,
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
    allow_duplicate: bool = False,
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
        unhashed = validate_sources(paths, m, msg_dir)
    stop_hashing = threading.Event()
    # a cluster ingest hashes each file on the worker that reads it (.cluster)
    hashing = hash_sources(unhashed, stop_hashing) if cluster is None else None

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
            results = process_files(unhashed, m, msg_dir, salvage, workers)
            first = next(results)
            with phase("hash sources (wait)"):
                infos = hashing.result()
            if not allow_duplicate:
                _refuse_duplicates(out_p, infos, exists)
        else:
            infos = unhashed
            if exists and not allow_duplicate:  # the workers hash on the cluster: check first
                with phase("hash sources (duplicates)"):
                    _refuse_duplicates(out_p, hash_sources(unhashed, stop_hashing).result(),
                                       exists)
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
                from gaitdata.pipeline.cluster import ingest_on_cluster

                why_empty = ingest_on_cluster(
                    cluster, writer, infos, m, task, summary, bar, msg_dir, salvage, skip_bad,
                    announce=progress,
                )
            else:
                why_empty = write_files(
                    writer, infos, itertools.chain([first], results), mapping=m, task=task,
                    summary=summary, bar=bar,
                )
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
    allow_duplicate: bool = False,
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
        allow_duplicate=allow_duplicate,
    )
    with contextlib.suppress(AttributeError):  # a slotted Dataset: use ingest_with_summary
        ds.summary = summary  # type: ignore[attr-defined]
    return ds


def _warm_up_imports() -> None:
    """Import the dataset writer (pyarrow, numpy and its own modules) in a thread while the
    sources are validated and the first one is read (which mostly runs outside the GIL)."""
    import importlib

    if "gaitdata.lerobot" not in sys.modules:
        threading.Thread(
            target=importlib.import_module, args=("gaitdata.lerobot",), daemon=True
        ).start()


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
        for name in ev.outputs:
            extra = {"event": name, "source": f"{ev.topic}:{ev.field}", "kind": ev.kind}
            if ev.split_by is not None:
                extra["split_by"] = ev.split_by
                extra["labels"] = [k for k, v in ev.labels if v == name]
            feats[EVENT_FEATURE_PREFIX + name] = Feature(
                dtype="bool", shape=(1,), names=[name], extra=extra
            )
    return feats


def _refuse_duplicates(out: Path, infos: Sequence[SourceInfo], exists: bool) -> None:
    """A source whose content (sha256) the dataset at ``out`` holds already, or that repeats
    another source of this ingest, would give the same episodes twice: :class:`SourceError`
    naming both, unless the caller allows duplicates (``--allow-duplicate``)."""
    import json

    have: dict[str, str] = {}
    if exists:
        try:
            meta = json.loads((out / "meta" / "gaitdata.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            meta = {}
        for src in meta.get("sources", []) if isinstance(meta, dict) else []:
            if isinstance(src, dict) and isinstance(src.get("sha256"), str):
                have.setdefault(src["sha256"], f"{src.get('path')} in {out}")
        eps = meta.get("episodes", {}) if isinstance(meta, dict) else {}
        for i, ep in (eps.items() if isinstance(eps, dict) else ()):
            if isinstance(ep, dict) and isinstance(ep.get("source_sha256"), str):
                have.setdefault(ep["source_sha256"], f"{ep.get('source')} (episode {i} of {out})")
    problems = []
    for info in infos:
        if not info.sha256:
            continue
        if info.sha256 in have:
            problems.append(
                f"{info.path}: the same content (sha256 {info.sha256[:12]}…) as {have[info.sha256]}"
                "; its episodes would be in the dataset twice: leave it out, or pass "
                "--allow-duplicate (allow_duplicate=True) to add them again"
            )
        else:
            have[info.sha256] = f"{info.path} (also given in this ingest)"
    if problems:
        raise SourceError(problems)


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
