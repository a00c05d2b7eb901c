"""Ingest on a ``dask.distributed`` cluster (``gait ingest … --cluster local:N | tcp://HOST:PORT``).

The session (a LocalCluster or a running scheduler) comes from :func:`gaitdata.cluster.connect`.
Consecutive files are grouped into batches (:func:`make_batches`: two or more per worker thread, at
most 64 MB of source each, a large file alone), so the cluster's cost — tasks, round trips, a part
writer — is paid per batch, not per file. The division of work::

    coordinator (this process)                    workers
    ───────────────────────────                   ─────────────────────────────────────────────
    validate mapping + sources (open, check;      read + align batch b's files, hash each one
      no hashing), open the staging folder  ──>   (ONE read task); keep the aligned arrays in
    probe: every worker sees the staging          this worker's memory, send back per file its
      folder and the sources (shared FS)          episodes and frame counts (small)
    in input order, per batch: assign the   ──>   ONE write task, sent to the worker holding the
      global episode / frame offsets and            reads: its episodes as ONE data file
      the data file index                           data/chunk-CCC/file-FFF.parquet straight into
                                                    the staging folder (part writer: the same
                                                    add_episode as the local path)
    adopt the written parts in input order  <──   rows + per-episode stats (no frames)
    aggregate stats, write meta, rename the
      finished dataset into place (as locally)

The coordinator holds one episodes-table row and one set of per-episode stats per episode: its
memory grows with episodes, not frames. At most ``window`` batches (2 per worker thread) are
decoded on the cluster at any time. Workers and the coordinator must share the output folder's
file system (same absolute path) and see the sources at the same paths;
:func:`check_shared_folder` proves it before any data is read (a probe file each way).

Faults: the tasks of a worker that dies run again on the others (a nanny, where there is one,
restarts the worker); a write task whose reads died with their worker reads the batch again
(reading is a pure function of (path, mapping): the same frames); a part is written under a
temporary name and renamed onto its final path, so a rerun replaces, never corrupts. A file
that fails to read on a worker (damaged data) fails the ingest with its own error lines (or, with
``skip_bad``, is left out and listed; problems the coordinator's up-front pass finds — missing
files, a mapping that does not fit — always fail it, all at once); any failure or
Ctrl-C cancels the outstanding tasks, waits until no worker is still writing into the staging
folder, and the writer removes it: nothing is left.

The data files differ from a local ingest only in layout (one data file per batch with
episodes, instead of files rolled over at ~100 MB): info.json, the episodes (bounds, lengths,
stats), frame values, stats.json and the metadata are the same.
"""

from __future__ import annotations

import contextlib
import functools
import os
import time
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from gaitdata.cluster import ClusterSession, connect, require_distributed
from gaitdata.errors import ConfigError, GaitDataError, SourceError
from gaitdata.mapping import Mapping
from gaitdata.pipeline.files import PathLike, process_file, write_file_episodes
from gaitdata.pipeline.hashing import hashed_info
from gaitdata.pipeline.summary import FileResult, IngestSummary, SourceInfo, account_file
from gaitdata.util import VERSION

if TYPE_CHECKING:
    from gaitdata.lerobot import DatasetWriter, WrittenPart

__all__ = [
    "FileJob", "check_shared_folder", "ingest_files", "ingest_on_cluster", "make_batches",
]

_DRAIN_TIMEOUT_S = 60.0


# ---------------------------------------------------------------------- shared file system
def _probe(folder: str, token: str, sources: list[str], dask_worker: Any = None) -> dict[str, Any]:
    """On a worker: read the coordinator's probe, write our own, check the sources exist."""
    ours = None
    try:
        seen = (Path(folder) / f".probe-{token}").read_text(encoding="utf-8") == token
        if seen:
            name = uuid.uuid4().hex[:12]
            (Path(folder) / f".probe-{token}-{name}").write_text(token, encoding="utf-8")
            ours = name
    except OSError:
        seen = False
    missing = [s for s in sources if not os.path.exists(s)]
    return {"seen": seen, "wrote": ours, "missing": missing[:3], "n_missing": len(missing),
            "version": VERSION, "host": os.uname().nodename}


