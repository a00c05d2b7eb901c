"""MATLAB class objects (MCOS: ``table``, ``timetable``, ``string``, ``datetime``, ``duration`` …)
read with the maintained reader mat-io (``matio.load_from_mat``), as a :class:`MatTree`.

scipy and h5py see such objects as opaque bytes (a struct ``None`` holding a 6×1 uint32 ``arr``
in v5 files; groups of references in v7.3): read as arrays they give garbage (values like
3.7e9). :func:`has_objects` tells when a file holds them; :func:`load_objects` then reads the
whole file with mat-io and maps it onto the tree the MATLAB reader addresses:

- a variable (or struct field) holding a **table** is a struct path (a topic); each numeric,
  logical, duration or datetime column is a field of N samples (``duration``: seconds;
  ``datetime``: seconds since 1970-01-01 UTC), text columns are listed as text;
- a **timetable** has its row times as one more field named like its time dimension
  (``Time`` by default), so ``[time] topic = "TT", field = "Time"`` names it;
- **string** arrays are text; plain numeric arrays, char and structs are read as scipy does;
- anything else (``categorical``, ``containers.Map``, user classes …) is listed as an object of
  its class that cannot be mapped: a mapping naming it fails with what it is.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import SourceError
from gaitdata.sources._lab_isolate import read_isolated

__all__ = ["has_objects", "has_objects_h5", "load_objects"]

_PLAIN_H5 = {
    "double", "single", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64",
    "logical", "char", "cell", "struct", "function_handle",
}  # fmt: skip


def has_objects(data: dict[str, Any]) -> bool:
    """Whether scipy's ``loadmat`` output holds MATLAB class objects it could not decode."""
    from scipy.io.matlab import MatlabOpaque

    if "__function_workspace__" in data or "None" in data:
        return True
    return any(isinstance(v, MatlabOpaque) for v in data.values())


def has_objects_h5(f: Any) -> bool:
    """Whether a v7.3 (HDF5) file has a top-level variable of a MATLAB class (not plain data)."""
    for name in f:
        if name.startswith("#"):
            continue
        obj = f[name]
        cls = obj.attrs.get("MATLAB_class")
        if isinstance(cls, bytes):
            cls = cls.decode("ascii", "replace")
        if cls is not None and str(cls) not in _PLAIN_H5:
            return True
        if "MATLAB_object_decode" in obj.attrs:
            return True
    return False


def _column(path: Path, where: str, s: Any) -> tuple[str, NDArray[Any] | None, list[str] | None]:
    """(MATLAB class, numeric values (N,) or None, text values or None) of one column."""
    import pandas as pd

    kind: Any = getattr(s, "dtype", np.dtype(object))
    if isinstance(kind, pd.DatetimeTZDtype) or pd.api.types.is_datetime64_any_dtype(kind):
        t = pd.Series(pd.to_datetime(s, utc=True)).dt.as_unit("ns")
        ns = np.asarray(t.astype("int64"), dtype=np.int64)
        return "datetime", ns.astype(np.float64) / 1e9, None
    if pd.api.types.is_timedelta64_dtype(kind):
        d = pd.Series(pd.to_timedelta(s)).dt.as_unit("ns")
        ns = np.asarray(d.astype("int64"), dtype=np.int64)
        return "duration", ns.astype(np.float64) / 1e9, None
    if pd.api.types.is_bool_dtype(kind):
        return "logical", np.asarray(s, dtype=bool), None
    if pd.api.types.is_numeric_dtype(kind):
        a = np.asarray(s)
        mclass = {"float64": "double", "float32": "single"}.get(str(a.dtype), str(a.dtype))
        return mclass, a, None
    if isinstance(kind, pd.CategoricalDtype):
        return "categorical", None, [str(x) for x in s]
    values = list(s)
    if all(isinstance(x, str) for x in values):
        return "string", None, values
    return f"{type(values[0]).__name__ if values else 'empty'} column", None, None


def _keep(arr: NDArray[Any]) -> Callable[[], NDArray[Any]]:
    a = np.ascontiguousarray(arr)
    return lambda: a


