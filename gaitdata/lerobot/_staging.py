"""Staging folders of the dataset writer, and the litter a killed writer leaves behind.

A dataset is built in a hidden sibling ``.<NAME>.gaitdata-tmp-<pid>-<8 hex>-<host>`` and renamed
into place (an append swaps the old dataset out as ``.<NAME>.gaitdata-old-<8 hex>`` first). A
``kill -9`` or a power cut leaves the staging folder behind, as large as what was written so far.
:func:`remove_stale` runs before every write to ``NAME``: it removes the staging folders whose
process is gone (same host; folders of another host are left alone, their process cannot be
checked from here) and swapped-out ``-old-`` folders once the dataset is back in place, and
returns one line per removal for the user.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import socket
import uuid
from pathlib import Path

__all__ = ["remove_stale", "staging_name"]

_HOST_SAFE = re.compile(r"[^A-Za-z0-9.-]+")


def _host() -> str:
    return _HOST_SAFE.sub("_", socket.gethostname())[:40] or "host"


def staging_name(root: Path) -> str:
    """The staging folder name for a dataset at ``root`` written by this process."""
    return f".{root.name}.gaitdata-tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}-{_host()}"


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    except OSError:
        return True
    return True


def _size(path: Path) -> int:
    total = 0
    for dirpath, _dirs, files in os.walk(path):
        for f in files:
            with contextlib.suppress(OSError):
                total += (Path(dirpath) / f).lstat().st_size
    return total


def remove_stale(root: Path) -> list[str]:
    """Remove the stale staging / swapped-out siblings of ``root``; one line per removal."""
    parent = root.parent
    if not parent.is_dir():
        return []
    tmp_re = re.compile(
        rf"^\.{re.escape(root.name)}\.gaitdata-tmp-(\d+)-[0-9a-f]{{8}}(?:-(.+))?$"
    )
    old_re = re.compile(rf"^\.{re.escape(root.name)}\.gaitdata-old-[0-9a-f]{{8}}$")
    host = _host()
    out: list[str] = []
    try:
        entries = list(parent.iterdir())
    except OSError:
        return []
    for p in sorted(entries):
        if not p.is_dir() or p.is_symlink():
            continue
        m = tmp_re.match(p.name)
        if m is not None:
            pid, owner = int(m.group(1)), m.group(2)
            if (owner is not None and owner != host) or _alive(pid):
                continue
            why = f"left by process {pid}, which is gone (killed during a write?)"
        elif old_re.match(p.name) and (root / "meta" / "info.json").is_file():
            why = "the dataset it was swapped out of is back in place"
        else:
            continue
        size = _size(p)
        shutil.rmtree(p, ignore_errors=True)
        if not p.exists():
            out.append(
                f"{root}: removed the stale temporary folder {p.name} ({size / 1e6:.1f} MB, "
                f"{why})"
            )
    return out