def check_shared_folder(session: ClusterSession, folder: Path, sources: Sequence[str]) -> None:
    """Every worker must see ``folder`` (a probe file the coordinator wrote, and the coordinator
    the one it writes back), run this gaitdata version, and see every source. All problems at once.
    """
    token = uuid.uuid4().hex
    probe = folder / f".probe-{token}"
    probe.write_text(token, encoding="utf-8")
    problems: list[str] = []
    try:
        answers: dict[str, dict[str, Any]] = session.client.run(
            _probe, str(folder), token, list(sources)
        )
        for worker, a in sorted(answers.items()):
            where = f"worker {worker} on {a['host']}"
            if not a["seen"]:
                problems.append(
                    f"{where}: cannot read {probe}; workers write episode data straight into the "
                    "output folder, so it must be on a file system they share at the same path"
                )
            elif not (folder / f".probe-{token}-{a['wrote']}").is_file():
                problems.append(
                    f"{where}: wrote a probe file into {folder} that this machine cannot see; "
                    "mount the output folder's file system on every worker at the same path"
                )
            if a["n_missing"]:
                problems.append(
                    f"{where}: {a['n_missing']} source(s) not found there (e.g. "
                    f"{', '.join(a['missing'])}); workers must see the sources at the same paths"
                )
            if a["version"] != VERSION:
                problems.append(
                    f"{where}: runs gaitdata {a['version']}, this machine {VERSION}; install "
                    "the same version on every worker"
                )
    finally:
        for p in folder.glob(f".probe-{token}*"):
            p.unlink(missing_ok=True)
    if problems:
        raise ConfigError([*problems, f"{folder.name}: nothing was written"])


def _preload(modules: list[str]) -> bool:
    """On a worker: import what the read and write tasks will (the readers of the sources'
    formats, the pipeline, the dataset writer with pyarrow), once, in a thread of its own (the
    worker's event loop answers the folder probe meanwhile; a task that needs a module waits on
    its import lock instead of importing it again); a module that fails to import is left for
    the task to report."""
    import importlib
    import threading

    def run() -> None:
        for name in modules:
            with contextlib.suppress(Exception):
                importlib.import_module(name)

    threading.Thread(target=run, name="gaitdata-preload", daemon=True).start()
    return True


def _preload_modules(paths: Sequence[str]) -> list[str]:
    """The modules the tasks of an ingest of ``paths`` import (see :func:`_preload`)."""
    from gaitdata.sources import reader_module

    readers: set[str] = set()
    for p in paths:
        try:
            name = reader_module(Path(p))
        except GaitDataError:
            continue
        readers.add(name if "." in name else f"gaitdata.sources.{name}")
    return [*sorted(readers), "gaitdata.pipeline.files", "gaitdata.lerobot.writer"]


# ---------------------------------------------------------------------- worker tasks
class _Result(Protocol):
    """What ``process`` returns (a :class:`gaitdata.pipeline.FileResult`, a dataclass)."""

    path: str
    episodes: list[Any]
    warnings: list[str]


@dataclass(frozen=True)
class FileJob:
    """One source: ``info`` (its :class:`~gaitdata.pipeline.SourceInfo`), the path as the user
    gave it and as workers open it (absolute)."""

    info: Any
    given: str
    path: str


@dataclass(frozen=True)
class _Failed:
    """A file that is bad input: its error class and one line per problem."""

    error: type[GaitDataError]
    problems: list[str]
    exit_code: int

    def exception(self) -> GaitDataError:
        err = self.error(self.problems)
        err.exit_code = self.exit_code
        return err


@dataclass(frozen=True)
class _Read:
    """A read on a worker: the result (with its arrays) and the source's info, completed there."""

    result: Any
    info: Any


@dataclass(frozen=True)
class _Light:
    """What the coordinator gets back from a read: the result without frame data, the frame
    counts, and the source's info (hashed on the worker)."""

    result: Any
    frames: list[int]
    info: Any


def _localise(text: str, job: FileJob) -> str:
    return text.replace(job.path, job.given) if job.path != job.given else text


def _read(
    process: Callable[[str], Any], job: FileJob, finish_info: Callable[[Any, str], Any] | None
) -> _Read | _Failed:
    """Worker: read + align one file (its arrays stay in this worker's memory), then complete its
    info (the sha256 of the file, while its bytes are in this machine's cache)."""
    try:
        res = process(job.path)
    except GaitDataError as err:
        lines = [_localise(line, job) for p in err.problems for line in p.split("\n")]
        return _Failed(type(err), lines, err.exit_code)
    res.path = job.given
    res.warnings = [_localise(w, job) for w in res.warnings]
    return _Read(res, finish_info(job.info, job.path) if finish_info is not None else job.info)