def _table(path: Path, tree_structs: dict[str, list[Any]], where: str, df: Any,
           kinds: dict[str, str]) -> list[str]:
    """The columns of a table / timetable as leaves of struct path ``where``; returns notes."""
    import pandas as pd

    from gaitdata.sources._lab_matbase import MatArray

    leaves: list[Any] = []
    notes: list[str] = []
    cols: list[tuple[str, Any]] = []
    if isinstance(df.index, pd.TimedeltaIndex | pd.DatetimeIndex):  # a timetable
        cols.append((str(df.index.name or "Time"), pd.Series(np.asarray(df.index))))
    cols += [(str(c), df[c]) for c in df.columns]
    n = len(df)
    for name, s in cols:
        if getattr(s, "ndim", 1) != 1:
            notes.append(f"{where}.{name}: a multi-column table variable (not mappable)")
            continue
        mclass, values, text = _column(path, f"{where}.{name}", s)
        if values is not None:
            leaves.append(MatArray(where, name, (n, 1), mclass, _keep(values.reshape(n, 1))))
        elif text is not None:
            leaves.append(MatArray(where, name, (n, 1), mclass, lambda: np.zeros((0, 0)),
                                   cellstr=text))
        else:
            leaves.append(MatArray(where, name, (n, 1), mclass, lambda: np.zeros((0, 0))))
    tree_structs.setdefault(where, []).extend(leaves)
    kind = "timetable" if cols and isinstance(df.index, pd.TimedeltaIndex | pd.DatetimeIndex) \
        else "table"
    kinds[where] = kind
    notes.append(f"{where}: MATLAB {kind} of {n} rows read with mat-io (columns are fields)")
    return notes


def _walk(path: Path, v: Any, at: str, name: str, structs: dict[str, list[Any]],
          notes: list[str], kinds: dict[str, str]) -> None:
    import pandas as pd

    from gaitdata.sources._lab_matbase import MatArray, join_path, walk_v5

    where = join_path(at, name)
    if isinstance(v, pd.DataFrame):
        notes.extend(_table(path, structs, where, v, kinds))
        return
    if isinstance(v, np.ndarray) and v.dtype.names is not None and v.size == 1:
        structs.setdefault(where, [])
        elem = v.reshape(-1)[0]
        for n in v.dtype.names:
            _walk(path, elem[n], where, n, structs, notes, kinds)
        return
    if isinstance(v, np.ndarray) and v.dtype == object and v.size == 1 and isinstance(
            v.reshape(-1)[0], pd.DataFrame):
        _walk(path, v.reshape(-1)[0], at, name, structs, notes, kinds)
        return
    if isinstance(v, np.ndarray) and (v.dtype.kind in "biufcU" or v.dtype == object):
        walk_v5(v, at, name, structs, notes)
        return
    cls = type(v).__name__
    structs.setdefault(at, []).append(
        MatArray(at, name, (1, 1), f"MATLAB object ({cls})", lambda: np.zeros((0, 0)))
    )
    notes.append(f"{where}: a MATLAB object gaitdata cannot map ({cls})")


def load_objects(path: Path, version: str, header: str) -> Any:
    """The whole file read with mat-io as a :class:`MatTree` (see the module docstring)."""
    from gaitdata.sources._lab_matbase import MatTree

    try:
        with warnings.catch_warnings():  # mat-io sets a deprecated pandas option on import
            warnings.simplefilter("ignore")
            from matio import load_from_mat  # type: ignore[import-untyped]
    except ImportError as err:  # pragma: no cover - mat-io is in the "lab" extra
        raise SourceError(
            f"{path}: holds MATLAB class objects (table, string, datetime …), which need "
            "mat-io: pip install 'gaitdata[lab]'"
        ) from err
    def load() -> Any:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return load_from_mat(str(path))

    try:  # mat-io's C code (its MAT v5 streams) may crash on damage: tried in a child first;
        # its pandas objects do not travel back, so a clean child read is repeated here
        data = read_isolated(
            load,
            path,
            reader="mat-io (the MATLAB class-object reader)",
            expected="a readable MATLAB MAT-file with table / string / datetime objects",
            advice="check the file (complete? copied intact?) and save it again from MATLAB",
        )
    except SourceError:
        raise
    except Exception as err:  # mat-io raises many kinds on objects it cannot decode
        raise SourceError(
            f"{path}: holds MATLAB class objects that mat-io cannot read "
            f"({getattr(err, 'type_name', type(err).__name__)}: {err}); save the data as numeric "
            "arrays or a struct"
        ) from err
    structs: dict[str, list[Any]] = {}
    notes: list[str] = []
    kinds: dict[str, str] = {}
    for name, v in data.items():
        if name.startswith("__"):
            continue
        _walk(path, v, "", name, structs, notes, kinds)
    return MatTree(version=version, header=header, structs=structs, notes=notes, kinds=kinds)
