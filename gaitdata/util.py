"""Small public utilities shared by gaitdata, learners and replay.

- :func:`atomic_write` — single-file writes through a temporary sibling and ``os.replace``: a reader
  never sees a half-written file, and a failed write leaves the previous file untouched; the result
  gets ordinary permissions (``0o666`` less the umask), not ``mkstemp``'s ``0o600``;
- :func:`replace_dir` — a finished temporary folder moved onto its destination (the old one set
  aside first and removed after, so the destination is always whole);
- :func:`file_sha256` / :func:`tree_sha256` — streamed SHA-256 of a file and of a folder tree (one
  implementation for every provenance hash: datasets, policy artifacts, weights). A tree hash covers
  each kept file's relative POSIX path and the digest of its bytes, in sorted order: renaming the
  root changes nothing; changing, adding or removing a kept file changes it;
- :func:`to_jsonable` — plain JSON values from numpy-bearing objects (NaN/inf become ``None``);
- :data:`VERSION` — the toolkit version recorded in every artifact and report.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

# hashlib, shutil and tempfile are imported where used: `import gaitdata` (every `gait` command)
# needs VERSION only (shutil brings bz2 and lzma; issue 31)

__all__ = ["VERSION", "atomic_write", "file_sha256", "replace_dir", "to_jsonable", "tree_sha256"]

VERSION = "0.1.0"

_CHUNK = 1 << 20


def atomic_write(
    path: str | Path, write: Callable[[Path], object], *, suffix: str = ".tmp"
) -> Path:
    """Call ``write(tmp)`` to fill a temporary sibling of ``path``, then rename it onto ``path``.

    ``suffix`` is the temporary file's ending (e.g. ``".png"`` for writers that infer the format
    from the name). Creates the parent folder. Returns ``path``.
    """
    import tempfile

    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_s = tempfile.mkstemp(prefix=f".{out.name}.", suffix=suffix, dir=out.parent)
    os.close(fd)
    tmp = Path(tmp_s)
    try:
        write(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, out)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return out


def replace_dir(tmp: Path, dest: Path) -> None:
    """Move the finished folder ``tmp`` onto ``dest`` (a sibling): an existing ``dest`` is renamed
    aside first and removed only after ``tmp`` took its place."""
    import shutil
    import tempfile

    if dest.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{dest.name}.", suffix=".old", dir=dest.parent))
        os.replace(dest, old / dest.name)
        os.replace(tmp, dest)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(tmp, dest)


def file_sha256(path: str | Path) -> str:
    """Hex SHA-256 of one file's bytes (what ``sha256sum`` prints), read in 1 MiB chunks."""
    import hashlib

    h = hashlib.sha256()
    with Path(path).open("rb") as fh:
        while chunk := fh.read(_CHUNK):
            h.update(chunk)
    return h.hexdigest()


def tree_sha256(root: str | Path, keep: Callable[[str], bool] = lambda rel: True) -> str:
    """Hex SHA-256 over the files below ``root`` whose relative path ``keep`` accepts."""
    import hashlib

    base = Path(root)
    h = hashlib.sha256()
    for f in sorted(q for q in base.rglob("*") if q.is_file()):
        rel = f.relative_to(base).as_posix()
        if not keep(rel):
            continue
        h.update(rel.encode() + b"\0")
        h.update(bytes.fromhex(file_sha256(f)))
    return h.hexdigest()


def to_jsonable(obj: Any) -> Any:
    """``obj`` with numpy scalars/arrays turned into Python values and NaN/inf into ``None``."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_jsonable(v) for v in obj]
    if hasattr(obj, "tolist"):  # numpy array or scalar
        return to_jsonable(obj.tolist())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if obj is None or isinstance(obj, bool | int | float | str):
        return obj
    return str(obj)