def _describe(read: _Read | _Failed) -> _Failed | _Light:
    """Worker: the read result without its frame data (sent to the coordinator)."""
    if isinstance(read, _Failed):
        return read
    eps = list(read.result.episodes)
    return _Light(replace(read.result, episodes=[replace(ep, data={}) for ep in eps]),
                  [int(ep.n_frames) for ep in eps], read.info)


@dataclass(frozen=True)
class _Batch:
    """Consecutive jobs read by one task and written as one data file by another: the cluster's
    cost is per batch, not per file. ``key``: unique in the ingest (the workers' cache key)."""

    key: str
    jobs: tuple[FileJob, ...]


# On a worker: the batches it has read, until their write task takes them (the aligned arrays
# never leave the worker that read them; a write task that runs elsewhere reads them again).
_READS: dict[str, list[_Read | _Failed]] = {}


def _read_batch(
    process: Callable[[str], Any], batch: _Batch, finish_info: Callable[[Any, str], Any] | None
) -> tuple[list[_Failed | _Light], str | None]:
    """Worker: read + align the batch's files, keep them here, return their descriptions and this
    worker's address (the coordinator sends the batch's write task there)."""
    reads = [_read(process, job, finish_info) for job in batch.jobs]
    address: str | None
    try:
        from distributed import get_worker

        address = get_worker().address
    except (ImportError, ValueError):  # pragma: no cover - not on a dask worker
        address = None
    _READS[batch.key] = reads
    return [_describe(r) for r in reads], address


def _write_batch(
    process: Callable[[str], Any],
    batch: _Batch,
    finish_info: Callable[[Any, str], Any] | None,
    spec: Any,
    write_episodes: Callable[[DatasetWriter, Any, Any], int],
) -> WrittenPart:
    """Worker: write the batch's episodes as one data file into the staging folder: the reads
    from this worker's cache, or read again (deterministic: the same frames) when the worker that
    read them was lost."""
    from gaitdata.lerobot import DatasetWriter

    reads = _READS.pop(batch.key, None)
    if reads is None:
        reads = [_read(process, job, finish_info) for job in batch.jobs]
    part = DatasetWriter.open_part(spec)
    try:
        for read in reads:
            if isinstance(read, _Read):
                write_episodes(part, read.result, read.info)
    except BaseException:
        part.abort()
        raise
    return part.finish_part()


def _forget(prefix: str) -> int:
    """On a worker: drop the cached reads of an ingest (keys starting with ``prefix``)."""
    keys = [k for k in _READS if k.startswith(prefix)]
    for k in keys:
        del _READS[k]
    return len(keys)


def _executing(prefix: str, dask_worker: Any = None) -> int:
    """On a worker: how many of our tasks (keys starting with ``prefix``) are running."""
    return sum(str(ts.key).startswith(prefix) for ts in dask_worker.state.executing)


def _source_bytes(path: str) -> int:
    """Size of a source on disk: a file, or the files of a bag folder (0 when unreadable)."""
    try:
        if os.path.isdir(path):
            return sum(e.stat().st_size for e in os.scandir(path) if e.is_file())
        return os.path.getsize(path)
    except OSError:
        return 0


_BATCH_BYTES = 64 * 1024 * 1024
"""At most this much source data in one batch (a batch of one file when a file is larger)."""
_BATCHES_PER_THREAD = 2
"""At least this many batches per worker thread when there are enough files (load balance; the
window keeps 2 per thread in flight). 4 before: each batch costs its worker ≈ 15 ms of CPU (two
tasks, their messages, a part writer), paid per file as 1/files-per-batch of it."""


