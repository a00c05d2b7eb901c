"""The LeRobot v3.0 reader: :class:`Dataset` (validates on open, reads with pyarrow).

:meth:`Dataset.open` checks every rule the real loader enforces or silently gets wrong (DESIGN.md,
"LeRobot v3.0 rules") and raises one :class:`~gaitdata.errors.DatasetFormatError` listing every
problem, one line each, naming the file and the field. Reading projects columns and, for an
episode subset, reads only the row groups that hold those episodes.

pandas is imported only where a DataFrame is returned (:attr:`Dataset.episodes`,
:meth:`Dataset.frames`) or a tasks file is not in the canonical layout: opening a dataset and its
metadata (:attr:`Dataset.episodes_table`) need pyarrow and numpy only (issue 31: `gait info`).
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from numpy.typing import NDArray

from gaitdata.errors import ConfigError, DatasetFormatError
from gaitdata.lerobot._format import (
    CODEBASE_VERSION,
    DEFAULT_FEATURES,
    DTYPES,
    GAITDATA_PATH,
    INFO_PATH,
    STATS_KEYS,
    STATS_PATH,
    TASKS_PATH,
    arrow_type,
    feature_dim_names,
)

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["Dataset"]

_EPISODE_COLUMNS = (
    "episode_index",
    "tasks",
    "length",
    "data/chunk_index",
    "data/file_index",
    "dataset_from_index",
    "dataset_to_index",
    "meta/episodes/chunk_index",
    "meta/episodes/file_index",
)
_INFO_KEYS = (
    "codebase_version",
    "robot_type",
    "total_episodes",
    "total_frames",
    "total_tasks",
    "chunks_size",
    "fps",
    "splits",
    "data_path",
    "features",
)
_TS_TOL_S = 1e-4  # lerobot's default tolerance_s


def _is_int(x: Any) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


@dataclass(frozen=True)
class _DataFile:
    rel: str
    chunk_index: int
    file_index: int
    start: int  # global row of the file's first row
    rg_starts: tuple[int, ...]  # global row of each row group's first row
    rg_rows: tuple[int, ...]

    @property
    def num_rows(self) -> int:
        return sum(self.rg_rows)


class Dataset:
    """A validated LeRobot v3.0 dataset on disk (read-only).

    Attributes: ``root``; ``info`` (info.json dict); ``features`` (name -> feature dict, defaults
    included); ``episodes`` (DataFrame, one row per episode: ``episode_index``, ``tasks``,
    ``length``, ``dataset_from_index``, ``dataset_to_index``, ``stats/…``); ``tasks`` (task strings
    in ``task_index`` order); ``stats`` (feature -> stat -> ndarray); ``meta`` (meta/gaitdata.json,
    ``{}`` when absent).
    """

    def __init__(self) -> None:  # use Dataset.open
        self.root = Path()
        self.info: dict[str, Any] = {}
        self.stats: dict[str, dict[str, NDArray[Any]]] = {}
        self.meta: dict[str, Any] = {}
        self.tasks: list[str] = []
        self._episodes_table = pa.table({})
        self._episodes_df: pd.DataFrame | None = None
        self._files: list[_DataFile] = []
        self._bounds = np.zeros((0, 2), dtype=np.int64)

    # ------------------------------------------------------------------ opening
    @classmethod
    def open(cls, root: str | os.PathLike[str]) -> Dataset:
        """Open and validate the dataset at ``root``.

        Raises :class:`DatasetFormatError` listing every problem (one line each).
        """
        ds = cls()
        ds.root = Path(root)
        problems = _Validator(ds).run()
        if problems:
            raise DatasetFormatError(problems)
        return ds

    # ------------------------------------------------------------------ properties
    @property
    def fps(self) -> int:
        """Frame rate (frames per second); ``timestamp = frame_index / fps``."""
        return int(self.info["fps"])

    @property
    def features(self) -> dict[str, dict[str, Any]]:
        features: dict[str, dict[str, Any]] = self.info["features"]
        return features

    def dim_names(self, feature: str) -> list[str] | None:
        """Per-dimension names of ``feature`` as ``info.json`` declares them (``None``: none)."""
        from gaitdata.lerobot._format import feature_dim_names

        ft = self.features.get(feature)
        return None if ft is None else feature_dim_names(ft)

    def units(self, feature: str) -> list[str | None] | None:
        """Per-dimension units of ``feature`` as declared at ingestion (``None``: none declared).

        A single declared unit applies to every dimension.
        """
        ft = self.features.get(feature)
        if ft is None or ft.get("unit") is None:
            return None
        unit = ft["unit"]
        k = int(np.prod(ft.get("shape", [1])))
        if isinstance(unit, list):
            return [None if u is None else str(u) for u in unit]
        return [str(unit)] * k

    @property
    def num_episodes(self) -> int:
        return int(self.info["total_episodes"])

    @property
    def num_frames(self) -> int:
        return int(self.info["total_frames"])

    @property
    def episodes_table(self) -> pa.Table:
        """:attr:`episodes` as the pyarrow table it is read from (no pandas)."""
        return self._episodes_table

    @property
    def episodes(self) -> pd.DataFrame:
        """One row per episode (the episodes parquet), indexed 0..E-1."""
        if self._episodes_df is None:
            self._episodes_df = self._episodes_table.to_pandas()
        return self._episodes_df

    def episode_bounds(self, ep: int) -> tuple[int, int]:
        """Global row range ``[from, to)`` of episode ``ep``."""
        self._check_episode(ep)
        lo, hi = self._bounds[ep]
        return int(lo), int(hi)

    def episode_metadata(self, ep: int) -> dict[str, Any]:
        """What was passed as ``metadata=`` for episode ``ep`` (``{}`` when none was stored)."""
        self._check_episode(ep)
        episodes = self.meta.get("episodes", {})
        value = episodes.get(str(ep), {}) if isinstance(episodes, dict) else {}
        return dict(value) if isinstance(value, dict) else {}

    def _check_episode(self, ep: Any) -> None:
        if not _is_int(ep) and not isinstance(ep, np.integer):
            raise ConfigError(f"{self.root}: episode {ep!r} must be an int")
        if not 0 <= int(ep) < self.num_episodes:
            raise ConfigError(f"{self.root}: episode {ep} does not exist; the dataset has episodes "
                              f"0..{self.num_episodes - 1}")

    # ------------------------------------------------------------------ reading
    def _resolve(self, name: str) -> tuple[str, int | None]:
        """``name`` -> (feature, dimension index or None): a feature or ``"feature.dimname"``."""
        if name in self.features:
            return name, None
        for feat in sorted(self.features, key=len, reverse=True):
            if name.startswith(feat + "."):
                dim = name[len(feat) + 1:]
                names = feature_dim_names(self.features[feat]) or []
                if dim in names:
                    return feat, names.index(dim)
        known = [
            f"{f}.{d}" for f, ft in self.features.items() for d in (feature_dim_names(ft) or [])
        ]
        raise ConfigError(
            f"{self.root / INFO_PATH}: no feature or feature dimension {name!r}; features: "
            f"{list(self.features)}; dimensions: {known}"
        )

    def _episode_list(self, episodes: Iterable[int] | int | None) -> list[int] | None:
        if episodes is None:
            return None
        eps: Iterable[Any] = (
            [episodes] if isinstance(episodes, int | np.integer) else episodes
        )
        out = []
        for ep in eps:
            self._check_episode(ep)
            out.append(int(ep))
        return sorted(set(out))

    def _read(self, columns: Sequence[str], episodes: Iterable[int] | int | None) -> pa.Table:
        """Columns ``columns`` (feature names) of the rows of ``episodes``, in index order."""
        eps = self._episode_list(episodes)
        tables: list[pa.Table] = []
        if eps is None:
            for f in self._files:
                tables.append(_read_parquet(self.root / f.rel, list(columns)))
        else:
            ranges = self._bounds[eps]  # sorted, disjoint [lo, hi) row ranges
            for f in self._files:
                lo_f, hi_f = f.start, f.start + f.num_rows
                sel = ranges[(ranges[:, 0] < hi_f) & (ranges[:, 1] > lo_f)]
                if len(sel) == 0:
                    continue
                rg_lo = np.asarray(f.rg_starts, dtype=np.int64)
                rg_hi = rg_lo + np.asarray(f.rg_rows, dtype=np.int64)
                rgs = np.flatnonzero(_overlaps(rg_lo, rg_hi, sel)).tolist()
                t = pq.ParquetFile(self.root / f.rel).read_row_groups(rgs, columns=list(columns))
                pos = np.concatenate([np.arange(rg_lo[i], rg_hi[i]) for i in rgs])
                mask = _overlaps(pos, pos + 1, sel)
                tables.append(t if mask.all() else t.filter(pa.array(mask)))
        if not tables:
            schema = pa.schema(
                [pa.field(c, arrow_type(self.features[c]["dtype"], self.features[c]["shape"]))
                 for c in columns]
            )
            return schema.empty_table()
        return pa.concat_tables(tables)

    def frames(
        self, episodes: Iterable[int] | int | None = None, columns: Sequence[str] | None = None
    ) -> pd.DataFrame:
        """Frames as a DataFrame (vector features as object columns of 1-D arrays).

        ``columns``: feature names or ``"feature.dim"`` names (a scalar column each); default all
        features. ``episodes``: an episode index or indices; default all. Rows in index order.
        """
        import pandas as pd

        names = list(columns) if columns is not None else list(self.features)
        resolved = [self._resolve(c) for c in names]
        base = list(dict.fromkeys(f for f, _ in resolved))
        table = self._read(base, episodes)
        out: dict[str, Any] = {}
        for name, (feat, dim) in zip(names, resolved, strict=True):
            if dim is None and self._width(feat) > 1:
                out[name] = table.column(feat).to_pandas()
            else:
                out[name] = self._column_numpy(table, feat, dim)
        return pd.DataFrame(out)

    def _width(self, feat: str) -> int:
        return int(self.features[feat]["shape"][0])

    def _column_numpy(self, table: pa.Table, feat: str, dim: int | None) -> NDArray[Any]:
        col = table.column(feat)
        k = self._width(feat)
        dtype = DTYPES.get(self.features[feat]["dtype"])
        if k == 1 and not pa.types.is_fixed_size_list(col.type):
            arr: NDArray[Any] = _column_to_numpy(col)
            return arr.astype(dtype, copy=False) if dtype is not None else arr
        chunks = [_chunk_to_numpy(_flat_values(c)) for c in col.chunks]
        flat = np.concatenate(chunks) if chunks else np.zeros(0, dtype=dtype)
        arr2 = flat.reshape(-1, k)
        if dtype is not None:
            arr2 = arr2.astype(dtype, copy=False)
        if dim is not None:
            return np.ascontiguousarray(arr2[:, dim])
        return arr2

    def to_numpy(self, name: str, episodes: Iterable[int] | int | None = None) -> NDArray[Any]:
        """A feature as (N,) (scalar) or (N, k) (vector); a ``"feature.dim"`` as (N,)."""
        feat, dim = self._resolve(name)
        table = self._read([feat], episodes)
        return self._column_numpy(table, feat, dim)

    def __len__(self) -> int:
        return self.num_frames

    def __repr__(self) -> str:
        return (f"Dataset({str(self.root)!r}, episodes={self.num_episodes}, "
                f"frames={self.num_frames}, fps={self.fps})")


def _numpy_dtype(t: pa.DataType) -> np.dtype[Any] | None:
    """The numpy dtype holding a fixed-width integer or floating arrow type's values, else None."""
    if pa.types.is_integer(t):
        return np.dtype(f"{'i' if pa.types.is_signed_integer(t) else 'u'}{t.bit_width // 8}")
    if pa.types.is_floating(t):
        return np.dtype(f"f{t.bit_width // 8}")
    return None


