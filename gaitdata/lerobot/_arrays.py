"""Arrow arrays and the tasks table built from numpy buffers, without pyarrow's pandas shim.

Why: ``pa.array``, ``pa.Table.from_pylist`` and ``DataFrame.to_parquet`` import pandas (≈ 0.4–0.5
s of CPU in a fresh interpreter) — ``pa.array`` asks the shim whether its input is a pandas type
on every call, the first call imports pandas to answer. ``pa.Array.from_buffers`` and
``pa.FixedSizeListArray.from_arrays`` / ``pa.ListArray.from_arrays`` on arrow arrays do not. The
arrays built here are equal to what ``pa.array`` makes of the same values (same type, no nulls),
so the parquet files written from them are the same bytes (tested against the pandas / ``pa.array``
path in ``tests/gaitdata/lerobot/test_writer_arrays.py``).

* :func:`numpy_array` — a fixed-width (T,) numpy vector as an arrow array of ``type``;
* :func:`pylist_array` — a column of Python values (the episodes table's rows: ints, floats,
  bools, strings and lists of them); anything else (a ``None``, a type not listed) goes through
  ``pa.array``, which then imports pandas but gives the same answer;
* :func:`tasks_table` — the ``meta/tasks.parquet`` table as ``DataFrame.to_parquet`` writes it
  (index ``task`` as the last column, the ``pandas`` schema metadata of pandas ≥ 3 with pyarrow
  ≥ 19: lerobot reads it back with ``pd.read_parquet`` as the same frame).
"""

from __future__ import annotations

import json
import os
import re
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np
import pyarrow as pa
from numpy.typing import NDArray

__all__ = ["numpy_array", "pylist_array", "tasks_table"]

_NUMPY: dict[pa.DataType, np.dtype[Any]] = {
    pa.float32(): np.dtype(np.float32),
    pa.float64(): np.dtype(np.float64),
    pa.int64(): np.dtype(np.int64),
    pa.int32(): np.dtype(np.int32),
}
# the Python types pa.array takes for each type without a cast that numpy would do differently
_PY: dict[pa.DataType, tuple[type, ...]] = {
    pa.float64(): (float, int),
    pa.float32(): (float, int),
    pa.int64(): (int,),
    pa.int32(): (int,),
    pa.bool_(): (bool,),
    pa.string(): (str,),
}


def numpy_array(values: NDArray[Any], type: pa.DataType) -> pa.Array:
    """``values`` (T,) as an arrow array of ``type`` (a float, int64 / int32 or bool type): the
    values buffer shared with numpy where the dtypes match (the array keeps ``values`` alive)."""
    flat = values.reshape(-1)
    n = int(flat.shape[0])
    if pa.types.is_boolean(type):
        bits = np.packbits(np.ascontiguousarray(flat, dtype=np.bool_), bitorder="little")
        return pa.Array.from_buffers(type, n, [None, pa.py_buffer(bits)])
    dtype = _NUMPY.get(type)
    if dtype is None:
        return pa.array(flat, type=type)
    data = np.ascontiguousarray(flat, dtype=dtype)
    return pa.Array.from_buffers(type, n, [None, pa.py_buffer(data)])


def _strings(values: Sequence[str]) -> pa.Array:
    encoded = [v.encode("utf-8") for v in values]
    offsets = np.zeros(len(encoded) + 1, dtype=np.int32)
    np.cumsum([len(e) for e in encoded], out=offsets[1:])
    data = np.frombuffer(b"".join(encoded), dtype=np.uint8)
    return pa.Array.from_buffers(
        pa.string(), len(encoded), [None, pa.py_buffer(offsets), pa.py_buffer(data.copy())]
    )


def _flat(values: Sequence[Any], type: pa.DataType) -> pa.Array | None:
    """``values`` (Python scalars) as an array of the scalar ``type``, or None where ``pa.array``
    is needed (a type or value this does not handle)."""
    ok = _PY.get(type)
    if ok is None or not all(v.__class__ in ok for v in values):
        return None
    if pa.types.is_string(type):
        return _strings(values)
    if pa.types.is_boolean(type):
        return numpy_array(np.asarray(values, dtype=np.bool_), type)
    try:
        arr = np.asarray(values, dtype=_NUMPY[type])
    except OverflowError:  # pa.array names the value
        return None
    return numpy_array(arr, type)


def pylist_array(values: Sequence[Any], type: pa.DataType) -> pa.Array:
    """``pa.array(values, type=type)`` for a column of scalars or (variable) lists of scalars,
    built from buffers; falls back to ``pa.array`` for anything it does not handle."""
    if pa.types.is_list(type):
        if all(v.__class__ is list for v in values):
            inner = [x for v in values for x in v]
            got = _flat(inner, type.value_type)
            if got is not None:
                offsets = np.zeros(len(values) + 1, dtype=np.int32)
                np.cumsum([len(v) for v in values], out=offsets[1:])
                off = pa.Array.from_buffers(pa.int32(), len(offsets), [None,
                                                                      pa.py_buffer(offsets)])
                return pa.ListArray.from_arrays(off, got, type=type)
    else:
        got = _flat(values, type)
        if got is not None:
            return got
    return pa.array(values, type=type)


def _pandas_version() -> str:
    """The installed pandas' version without importing it (its ``*.dist-info`` folder on
    ``sys.path``; ``importlib.metadata`` where there is none)."""
    pattern = re.compile(r"pandas-([^-]+)\.dist-info")
    for entry in sys.path:
        try:
            names = os.listdir(entry or ".")
        except OSError:
            continue
        for name in names:
            m = pattern.fullmatch(name)
            if m:
                return m.group(1)
    import importlib.metadata

    return importlib.metadata.version("pandas")


def tasks_table(tasks: Sequence[str]) -> pa.Table:
    """``meta/tasks.parquet``: ``pd.DataFrame({"task_index": 0..T-1}, index=pd.Index(tasks,
    name="task", dtype=object)).to_parquet`` as a pyarrow table (columns ``task_index`` int64,
    ``task`` string; the ``pandas`` metadata pyarrow writes for that frame)."""
    index = numpy_array(np.arange(len(tasks), dtype=np.int64), pa.int64())
    meta = {
        "index_columns": ["task"],
        "column_indexes": [{"name": None, "field_name": None, "pandas_type": "unicode",
                            "numpy_type": "str", "metadata": {"encoding": "UTF-8"}}],
        "columns": [
            {"name": "task_index", "field_name": "task_index", "pandas_type": "int64",
             "numpy_type": "int64", "metadata": None},
            {"name": "task", "field_name": "task", "pandas_type": "unicode",
             "numpy_type": "object", "metadata": None},
        ],
        "attributes": {},
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": _pandas_version(),
    }
    schema = pa.schema([pa.field("task_index", pa.int64()), pa.field("task", pa.string())],
                       metadata={b"pandas": json.dumps(meta).encode("utf8")})
    return pa.Table.from_arrays([index, _strings(list(tasks))], schema=schema)
