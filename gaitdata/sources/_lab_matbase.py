"""The MAT-file tree every MATLAB reader path builds: :class:`MatArray` leaves under struct
paths (see :mod:`gaitdata.sources._lab_mattree` for the addressing), and the walk over scipy's
``loadmat`` output (v4 / v5 values), shared by the scipy and the mat-io (class objects) paths.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["MatArray", "MatTree", "add_struct", "join_path", "walk_v5"]

_NUMERIC_CLASSES = {
    "double", "single", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64",
    "logical", "duration", "datetime",  # table columns read with mat-io, in s (_lab_mcos)
}  # fmt: skip


@dataclass
class MatArray:
    """One leaf of a MAT file: a numeric array, text, a cell array or something unmappable."""

    struct: str
    name: str
    shape: tuple[int, ...]
    mclass: str  # double, single, int32, logical, char, cell, opaque, ...
    loader: Callable[[], NDArray[Any]] = field(repr=False)
    text: str | None = None  # char arrays
    cellstr: list[str] | None = None  # cell arrays of strings (e.g. colheaders)

    @property
    def numeric(self) -> bool:
        return self.mclass in _NUMERIC_CLASSES and 0 not in self.shape

    @property
    def where(self) -> str:
        return f"{self.struct}.{self.name}" if self.struct else self.name


@dataclass
class MatTree:
    """Every struct path (in file order) and its leaves; ``version`` is "4", "5" or "7.3"."""

    version: str
    header: str
    structs: dict[str, list[MatArray]]
    notes: list[str]
    kinds: dict[str, str] = field(default_factory=dict)
    """What a struct path is when it is not a struct: ``table`` / ``timetable`` (mat-io)."""

    def leaf(self, struct: str, name: str) -> MatArray | None:
        for a in self.structs.get(struct, []):
            if a.name == name:
                return a
        return None


def add_struct(structs: dict[str, list[MatArray]], path: str) -> None:
    structs.setdefault(path, [])


def join_path(path: str, name: str) -> str:
    return f"{path}.{name}" if path else name


# --------------------------------------------------------------------------- v4 / v5 (scipy)
def _v5_text(v: NDArray[Any]) -> str:
    if v.size == 0:
        return ""
    return "\n".join(str(s) for s in v.reshape(-1))


def _v5_cellstr(v: NDArray[Any]) -> list[str] | None:
    out: list[str] = []
    for item in v.reshape(-1, order="F"):
        if isinstance(item, np.ndarray) and item.dtype.kind == "U":
            out.append(_v5_text(item))
        elif isinstance(item, str):
            out.append(item)
        else:
            return None
    return out


def walk_v5(
    v: Any, path: str, name: str, structs: dict[str, list[MatArray]], notes: list[str]
) -> None:
    if isinstance(v, np.ndarray) and v.dtype.names is not None:  # struct
        sub = join_path(path, name)
        if v.size == 1:
            add_struct(structs, sub)
            elem = v.reshape(-1)[0]
            for n in v.dtype.names:
                walk_v5(elem[n], sub, n, structs, notes)
        elif v.size == 0:
            notes.append(f"{sub}: empty struct array (skipped)")
        else:
            for i, elem in enumerate(v.reshape(-1, order="F")):
                p = f"{sub}[{i}]"
                add_struct(structs, p)
                for n in v.dtype.names:
                    walk_v5(elem[n], p, n, structs, notes)
        return
    add_struct(structs, path)
    if not isinstance(v, np.ndarray):
        notes.append(f"{join_path(path, name)}: {type(v).__name__} object (not mappable)")
        return
    arr: NDArray[Any] = v
    shape = tuple(int(s) for s in arr.shape)

    def keep() -> NDArray[Any]:
        return arr

    if arr.dtype.kind == "U":
        structs[path].append(MatArray(path, name, shape, "char", keep, text=_v5_text(arr)))
    elif arr.dtype == object:
        items = list(arr.reshape(-1, order="F"))
        if items and all(
            isinstance(x, np.ndarray) and x.dtype.names is not None and x.size == 1 for x in items
        ):  # a cell of structs ({trial1, trial2}): element i is the struct "name[i]"
            for i, x in enumerate(items):
                walk_v5(x, path, f"{name}[{i}]", structs, notes)
            return
        structs[path].append(MatArray(path, name, shape, "cell", keep, cellstr=_v5_cellstr(arr)))
    elif arr.dtype.kind in "biuf":
        mclass = {
            "float64": "double", "float32": "single", "bool": "logical",
        }.get(str(arr.dtype), str(arr.dtype))  # fmt: skip
        structs[path].append(MatArray(path, name, shape, mclass, keep))
    elif arr.dtype.kind == "c":
        structs[path].append(MatArray(path, name, shape, "complex", keep))
    else:
        structs[path].append(MatArray(path, name, shape, str(arr.dtype), keep))
