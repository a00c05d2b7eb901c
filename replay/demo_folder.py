"""The output folder of a ``gait demo``: a marker file ``.gait-demo`` identifies it, so a rerun
replaces the demo's own entries and a folder without the marker is never overwritten."""

from __future__ import annotations

import shutil
from collections.abc import Sequence
from pathlib import Path

from gaitdata.errors import ConfigError

__all__ = ["MARKER", "prepare_demo_folder"]

MARKER = ".gait-demo"


def prepare_demo_folder(out: Path, entries: Sequence[str], who: str = "gait demo") -> None:
    """Create ``out`` (or reuse a demo folder): remove the ``entries`` a previous run wrote; a
    ConfigError (prefixed ``who``) when ``out`` is a file or holds them without the marker."""
    if out.exists() and not out.is_dir():
        raise ConfigError(f"{who}: --out {out} is a file; give a folder")
    out.mkdir(parents=True, exist_ok=True)
    present = [e for e in entries if (out / e).exists()]
    if present and not (out / MARKER).exists():
        raise ConfigError(
            f"{who}: {out} already holds {', '.join(present)} and is not a demo folder (no "
            f"{MARKER} marker); choose another --out"
        )
    for e in present:
        p = out / e
        if p.is_dir():
            shutil.rmtree(p)
        else:
            p.unlink()
    (out / MARKER).write_text("written by `gait demo`; its entries are replaced on the next run\n")
