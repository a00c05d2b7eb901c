"""One reader per recording format; :func:`open_reader` picks it from the path.

| format | module | files |
|---|---|---|
| ROS 1 bag | ``ros`` | ``*.bag`` |
| ROS 2 bag | ``ros`` | bag folders with ``metadata.yaml``; bare ``*.db3`` / ``*.mcap`` |
| MCAP | ``ros`` | ``*.mcap`` (ros2msg, ros1msg, json encodings) |
| MATLAB | ``matlab`` | ``*.mat`` v5 (scipy) and v7.3 (HDF5) |
| tables | ``table`` | ``*.csv``, ``*.tsv``, ``*.txt``, ``*.parquet`` |
| C3D | ``c3d`` | ``*.c3d`` |

Heavy dependencies are imported by the module that needs them, with an error naming the extra.
"""

from __future__ import annotations

import importlib
from pathlib import Path

from gaitdata.errors import SourceError
from gaitdata.recording import Reader

__all__ = ["open_reader", "reader_module"]

_BY_SUFFIX: dict[str, str] = {
    ".bag": "ros",
    ".db3": "ros",
    ".mcap": "ros",
    ".mat": "matlab",
    ".csv": "table",
    ".tsv": "table",
    ".txt": "table",
    ".parquet": "table",
    ".c3d": "c3d",
}


def reader_module(path: Path) -> str:
    """Name of the ``gaitdata.sources`` module that reads ``path`` (a file or a ROS 2 folder)."""
    if path.is_dir():
        return "ros"
    name = _BY_SUFFIX.get(path.suffix.lower())
    if name is None:
        known = ", ".join(sorted(_BY_SUFFIX))
        raise SourceError(
            f"{path}: unknown recording format {path.suffix!r}; "
            f"expected a ROS 2 bag folder or one of {known}"
        )
    return name


def open_reader(path: str | Path, *, msg_dir: str | Path | None = None) -> Reader:
    """Open ``path`` with the reader for its format. Raises :class:`SourceError` when it cannot."""
    p = Path(path)
    if not p.exists():
        raise SourceError(f"{p}: no such file or folder")
    module = importlib.import_module(f"gaitdata.sources.{reader_module(p)}")
    reader: Reader = module.open(p, msg_dir=Path(msg_dir) if msg_dir is not None else None)
    return reader
