"""LeRobot v3.0 on-disk constants, the :class:`Feature` description and arrow type mapping.

Everything here mirrors lerobot 0.4.4 (``lerobot/datasets/utils.py``): path templates, the five
default columns, ``info.json`` keys, and how a feature's ``dtype``/``shape`` maps to a parquet
column (shape ``(1,)`` is a plain scalar column, ``(k,)`` a fixed-size list of length ``k``).
"""

from __future__ import annotations

import json
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pyarrow as pa

from gaitdata.errors import ConfigError

__all__ = [
    "CHUNK_FILE_PATTERN",
    "CODEBASE_VERSION",
    "DATA_PATH",
    "DEFAULT_CHUNKS_SIZE",
    "DEFAULT_DATA_FILE_SIZE_MB",
    "DEFAULT_FEATURES",
    "DEFAULT_VIDEO_FILE_SIZE_MB",
    "DTYPES",
    "EPISODES_PATH",
    "GAITDATA_PATH",
    "INFO_PATH",
    "STATS_KEYS",
    "STATS_PATH",
    "TASKS_PATH",
    "Feature",
    "arrow_type",
    "feature_dim_names",
    "hf_schema_metadata",
    "json_default",
    "next_chunk_file",
]

CODEBASE_VERSION = "v3.0"
DEFAULT_CHUNKS_SIZE = 1000
DEFAULT_DATA_FILE_SIZE_MB = 100.0
DEFAULT_VIDEO_FILE_SIZE_MB = 200
CHUNK_FILE_PATTERN = "chunk-{chunk_index:03d}/file-{file_index:03d}"
DATA_PATH = "data/" + CHUNK_FILE_PATTERN + ".parquet"
EPISODES_PATH = "meta/episodes/" + CHUNK_FILE_PATTERN + ".parquet"
INFO_PATH = "meta/info.json"
STATS_PATH = "meta/stats.json"
TASKS_PATH = "meta/tasks.parquet"
GAITDATA_PATH = "meta/gaitdata.json"

DTYPES: dict[str, np.dtype[Any]] = {
    "float32": np.dtype(np.float32),
    "float64": np.dtype(np.float64),
    "int64": np.dtype(np.int64),
    "bool": np.dtype(np.bool_),
}
"""Feature dtypes we write, and their numpy dtype."""

_ARROW: dict[str, pa.DataType] = {
    "float32": pa.float32(),
    "float64": pa.float64(),
    "int64": pa.int64(),
    "bool": pa.bool_(),
}

STATS_KEYS: tuple[str, ...] = (
    "min", "max", "mean", "std", "count", "q01", "q10", "q50", "q90", "q99"
)
"""Per-feature statistics lerobot 0.4.4 writes (``compute_stats.py``), in its order."""

QUANTILES: tuple[tuple[str, float], ...] = (
    ("q01", 0.01),
    ("q10", 0.10),
    ("q50", 0.50),
    ("q90", 0.90),
    ("q99", 0.99),
)

DEFAULT_FEATURES: dict[str, dict[str, Any]] = {
    "timestamp": {"dtype": "float32", "shape": [1], "names": None},
    "frame_index": {"dtype": "int64", "shape": [1], "names": None},
    "episode_index": {"dtype": "int64", "shape": [1], "names": None},
    "index": {"dtype": "int64", "shape": [1], "names": None},
    "task_index": {"dtype": "int64", "shape": [1], "names": None},
}
"""The five columns every frame has (``timestamp`` = ``frame_index / fps`` in seconds)."""

_RESERVED_EXTRA = {"dtype", "shape", "names"}


