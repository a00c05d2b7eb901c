"""SHA-256 of files and of folder trees, streamed (one implementation for every provenance hash).

A tree hash covers each kept file's relative POSIX path and the digest of its bytes, in sorted
order: renaming the root changes nothing; changing, adding or removing a kept file changes it.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from pathlib import Path

__all__ = ["file_sha256", "tree_sha256"]

_CHUNK = 1 << 20


def file_sha256(path: str | Path) -> str:
    """Hex SHA-256 of one file's bytes (what ``sha256sum`` prints), read in 1 MiB chunks."""
    h = hashlib.sha256()
    with Path(path).open("rb") as fh:
        while chunk := fh.read(_CHUNK):
            h.update(chunk)
    return h.hexdigest()


def tree_sha256(root: str | Path, keep: Callable[[str], bool] = lambda rel: True) -> str:
    """Hex SHA-256 over the files below ``root`` whose relative path ``keep`` accepts."""
    base = Path(root)
    h = hashlib.sha256()
    for f in sorted(q for q in base.rglob("*") if q.is_file()):
        rel = f.relative_to(base).as_posix()
        if not keep(rel):
            continue
        h.update(rel.encode() + b"\0")
        h.update(bytes.fromhex(file_sha256(f)))
    return h.hexdigest()