def _chunk_to_numpy(a: pa.Array) -> NDArray[Any]:
    """``a.to_numpy(zero_copy_only=False)``: a read-only view of the values buffer for integers
    and floats without nulls (pyarrow's own conversion imports pandas, ~0.5 s, when installed);
    anything else goes through pyarrow."""
    dtype = _numpy_dtype(a.type)
    if dtype is None or a.null_count:
        out: NDArray[Any] = a.to_numpy(zero_copy_only=False)
        return out
    buf = a.buffers()[1]
    if buf is None or len(a) == 0:
        return np.zeros(0, dtype=dtype)
    view: NDArray[Any] = np.frombuffer(buf, dtype=dtype, count=len(a),
                                       offset=a.offset * dtype.itemsize)
    return view


def _flat_values(a: pa.Array) -> pa.Array:
    """``a.flatten()`` of a list array: for a fixed-size list without nulls the slice of its
    values that its offset and length cover (``flatten`` imports pyarrow.compute, ~75 ms, that
    reading a vector feature does not need otherwise); anything else through ``flatten``."""
    if pa.types.is_fixed_size_list(a.type) and a.null_count == 0:
        k = a.type.list_size
        values: pa.Array = a.values.slice(a.offset * k, len(a) * k)
        return values
    flat: pa.Array = a.flatten()
    return flat