@dataclass(frozen=True)
class Feature:
    """One data column: ``dtype`` (float32|float64|int64|bool), ``shape`` (k,), dim ``names``.

    ``shape == (1,)`` is a scalar column; ``(k,)`` with ``k > 1`` a fixed-size vector. ``names``
    (length ``k``) name the dimensions, e.g. ``["knee_angle_rad", "knee_velocity_rad_s"]``.
    ``extra`` holds our additional keys stored inside the feature dict of ``info.json`` (e.g.
    ``{"unit": ["rad", "rad/s"]}``); lerobot ignores them.

    Note: lerobot 0.4.4 returns every float feature as a float32 tensor from ``dataset[i]``
    (``torch.tensor`` of the Python value), so float64 precision only survives through our reader.
    """

    dtype: str
    shape: tuple[int, ...] = (1,)
    names: list[str] | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        problems = self.problems("feature")
        if problems:
            raise ConfigError(problems)

    def problems(self, name: str) -> list[str]:
        """Every reason this feature description is invalid (empty when valid)."""
        out: list[str] = []
        if self.dtype not in DTYPES:
            out.append(
                f"feature {name!r}: dtype {self.dtype!r} is not supported; "
                f"expected one of {sorted(DTYPES)}"
            )
        shape = tuple(self.shape)
        if len(shape) != 1 or not all(
            isinstance(s, int | np.integer) and not isinstance(s, bool) and s >= 1 for s in shape
        ):
            out.append(
                f"feature {name!r}: shape {shape!r} is not supported; expected (k,) with k >= 1"
            )
        elif self.names is not None and (
            not isinstance(self.names, list | tuple) or len(self.names) != shape[0]
        ):
            out.append(
                f"feature {name!r}: names {self.names!r} must be a list of {shape[0]} strings "
                f"(one per dimension) or None"
            )
        elif self.names is not None and not all(isinstance(n, str) and n for n in self.names):
            out.append(f"feature {name!r}: names {self.names!r} must be non-empty strings")
        elif self.names is not None and len(set(self.names)) != len(self.names):
            out.append(f"feature {name!r}: names {self.names!r} are not unique")
        bad = _RESERVED_EXTRA & set(self.extra)
        if bad:
            out.append(f"feature {name!r}: extra keys {sorted(bad)} clash with the LeRobot keys")
        try:
            json.dumps(dict(self.extra), default=json_default, allow_nan=False)
        except (TypeError, ValueError) as err:
            out.append(f"feature {name!r}: extra is not JSON-serialisable: {err}")
        return out

    @property
    def width(self) -> int:
        """Number of values per frame (``shape[0]``)."""
        return int(self.shape[0])

    @property
    def np_dtype(self) -> np.dtype[Any]:
        return DTYPES[self.dtype]

    def to_info(self) -> dict[str, Any]:
        """The feature dict written into ``info.json`` (LeRobot keys first, then ``extra``)."""
        d: dict[str, Any] = {
            "dtype": self.dtype,
            "shape": [int(s) for s in self.shape],  # np.integer -> int
            "names": list(self.names) if self.names is not None else None,
        }
        for k, v in self.extra.items():
            d[k] = json.loads(json.dumps(v, default=json_default))
        return d

    @classmethod
    def from_info(cls, d: Mapping[str, Any]) -> Feature:
        """Inverse of :meth:`to_info` (raises :class:`ConfigError` on an unsupported feature)."""
        names = d.get("names")
        return cls(
            dtype=str(d.get("dtype")),
            shape=tuple(d.get("shape", ())),
            names=list(names) if isinstance(names, list) else None,
            extra={k: v for k, v in d.items() if k not in _RESERVED_EXTRA},
        )


def feature_dim_names(ft: Mapping[str, Any]) -> list[str] | None:
    """Per-dimension names of a feature dict of ``info.json`` (lists, or a dict of one list)."""
    names = ft.get("names")
    if isinstance(names, list) and all(isinstance(n, str) for n in names):
        return list(names)
    if isinstance(names, dict) and len(names) == 1:
        (inner,) = names.values()
        if isinstance(inner, list) and all(isinstance(n, str) for n in inner):
            return list(inner)
    return None


def arrow_type(dtype: str, shape: Sequence[int]) -> pa.DataType:
    """The parquet column type lerobot expects: scalar for shape (1,), else fixed-size list."""
    base = _ARROW[dtype]
    if tuple(shape) == (1,):
        return base
    return pa.list_(base, int(shape[0]))


def hf_schema_metadata(features: Mapping[str, Mapping[str, Any]]) -> dict[bytes, bytes]:
    """The ``huggingface`` parquet schema metadata of ``datasets`` (its ``Features`` JSON)."""
    hf: dict[str, Any] = {}
    for name, ft in features.items():
        value = {"dtype": ft["dtype"], "_type": "Value"}
        if list(ft["shape"]) == [1]:
            hf[name] = value
        else:
            hf[name] = {"feature": value, "length": int(ft["shape"][0]), "_type": "List"}
    return {b"huggingface": json.dumps({"info": {"features": hf}}).encode()}


def next_chunk_file(chunk_index: int, file_index: int, chunks_size: int) -> tuple[int, int]:
    """The (chunk, file) after this one: ``chunks_size`` files per chunk folder (as lerobot)."""
    if file_index >= chunks_size - 1:
        return chunk_index + 1, 0
    return chunk_index, file_index + 1


def json_default(obj: Any) -> Any:
    """``json.dumps`` fallback for numpy scalars and arrays."""
    if isinstance(obj, np.ndarray | np.generic):
        return obj.tolist()
    raise TypeError(f"object of type {type(obj).__name__} is not JSON-serialisable")


_FEATURE_NAME = re.compile(r"^[^/\s][^/]*$")


def check_feature_name(name: str) -> str | None:
    """Why ``name`` cannot be a feature name (``None`` when it can)."""
    if not isinstance(name, str) or not _FEATURE_NAME.match(name):
        return f"feature name {name!r} is invalid: it must be a non-empty string without '/'"
    if name in DEFAULT_FEATURES:
        return f"feature name {name!r} is a default column written by the writer; rename it"
    return None