def make_batches(
    jobs: Sequence[FileJob], n_threads: int, prefix: str, *, max_files: int | None = None
) -> list[_Batch]:
    """``jobs`` in input order, grouped into consecutive batches of at most ``max_files`` files
    (default ``ceil(len(jobs) / (2 n_threads))``: every worker thread gets two batches or more) and
    at most 64 MB of source (a larger file is a batch of its own)."""
    n = len(jobs)
    if max_files is None:
        max_files = -(-n // (_BATCHES_PER_THREAD * max(1, n_threads)))
    per = max(1, max_files)
    out: list[_Batch] = []
    cur: list[FileJob] = []
    size = 0
    for job in jobs:
        b = _source_bytes(job.path)
        if cur and (len(cur) >= per or size + b > _BATCH_BYTES):
            out.append(_Batch(f"{prefix}{len(out)}", tuple(cur)))
            cur, size = [], 0
        cur.append(job)
        size += b
    if cur:
        out.append(_Batch(f"{prefix}{len(out)}", tuple(cur)))
    return out


# ---------------------------------------------------------------------- the coordinator
def ingest_files(
    session: ClusterSession,
    writer: DatasetWriter,
    jobs: Sequence[FileJob],
    *,
    task: str,
    process: Callable[[str], Any],
    write_episodes: Callable[[DatasetWriter, Any, Any], int],
    on_file: Callable[[Any, Any, int], None],
    on_bad: Callable[[Any, GaitDataError], None] | None = None,
    finish_info: Callable[[Any, str], Any] | None = None,
    window: int | None = None,
    batch_files: int | None = None,
) -> None:
    """Read, align and write ``jobs`` on the cluster into ``writer``'s staging folder; adopt them
    in input order (see the module docstring).

    ``process(path)`` -> a FileResult (worker); ``write_episodes(writer, result, info)`` writes
    its episodes (worker, into a part writer); ``finish_info(info, path)`` completes a job's info
    on the worker after the read (e.g. its sha256); ``on_file(info, result_without_frames,
    frames)`` runs on the coordinator per file in input order (summary, progress), with the
    completed info. ``on_bad(info, error)``: skip a bad-input file (else its error fails the
    ingest). ``window``: batches in flight (2 per worker thread by default); ``batch_files``:
    files per batch (default: see :func:`make_batches`). Raises the file's error, or
    :class:`SourceError` when the cluster could not run a file.
    """
    from gaitdata.lerobot._format import next_chunk_file

    distributed = require_distributed()
    client = session.client
    n_threads = session.n_threads
    prefix = f"gait-ingest-{uuid.uuid4().hex[:10]}-"
    batches = make_batches(jobs, n_threads, f"{prefix}batch-", max_files=batch_files)
    n = len(batches)
    win = window if window is not None else max(2, 2 * n_threads)
    (writer.staging / "data").mkdir(exist_ok=True)
    live: dict[str, Any] = {}  # key -> future we still hold
    kinds: dict[str, tuple[str, int]] = {}
    lights: dict[int, tuple[list[_Failed | _Light], str | None]] = {}
    ready: dict[int, tuple[list[_Failed | _Light], WrittenPart | None]] = {}
    written: dict[int, list[_Failed | _Light]] = {}  # batches being written, until adopted
    episode, frame = writer.num_episodes, writer.total_frames
    chunk, file = writer.next_data_file
    nxt = {"submit": 0, "plan": 0, "adopt": 0}
    ac = distributed.as_completed()

    def submit_reads() -> None:
        while nxt["submit"] < n and nxt["submit"] - nxt["adopt"] < win:
            k = nxt["submit"]
            r = client.submit(_read_batch, process, batches[k], finish_info,
                              key=f"{prefix}read-{k}", priority=-k, pure=False)
            live[r.key] = r
            kinds[r.key] = ("read", k)
            ac.add(r)
            nxt["submit"] += 1

    def plan() -> None:
        nonlocal episode, frame, chunk, file
        while nxt["plan"] in lights:
            k = nxt["plan"]
            descs, address = lights.pop(k)
            for light in descs:
                if isinstance(light, _Failed) and on_bad is None:
                    raise light.exception()
            frames = [f for light in descs if isinstance(light, _Light) for f in light.frames]
            if not frames:
                ready[k] = (descs, None)
            else:
                spec = writer.part_spec(chunk_index=chunk, file_index=file, first_episode=episode,
                                        first_frame=frame, task=task)
                w = client.submit(_write_batch, process, batches[k], finish_info, spec,
                                  write_episodes, key=f"{prefix}write-{k}", priority=n,
                                  workers=[address] if address else None,
                                  allow_other_workers=True, pure=False)
                live[w.key] = w
                kinds[w.key] = ("write", k)
                written[k] = descs
                ac.add(w)
                episode += len(frames)
                frame += sum(frames)
                chunk, file = next_chunk_file(chunk, file, writer.chunks_size)
            nxt["plan"] += 1

    def adopt() -> None:
        while nxt["adopt"] in ready:
            k = nxt["adopt"]
            descs, part = ready.pop(k)
            if part is not None:
                writer.adopt_part(part)
            for job, light in zip(batches[k].jobs, descs, strict=True):
                if isinstance(light, _Failed):
                    assert on_bad is not None
                    on_bad(job.info, light.exception())
                else:
                    on_file(light.info, light.result, sum(light.frames))
            nxt["adopt"] += 1
        submit_reads()

    def result(fut: Any, k: int) -> Any:
        files = batches[k].jobs
        which = files[0].given + (f" (or one of the {len(files) - 1} file(s) after it, read in "
                                  "the same task)" if len(files) > 1 else "")
        try:
            return fut.result()
        except GaitDataError:
            raise
        except distributed.KilledWorker as err:
            raise SourceError(
                f"{which}: the cluster lost the workers processing it repeatedly ({err}); check "
                "the workers' memory (one decoded file per worker thread), then ingest again"
            ) from err
        except Exception as err:
            raise SourceError(
                f"{which}: failed on the cluster ({type(err).__name__}: {err})"
            ) from err

    done = False
    try:
        submit_reads()
        for fut in ac:
            kind, k = kinds.pop(fut.key)
            value = result(fut, k)
            live.pop(fut.key).release()
            if kind == "read":
                lights[k] = value
                plan()
            else:
                ready[k] = (written.pop(k), value)
            adopt()
        if nxt["adopt"] != n:  # pragma: no cover - every future is accounted for above
            raise SourceError(f"cluster ingest stopped after {nxt['adopt']} of {n} batch(es)")
        done = True
    finally:
        if not done:
            _cancel(session, list(live.values()), prefix)
        with contextlib.suppress(Exception):  # reads whose write ran on another worker
            client.run(_forget, prefix)


def _cancel(session: ClusterSession, futures: list[Any], prefix: str) -> None:
    """Cancel our tasks and wait (bounded) until no worker still runs one: then the staging folder
    can be removed without a worker writing into it afterwards."""
    client = session.client
    with contextlib.suppress(Exception):
        client.cancel(futures, force=True)
    deadline = time.monotonic() + _DRAIN_TIMEOUT_S
    while time.monotonic() < deadline:
        try:
            running = sum(client.run(_executing, prefix).values())
        except Exception:
            return
        if running == 0:
            return
        time.sleep(0.05)


# ---------------------------------------------------------------------- the ingest's loop
def ingest_on_cluster(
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
    """The per-file loop of :func:`gaitdata.pipeline.ingest` on a dask cluster (``cluster``: a
    spec string or a ``distributed.Client``); returns why files gave no episodes, as the local
    loop. The sources' infos are hashed on the workers and stored as ``sources``."""
    md = str(Path(msg_dir).resolve()) if msg_dir is not None else None
    jobs = [FileJob(i, i.path, str(Path(i.path).resolve())) for i in infos]
    why_empty: list[str] = []

    done: list[SourceInfo] = []

    def on_file(info: SourceInfo, res: FileResult, frames: int) -> None:
        done.append(info)
        why_empty.extend(account_file(summary, info, res, frames))
        bar.update(1)
        bar.set_postfix(episodes=summary.episodes, frames=summary.frames)

    def on_bad(info: SourceInfo, err: GaitDataError) -> None:
        summary.skipped.append({"path": info.path, "error": list(err.problems)})
        bar.update(1)

    with connect(cluster, announce=announce) as session:
        with contextlib.suppress(Exception):  # an optimisation: the tasks import what they need
            session.client.run(_preload, _preload_modules([j.path for j in jobs]))
        check_shared_folder(session, writer.staging, [j.path for j in jobs])
        ingest_files(
            session,
            writer,
            jobs,
            task=task,
            process=functools.partial(process_file, mapping=mapping, msg_dir=md, salvage=salvage),
            write_episodes=functools.partial(write_file_episodes, mapping=mapping, task=task),
            on_file=on_file,
            on_bad=on_bad if skip_bad else None,
            finish_info=hashed_info,
        )
    writer.set_meta("sources", [i.to_dict() for i in done])  # hashed on the workers
    if summary.skipped:
        writer.set_meta("skipped", summary.skipped)
    return why_empty