def _column_to_numpy(col: pa.ChunkedArray) -> NDArray[Any]:
    """``col.to_numpy()`` through :func:`_chunk_to_numpy` (no pandas for plain numbers)."""
    if col.num_chunks == 1:
        return _chunk_to_numpy(col.chunk(0))
    dtype = _numpy_dtype(col.type)
    if col.num_chunks == 0 and dtype is not None:
        return np.zeros(0, dtype=dtype)
    if col.num_chunks == 0 or dtype is None or col.null_count:
        out: NDArray[Any] = col.to_numpy()
        return out
    return np.concatenate([_chunk_to_numpy(c) for c in col.chunks])


def _read_parquet(path: Path, columns: list[str] | None = None) -> pa.Table:
    """One parquet file as a table, like ``pq.read_table(path, columns=columns)`` on a single
    file — but without ``pyarrow.dataset``, which ``read_table`` imports and which imports pandas
    (~0.4 s)."""
    with pq.ParquetFile(path) as pf:
        table: pa.Table = pf.read(columns=columns)
    return table


def _canonical_tasks(path: Path) -> list[str] | None:
    """The task strings of a tasks.parquet in the layout the writer (pandas) produces — one string
    column ``task`` recorded as the pandas index, one integer column ``task_index`` = 0..T-1, no
    nulls, unique tasks — read with pyarrow only; ``None`` for anything else (the caller then
    validates it with pandas and names the problems)."""
    try:
        table = _read_parquet(path)
        pandas_meta = json.loads((table.schema.metadata or {}).get(b"pandas", b"null"))
    except Exception:  # any failure: the pandas path names the problem
        return None
    if (
        not isinstance(pandas_meta, dict) or pandas_meta.get("index_columns") != ["task"]
        or table.column_names != ["task_index", "task"]
    ):
        return None
    task, index = table.column("task"), table.column("task_index")
    if (not pa.types.is_string(task.type) and not pa.types.is_large_string(task.type)) or (
        task.null_count or index.null_count or not pa.types.is_integer(index.type)
    ):
        return None
    names = [str(t) for t in task.to_pylist()]
    if len(set(names)) != len(names) or index.to_pylist() != list(range(len(names))):
        return None
    return names


