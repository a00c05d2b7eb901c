"""One reader per recording format; :func:`open_reader` picks it from the path.

| format | module | files |
|---|---|---|
| ROS 1 bag | ``ros`` | ``*.bag`` |
| ROS 2 bag | ``ros`` | bag folders with ``metadata.yaml``; bare ``*.db3`` / ``*.mcap`` |
| MCAP | ``ros`` | ``*.mcap`` (ros2msg, ros1msg, json encodings) |
| MATLAB | ``matlab`` | ``*.mat`` v5 (scipy) and v7.3 (HDF5) |
| tables | ``table`` | ``*.csv``, ``*.tsv``, ``*.txt``, ``*.parquet`` |
| C3D | ``c3d`` | ``*.c3d`` |

The readers are entries of the registry (:mod:`gaitdata.registry`, kind ``readers``), one per file
suffix, declared in the project's pyproject.toml (``mcap = "gaitdata.sources.ros:open"``); another
distribution adds a format the same way. Heavy dependencies are imported by the module that needs
them, with an error naming the extra.
"""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

from gaitdata import registry
from gaitdata.errors import SourceError
from gaitdata.recording import Reader

__all__ = ["FOLDER", "open_reader", "reader_module"]

KIND = "readers"
FOLDER = "folder"
"""The reader entry for a directory (a ROS 2 bag folder); the others are named by file suffix
without the dot (``bag``, ``mcap``, ``csv``…)."""


def _entry(path: Path) -> registry.Entry:
    found = registry.entries(KIND)
    key = FOLDER if path.is_dir() else path.suffix.lower().lstrip(".")
    entry = found.get(key) if key else None
    if entry is None:
        known = ", ".join(sorted(f".{k}" for k in found if k != FOLDER))
        raise SourceError(
            f"{path}: unknown recording format {path.suffix!r}; "
            f"expected a ROS 2 bag folder or one of {known}"
        )
    return entry


def reader_module(path: Path) -> str:
    """Name of the module that reads ``path`` (a file or a ROS 2 folder): the last part of a
    ``gaitdata.sources.<name>`` module (``"ros"``, ``"table"``…), else the full module name."""
    module = _entry(path).target.partition(":")[0]
    prefix = __name__ + "."
    return module[len(prefix):] if module.startswith(prefix) else module


def open_reader(path: str | Path, *, msg_dir: str | Path | None = None) -> Reader:
    """Open ``path`` with the reader for its format (the registry's ``readers`` entry for its
    suffix: ``open(path, *, msg_dir)``). Raises :class:`SourceError` when it cannot."""
    p = Path(path)
    if not p.exists():
        raise SourceError(f"{p}: no such file or folder")
    opener = _entry(p).load()
    if isinstance(opener, ModuleType):  # an entry naming the module: its open()
        opener = opener.open
    reader: Reader = opener(p, msg_dir=Path(msg_dir) if msg_dir is not None else None)
    return reader
