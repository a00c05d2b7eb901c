"""The per-file loop in this process: read + align the sources in order (in a process pool when
``workers`` > 1), write each one's episodes into the dataset's writer.

Memory holds at most ``workers`` decoded files at a time, whatever the number of sources.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from typing import TYPE_CHECKING, Any

from gaitdata.errors import GaitDataError
from gaitdata.mapping import Mapping
from gaitdata.pipeline.files import PathLike, process_file, write_file_episodes
from gaitdata.pipeline.summary import FileResult, IngestSummary, SourceInfo, account_file
from gaitdata.profiling import phase

if TYPE_CHECKING:
    from gaitdata.lerobot import DatasetWriter

__all__ = ["process_files", "write_files"]


def process_files(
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


def write_files(
    writer: DatasetWriter,
    infos: Sequence[SourceInfo],
    results: Iterable[FileResult],
    *,
    mapping: Mapping,
    task: str,
    summary: IngestSummary,
    bar: Any,
) -> list[str]:
    """Write each source's episodes (``results`` in the order of ``infos``) into ``writer`` and
    account for them in ``summary``; returns why files gave no episodes (one line per file)."""
    why_empty: list[str] = []
    for info, res in zip(infos, results, strict=True):
        with phase("write episodes"):
            frames = write_file_episodes(writer, res, info, mapping=mapping, task=task)
        why_empty.extend(account_file(summary, info, res, frames))
        bar.update(1)
        bar.set_postfix(episodes=summary.episodes, frames=summary.frames)
        res.episodes.clear()  # free the arrays before the next file arrives
    return why_empty
