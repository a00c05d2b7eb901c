"""The sha256 and size of the sources (the provenance in ``meta/gaitdata.json``).

A local ingest hashes every source in one worker thread while the first one is read
(:func:`hash_sources`); a cluster ingest hashes each file on the worker that reads it
(:func:`hashed_info`).
"""

from __future__ import annotations

import hashlib
import threading
from concurrent.futures import Future
from pathlib import Path

from gaitdata.pipeline.summary import SourceInfo
from gaitdata.profiling import phase

__all__ = ["hash_sources", "hashed_info", "sha256_path"]


def sha256_path(path: Path) -> tuple[str, int]:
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


def hash_sources(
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
                sha, size = sha256_path(Path(info.path))
                out.append(dataclasses.replace(info, sha256=sha, size_bytes=size))
        return out

    pool = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="gaitdata-hash")
    try:
        return pool.submit(contextvars.copy_context().run, work)
    finally:
        pool.shutdown(wait=False)


def hashed_info(info: SourceInfo, path: str) -> SourceInfo:
    """``info`` with the sha256 and size of the source at ``path`` (on a cluster worker)."""
    sha, size = sha256_path(Path(path))
    return SourceInfo(path=info.path, format=info.format, sha256=sha, size_bytes=size)