def _overlaps(lo: NDArray[np.int64], hi: NDArray[np.int64], ranges: NDArray[np.int64]
              ) -> NDArray[np.bool_]:
    """Whether each interval [lo, hi) meets any of the sorted, disjoint ``ranges`` (m, 2)."""
    j = np.searchsorted(ranges[:, 1], lo, side="right")  # first range ending after lo
    ok = j < len(ranges)
    jc = np.minimum(j, len(ranges) - 1)
    out: NDArray[np.bool_] = ok & (ranges[jc, 0] < hi)
    return out


class _Validator:
    """Collects every problem of a dataset on disk, filling the :class:`Dataset` as it goes."""

    def __init__(self, ds: Dataset) -> None:
        self.ds = ds
        self.root = ds.root
        self.problems: list[str] = []
        self.fps_ok = False

    def p(self, rel: str, msg: str) -> None:
        self.problems.append(f"{self.root / rel}: {msg}")

    def run(self) -> list[str]:
        if not self.root.is_dir():
            hint = ""
            old = sorted(self.root.parent.glob(f".{self.root.name}.gaitdata-old-*"))
            if old:
                hint = (f"; an interrupted append left the previous version at {old[-1]}: "
                        f"rename it to {self.root}")
            return [f"{self.root}: no dataset there (not a directory); expected a LeRobot v3.0 "
                    f"dataset folder with meta/info.json{hint}"]
        info = self._info()
        self._gaitdata()
        if info is None:
            return self.problems
        self._tasks(info)
        self._episodes(info)
        self._stats(info)
        self._data(info)
        return self.problems

    # --------------------------------------------------------------- info.json
    def _load_json(self, rel: str) -> Any:
        path = self.root / rel
        if not path.is_file():
            self.p(rel, "missing")
            return None
        try:
            with open(path, encoding="utf-8") as f:
                return json.load(f)
        except (OSError, ValueError) as err:
            self.p(rel, f"not valid JSON ({err})")
            return None

    def _info(self) -> dict[str, Any] | None:
        info = self._load_json(INFO_PATH)
        if info is None:
            return None
        if not isinstance(info, dict):
            self.p(INFO_PATH, "top level must be a JSON object")
            return None
        missing = [k for k in _INFO_KEYS if k not in info]
        for k in missing:
            self.p(INFO_PATH, f"field {k!r} is missing")
        if info.get("codebase_version", CODEBASE_VERSION) != CODEBASE_VERSION:
            self.p(INFO_PATH, f"field 'codebase_version' is {info['codebase_version']!r}; expected "
                   f"{CODEBASE_VERSION!r} (convert older datasets with lerobot's converter)")
        fps = info.get("fps", 1)
        self.fps_ok = _is_int(fps) and fps > 0
        if not self.fps_ok:
            self.p(INFO_PATH, f"field 'fps' is {fps!r}; expected a positive int")
        for k in ("total_episodes", "total_frames", "total_tasks"):
            v = info.get(k, 0)
            if not _is_int(v) or v < 0:
                self.p(INFO_PATH, f"field {k!r} is {v!r}; expected a non-negative int")
        cs = info.get("chunks_size", 1)
        if not _is_int(cs) or cs < 1:
            self.p(INFO_PATH, f"field 'chunks_size' is {cs!r}; expected a positive int")
        dp = info.get("data_path", "")
        try:
            dp_ok = isinstance(dp, str) and bool(dp.format(chunk_index=0, file_index=0))
        except (KeyError, IndexError, ValueError):
            dp_ok = False
        if not dp_ok:
            self.p(INFO_PATH, f"field 'data_path' is {dp!r}; expected a template like "
                   "'data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet'")
        features = info.get("features")
        if not isinstance(features, dict):
            if "features" in info:
                self.p(INFO_PATH, "field 'features' must be an object name -> feature")
            return None
        ok = all([self._info_feature(name, ft) for name, ft in features.items()])
        ok = self._info_default_features(features) and ok
        splits = info.get("splits")
        total_eps = info.get("total_episodes")
        if "splits" in info and _is_int(total_eps) and splits != {"train": f"0:{total_eps}"}:
            self.p(INFO_PATH, f"field 'splits' is {splits!r}; expected "
                   f"{{'train': '0:{total_eps}'}}")
        if missing or not ok:
            return None
        self.ds.info = info
        return info

    def _info_feature(self, name: str, ft: Any) -> bool:
        """Check one entry of info.json's ``features``; False if it is unusable."""
        ok = True
        where = f"field 'features.{name}'"
        if not isinstance(ft, dict):
            self.p(INFO_PATH, f"{where} must be an object with dtype, shape, names")
            return False
        for key in ("dtype", "shape"):
            if key not in ft:
                self.p(INFO_PATH, f"field 'features.{name}.{key}' is missing")
                ok = False
        if "names" not in ft:
            self.p(INFO_PATH, f"field 'features.{name}.names' is missing "
                   "(use null for unnamed dimensions)")
        dtype, shape = ft.get("dtype"), ft.get("shape")
        if dtype in ("video", "image"):
            self.p(INFO_PATH, f"field 'features.{name}.dtype' is {dtype!r}; gaitdata reads "
                   "numeric "
                   "features only (no video or image datasets)")
            ok = False
        elif "dtype" in ft and dtype not in DTYPES:
            self.p(INFO_PATH, f"field 'features.{name}.dtype' is {dtype!r}; expected one "
                   f"of {sorted(DTYPES)}")
            ok = False
        if "shape" in ft and (not isinstance(shape, list) or len(shape) != 1
                              or not _is_int(shape[0]) or shape[0] < 1):
            self.p(INFO_PATH, f"field 'features.{name}.shape' is {shape!r}; expected [k] "
                   "with k >= 1")
            ok = False
        names = feature_dim_names(ft)
        if (isinstance(shape, list) and len(shape) == 1 and names is not None
                and len(names) != shape[0]):
            self.p(INFO_PATH, f"field 'features.{name}.names' has {len(names)} entries but "
                   f"shape is {shape}")
        return ok

    def _info_default_features(self, features: dict[str, Any]) -> bool:
        """The five default columns must be declared with their dtype and shape."""
        ok = True
        for name, dft in DEFAULT_FEATURES.items():
            ft = features.get(name)
            if ft is None:
                self.p(INFO_PATH, f"field 'features.{name}' is missing (a default column, "
                       f"{dft['dtype']} [1])")
                ok = False
            elif isinstance(ft, dict) and (ft.get("dtype") != dft["dtype"]
                                           or ft.get("shape") != dft["shape"]):
                self.p(INFO_PATH, f"field 'features.{name}' is dtype {ft.get('dtype')!r} shape "
                       f"{ft.get('shape')!r}; expected {dft['dtype']!r} {dft['shape']}")
                ok = False
        return ok

    # --------------------------------------------------------------- gaitdata.json
    def _gaitdata(self) -> None:
        if not (self.root / GAITDATA_PATH).exists():
            return
        meta = self._load_json(GAITDATA_PATH)
        if meta is None:
            return
        if not isinstance(meta, dict):
            self.p(GAITDATA_PATH, "top level must be a JSON object")
            return
        eps = meta.get("episodes", {})
        if not isinstance(eps, dict):
            self.p(GAITDATA_PATH, "field 'episodes' must be an object '<index>' -> metadata")
        self.ds.meta = meta

    # --------------------------------------------------------------- tasks.parquet
    def _tasks(self, info: dict[str, Any]) -> None:
        path = self.root / TASKS_PATH
        if not path.is_file():
            self.p(TASKS_PATH, "missing")
            return
        tasks = _canonical_tasks(path)
        if tasks is not None:  # every check below holds: the same result without pandas
            if _is_int(info.get("total_tasks")) and len(tasks) != info["total_tasks"]:
                self.p(INFO_PATH, f"field 'total_tasks' is {info['total_tasks']} but "
                       f"{TASKS_PATH} has {len(tasks)} tasks")
            self.ds.tasks = tasks
            return
        import pandas as pd

        try:
            df = pd.read_parquet(path)
        except Exception as err:  # pyarrow raises several types on a damaged file
            self.p(TASKS_PATH, f"cannot be read as parquet ({err})")
            return
        bad = False
        if list(df.columns) != ["task_index"]:
            self.p(TASKS_PATH, f"columns are {list(df.columns)}; expected exactly ['task_index'] "
                   "with the task strings as the index (named 'task')")
            bad = True
        if not all(isinstance(t, str) for t in df.index):
            self.p(TASKS_PATH, "index must hold the task strings (lerobot reads "
                   "tasks.iloc[task_index].name); found non-string index values")
            bad = True
        if df.index.name not in (None, "task"):
            self.p(TASKS_PATH, f"index is named {df.index.name!r}; expected 'task'")
        if not df.index.is_unique:
            self.p(TASKS_PATH, "task strings in the index are not unique")
        if "task_index" in df.columns:
            ti = df["task_index"].to_numpy()
            if not np.issubdtype(ti.dtype, np.integer) or not np.array_equal(
                    ti, np.arange(len(df))):
                self.p(TASKS_PATH, f"column 'task_index' is {ti.tolist()[:10]}; expected "
                       f"0..{len(df) - 1} in row order")
                bad = True
        if _is_int(info.get("total_tasks")) and len(df) != info["total_tasks"]:
            self.p(INFO_PATH, f"field 'total_tasks' is {info['total_tasks']} but "
                   f"{TASKS_PATH} has {len(df)} tasks")
        if not bad:
            self.ds.tasks = [str(t) for t in df.index]

    # --------------------------------------------------------------- episodes
    def _episodes(self, info: dict[str, Any]) -> None:
        files = sorted((self.root / "meta" / "episodes").glob("*/*.parquet"))
        rel_dir = "meta/episodes"
        if not files:
            self.p(rel_dir, "no episodes parquet files (expected chunk-000/file-000.parquet)")
            return
        tables = []
        for f in files:
            try:
                tables.append(_read_parquet(f))
            except Exception as err:
                self.p(f.relative_to(self.root).as_posix(), f"cannot be read ({err})")
                return
        try:
            table = pa.concat_tables(tables, promote_options="permissive")
        except (pa.ArrowInvalid, pa.ArrowTypeError) as err:
            self.p(rel_dir, f"episodes files have incompatible schemas ({err})")
            return
        rel = files[0].relative_to(self.root).as_posix() if len(files) == 1 else rel_dir
        missing = [c for c in _EPISODE_COLUMNS if c not in table.column_names]
        for c in missing:
            self.p(rel, f"column {c!r} is missing")
        features = info["features"]
        for name, ft in features.items():
            if ft.get("dtype") in ("video", "image"):
                continue
            for s in STATS_KEYS:
                if f"stats/{name}/{s}" not in table.column_names:
                    self.p(rel, f"column 'stats/{name}/{s}' is missing (per-episode stats of "
                           f"feature {name!r})")
        total = info["total_episodes"]
        if table.num_rows != total:
            self.p(INFO_PATH, f"field 'total_episodes' is {total} but {rel} has "
                   f"{table.num_rows} episodes (lerobot would look for the rest on the Hub)")
        if missing:
            return
        ep = _column_to_numpy(table.column("episode_index"))
        if not np.array_equal(ep, np.arange(table.num_rows)):
            self.p(rel, f"column 'episode_index' is not 0..{table.num_rows - 1} in row order")
        null_bounds = False
        for col in ("length", "dataset_from_index", "dataset_to_index"):
            if table.column(col).null_count:
                rows = [i for i, v in enumerate(table.column(col).to_pylist()) if v is None]
                self.p(rel, f"column {col!r} has no value for {len(rows)} episodes (first: "
                       f"{rows[:10]}); expected an integer per episode: restore meta/episodes "
                       "from a copy or write the dataset again")
                null_bounds = True
        if null_bounds:  # bounds and per-episode stats cannot be checked without them
            self._episode_tasks(rel, table)
            self.ds._episodes_table = table
            return
        length = _column_to_numpy(table.column("length"))
        lo = _column_to_numpy(table.column("dataset_from_index"))
        hi = _column_to_numpy(table.column("dataset_to_index"))
        bounds_ok = self._episode_bounds(rel, info, length, lo, hi)
        self._episode_tasks(rel, table)
        for name, ft in features.items():
            self._episode_stats_columns(rel, table, name, ft["shape"][0], length)
        self.ds._episodes_table = table
        if bounds_ok:
            self.ds._bounds = np.stack([lo, hi], axis=1).astype(np.int64)

    def _episode_bounds(
        self, rel: str, info: dict[str, Any], length: NDArray[Any], lo: NDArray[Any],
        hi: NDArray[Any],
    ) -> bool:
        """Episode lengths >= 1, row bounds following from them, their sum total_frames; False
        if the bounds cannot be used."""
        bounds_ok = True
        num_rows = len(length)
        if num_rows and (length < 1).any():
            self.p(rel, f"column 'length' has episodes with no frames: "
                   f"{np.flatnonzero(length < 1).tolist()[:10]}")
            bounds_ok = False
        if num_rows:
            exp_lo = np.concatenate([[0], np.cumsum(length)[:-1]])
            exp_hi = np.cumsum(length)
            for col, arr, exp in (("dataset_from_index", lo, exp_lo),
                                  ("dataset_to_index", hi, exp_hi)):
                wrong = np.flatnonzero(arr != exp)
                if len(wrong):
                    i = int(wrong[0])
                    self.p(rel, f"column {col!r} is wrong for {len(wrong)} episodes (first: "
                           f"episode {i} has {int(arr[i])}, expected {int(exp[i])} from the "
                           "lengths); wrong bounds give wrong padding silently")
                    bounds_ok = False
            n = int(length.sum())
            if n != info["total_frames"]:
                self.p(INFO_PATH, f"field 'total_frames' is {info['total_frames']} but the "
                       f"episode lengths sum to {n} (len(dataset) would be wrong)")
        return bounds_ok

    def _episode_tasks(self, rel: str, table: pa.Table) -> None:
        """Every episode's ``tasks``: a non-empty list of strings known to tasks.parquet."""
        tasks_col = table.column("tasks").to_pylist()
        known = set(self.ds.tasks)
        for i, ts in enumerate(tasks_col):
            if not isinstance(ts, list) or not ts or not all(isinstance(t, str) for t in ts):
                self.p(rel, f"column 'tasks' of episode {i} is {ts!r}; expected a non-empty "
                       "list of task strings")
            elif self.ds.tasks and not set(ts) <= known:
                self.p(rel, f"column 'tasks' of episode {i} has tasks "
                       f"{sorted(set(ts) - known)} not in {TASKS_PATH}")

    def _episode_stats_columns(
        self, rel: str, table: pa.Table, name: str, k: int, length: NDArray[Any]
    ) -> None:
        """The per-episode stats columns of feature ``name`` (width ``k``): a list of k values
        per episode (count: one, the episode's length)."""
        for s in STATS_KEYS:
            c = f"stats/{name}/{s}"
            if c not in table.column_names:
                continue
            col = table.column(c)
            want = 1 if s == "count" else k
            if not (pa.types.is_list(col.type) or pa.types.is_fixed_size_list(col.type)):
                self.p(rel, f"column {c!r} has type {col.type}; expected a list per episode")
                continue
            values = col.to_pylist()  # one list per episode (pyarrow.compute costs ~75 ms)
            lens = np.array([-1 if v is None else len(v) for v in values], dtype=np.int64)
            bad = np.flatnonzero(lens != want)
            if len(bad):
                i = int(bad[0])
                self.p(rel, f"column {c!r} of episode {i} is {col[i].as_py()!r}; expected a "
                       f"list of {want} values ({len(bad)} episodes wrong)")
            elif s == "count":
                counts = np.array([np.nan if v[0] is None else v[0] for v in values])
                bad = np.flatnonzero(counts != length)
                if len(bad):
                    i = int(bad[0])
                    self.p(rel, f"column {c!r} of episode {i} is [{int(counts[i])}]; "
                           f"expected [{int(length[i])}] (the episode length)")

    # --------------------------------------------------------------- stats.json
    def _stats(self, info: dict[str, Any]) -> None:
        stats = self._load_json(STATS_PATH)
        if stats is None:
            return
        if not isinstance(stats, dict):
            self.p(STATS_PATH, "top level must be an object feature -> stats")
            return
        out: dict[str, dict[str, NDArray[Any]]] = {}
        for name, ft in info["features"].items():
            st = stats.get(name)
            if not isinstance(st, dict):
                self.p(STATS_PATH, f"feature {name!r} has no stats")
                continue
            k = ft["shape"][0]
            for s in STATS_KEYS:
                v = st.get(s)
                want = 1 if s == "count" else k
                if v is None:
                    self.p(STATS_PATH, f"field '{name}.{s}' is missing")
                elif not isinstance(v, list) or len(v) != want:
                    self.p(STATS_PATH, f"field '{name}.{s}' is {v!r}; expected a list of {want} "
                           "values")
                elif s == "count" and v[0] != info["total_frames"]:
                    self.p(STATS_PATH, f"field '{name}.count' is {v}; expected "
                           f"[{info['total_frames']}] (total_frames)")
            out[name] = {s: np.asarray(v) for s, v in st.items() if isinstance(v, list)}
        self.ds.stats = out

    # --------------------------------------------------------------- data files
    def _data(self, info: dict[str, Any]) -> None:
        features = info["features"]
        expected = {n: ft for n, ft in features.items() if ft.get("dtype") != "video"}
        paths = sorted((self.root / "data").glob("*/*.parquet"))
        if not paths:
            self.p("data", "no data parquet files (expected chunk-000/file-000.parquet)")
            return
        files: list[_DataFile] = []
        start = 0
        cols: dict[str, list[NDArray[Any]]] = {n: [] for n in DEFAULT_FEATURES}
        schema_ok = True
        for path in paths:
            rel = path.relative_to(self.root).as_posix()
            try:
                pf = pq.ParquetFile(path)
            except Exception as err:
                self.p(rel, f"cannot be read as parquet ({err})")
                schema_ok = False
                continue
            names = pf.schema_arrow.names
            schema_ok = self._data_schema(rel, pf.schema_arrow, expected) and schema_ok
            md = pf.metadata
            rg_rows = tuple(md.row_group(i).num_rows for i in range(md.num_row_groups))
            rg_starts = tuple(int(s) for s in start + np.concatenate(
                [[0], np.cumsum(rg_rows)[:-1]]).astype(np.int64)) if rg_rows else ()
            try:
                chunk_i = int(path.parent.name.split("-")[-1])
                file_i = int(path.stem.split("-")[-1])
            except ValueError:
                self.p(rel, "name does not follow data/chunk-CCC/file-FFF.parquet")
                chunk_i, file_i = -1, -1
            files.append(_DataFile(rel, chunk_i, file_i, start, rg_starts, rg_rows))
            start += md.num_rows
            present = [n for n in DEFAULT_FEATURES if n in names]
            if len(present) == len(DEFAULT_FEATURES):
                t = pf.read(columns=present)
                for name in present:
                    cols[name].append(_column_to_numpy(t.column(name)))
        total = info["total_frames"]
        if start != total:
            self.p(INFO_PATH, f"field 'total_frames' is {total} but the data files hold {start} "
                   "rows (len(dataset) follows total_frames silently)")
        self.ds._files = files
        if not schema_ok or any(len(v) != len(files) for v in cols.values()):
            return
        arr = {n: np.concatenate(v) if v else np.zeros(0) for n, v in cols.items()}
        n = len(arr["index"])
        wrong = np.flatnonzero(arr["index"] != np.arange(n))
        if len(wrong):
            i = int(wrong[0])
            self.p(self._file_of(files, i), f"column 'index' is not 0..{n - 1} in row order "
                   f"across the sorted data files ({len(wrong)} rows differ; first at row {i}: "
                   f"{int(arr['index'][i])})")
        bounds = self.ds._bounds
        table = self.ds._episodes_table
        if len(bounds) == 0 or len(bounds) != table.num_rows or int(bounds[-1, 1]) != n:
            return
        length = bounds[:, 1] - bounds[:, 0]
        ep_ids = np.arange(len(bounds))
        exp_ep = np.repeat(ep_ids, length)
        exp_fi = np.arange(n) - np.repeat(bounds[:, 0], length)
        fps = info["fps"]
        for col, exp, what in (("episode_index", exp_ep, "the episode row bounds"),
                               ("frame_index", exp_fi, "0..length-1 within each episode")):
            bad = np.flatnonzero(arr[col] != exp)
            if len(bad):
                i = int(bad[0])
                self.p(self._file_of(files, i), f"column {col!r} disagrees with {what} in "
                       f"{len(bad)} rows (first at row {i}: {int(arr[col][i])}, expected "
                       f"{int(exp[i])})")
        bad = np.zeros(0, dtype=np.int64)
        if self.fps_ok:
            exp_ts = exp_fi / fps
            ts_err = np.abs(arr["timestamp"].astype(np.float64) - exp_ts)
            # float32 storage: allow its rounding (0.5 ulp, > 1e-4 s beyond ~2,048 s) on top
            allowed = _TS_TOL_S + np.spacing(exp_ts.astype(np.float32)).astype(np.float64)
            bad = np.flatnonzero(ts_err > allowed)
        if len(bad):
            i = int(bad[0])
            self.p(self._file_of(files, i), f"column 'timestamp' is not frame_index / fps "
                   f"(fps {fps}) in {len(bad)} rows (first at row {i}: {float(arr['timestamp'][i])}"
                   f" s, expected {exp_fi[i] / fps} s)")
        if self.ds.tasks:
            self._data_task_index(files, arr["task_index"], table, bounds)
        self._data_placement(files, table, bounds, n)

    def _data_schema(self, rel: str, schema: pa.Schema, expected: dict[str, Any]) -> bool:
        """A data file's columns: exactly the non-video features, each of its arrow type."""
        schema_ok = True
        names = schema.names
        missing = [n for n in expected if n not in names]
        extra = [n for n in names if n not in expected]
        if missing:
            self.p(rel, f"columns {missing} are missing (every non-video feature of "
                   f"{INFO_PATH} must be a column; lerobot would fail or return None)")
            schema_ok = False
        if extra:
            self.p(rel, f"columns {extra} are not features in {INFO_PATH} (columns must "
                   "equal the non-video feature names exactly)")
            schema_ok = False
        for n in names:
            if n not in expected:
                continue
            want = arrow_type(expected[n]["dtype"], expected[n]["shape"])
            got = schema.field(n).type
            if got != want:
                self.p(rel, f"column {n!r} has type {got}; expected {want} (dtype "
                       f"{expected[n]['dtype']}, shape {expected[n]['shape']})")
                schema_ok = False
        return schema_ok

    def _data_task_index(
        self, files: list[_DataFile], ti: NDArray[Any], table: pa.Table, bounds: NDArray[Any]
    ) -> None:
        """Column ``task_index`` (all rows, ``ti``): in tasks.parquet, and within each episode one
        of the episode's own tasks."""
        ntasks = len(self.ds.tasks)
        bad = np.flatnonzero((ti < 0) | (ti >= ntasks))
        if len(bad):
            i = int(bad[0])
            self.p(self._file_of(files, i), f"column 'task_index' is {int(ti[i])} at row {i}; "
                   f"expected 0..{ntasks - 1} ({TASKS_PATH})")
            return
        ep_tasks = table.column("tasks").to_pylist()
        lookup = {t: j for j, t in enumerate(self.ds.tasks)}
        for e, (lo, hi) in enumerate(bounds):
            allowed = {lookup.get(t, -1) for t in (ep_tasks[e] or [])}
            used = set(ti[lo:hi].tolist())  # not np.unique: it imports numpy.ma (issue 31)
            if not used <= allowed:
                self.p(self._file_of(files, int(lo)), f"column 'task_index' of episode "
                       f"{e} uses {sorted(used)} but the episode's tasks are "
                       f"{ep_tasks[e]!r}")

    def _data_placement(
        self, files: list[_DataFile], table: pa.Table, bounds: NDArray[Any], n: int
    ) -> None:
        """Each episode lies in the data file its episodes row names (``n``: rows in all)."""
        file_rows = np.array([f.start for f in files] + [n])
        chunk = _column_to_numpy(table.column("data/chunk_index"))
        fidx = _column_to_numpy(table.column("data/file_index"))
        for e, (lo, hi) in enumerate(bounds):
            a = int(np.searchsorted(file_rows, lo, side="right") - 1)
            b = int(np.searchsorted(file_rows, hi - 1, side="right") - 1)
            f = files[a]
            if a != b or (f.chunk_index, f.file_index) != (int(chunk[e]), int(fidx[e])):
                where = f.rel if a == b else f"{f.rel} .. {files[b].rel}"
                self.p("meta/episodes", f"episode {e}: columns 'data/chunk_index', "
                       f"'data/file_index' are ({int(chunk[e])}, {int(fidx[e])}) but its rows "
                       f"are in {where}")

    @staticmethod
    def _file_of(files: list[_DataFile], row: int) -> str:
        for f in files:
            if f.start <= row < f.start + f.num_rows:
                return f.rel
        return "data"


def dataset_sha256(root: str | os.PathLike[str]) -> str:
    """SHA-256 identifying a dataset's content: its ``meta/`` and ``data/`` files (tree hash)."""
    from gaitdata.util import tree_sha256

    return tree_sha256(Path(root), lambda rel: rel.split("/")[0] in ("meta", "data"))
