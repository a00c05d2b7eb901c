"""The LeRobot v3.0 writer (pyarrow directly; no lerobot import).

Usage::

    features = {"observation.state": Feature("float32", (3,))}
    with DatasetWriter(root, fps=100, features=features) as w:
        w.add_episode({"observation.state": x_T_by_3}, task="walking", metadata={"subject": "S1"})

Leaving the block without an exception finalises the dataset and renames it into place atomically;
an exception (or :meth:`DatasetWriter.abort`) removes everything written and never touches an
existing dataset. ``mode="append"`` adds episodes to an existing dataset: the new state is built in
a temporary sibling folder (existing data files hard-linked, never modified), then swapped in.

Layout written (lerobot 0.4.4 v3.0)::

    root/meta/info.json                          codebase_version, fps, total_*, splits, features…
    root/meta/stats.json                         {feature: {min,max,mean,std,count,q01…q99: list}}
    root/meta/tasks.parquet                      index "task" (str), column task_index (int64)
    root/meta/episodes/chunk-000/file-000.parquet  one row per episode (bounds, tasks, stats/…)
    root/meta/gaitdata.json                      our provenance + per-episode metadata
    root/README.md                               the dataset card (gaitdata.lerobot.card)
    root/data/chunk-CCC/file-FFF.parquet         frames; one row group per episode; rollover at
                                                 ``data_file_size_mb``, ``chunks_size`` files/chunk
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import os
import shutil
import uuid
from collections.abc import Iterable, Mapping
from pathlib import Path
from types import TracebackType
from typing import Any, Literal

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from numpy.typing import ArrayLike, NDArray

from gaitdata.errors import ConfigError, DatasetFormatError
from gaitdata.lerobot._arrays import numpy_array, pylist_array, tasks_table
from gaitdata.lerobot._format import (
    CODEBASE_VERSION,
    DATA_PATH,
    DEFAULT_CHUNKS_SIZE,
    DEFAULT_DATA_FILE_SIZE_MB,
    DEFAULT_FEATURES,
    DEFAULT_VIDEO_FILE_SIZE_MB,
    EPISODES_PATH,
    GAITDATA_PATH,
    INFO_PATH,
    STATS_KEYS,
    STATS_PATH,
    TASKS_PATH,
    Feature,
    arrow_type,
    check_feature_name,
    hf_schema_metadata,
    json_default,
    next_chunk_file,
)
from gaitdata.lerobot._staging import remove_stale, staging_name
from gaitdata.lerobot._stats import aggregate_stats, episode_stats
from gaitdata.lerobot.card import CARD_PATH, dataset_card
from gaitdata.lerobot.parts import PARTS_DIR, PartSpec, WrittenPart, remove_part_folders
from gaitdata.util import VERSION, atomic_write

__all__ = ["PARTS_DIR", "DatasetWriter", "PartSpec", "WrittenPart", "write_dataset"]

_RESERVED_META = {
    "episodes",
    "format",
    "format_version",
    "toolkit_version",
    "created_utc",
    "updated_utc",
    "writes",
}
GAITDATA_FORMAT_VERSION = 1
_META_FILES = {INFO_PATH, STATS_PATH, TASKS_PATH, GAITDATA_PATH, CARD_PATH}


def _utc_now() -> str:
    return _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%S.%fZ")


def _write_json(path: Path, obj: Any) -> None:
    """Write ``obj`` as JSON by rename (a new inode: a hard-linked file in a staged append is
    replaced, never written through)."""
    text = json.dumps(obj, indent=4, ensure_ascii=False, allow_nan=False, default=json_default)
    atomic_write(path, lambda tmp: tmp.write_text(text + "\n", encoding="utf-8"))


def _jsonable(obj: Any, what: str) -> Any:
    try:
        return json.loads(json.dumps(obj, default=json_default, allow_nan=False))
    except (TypeError, ValueError) as err:
        raise ConfigError(f"{what} is not JSON-serialisable ({err}); pass plain dicts, lists, "
                          "strings and finite numbers") from err


class DatasetWriter:
    """Write episodes into a LeRobot v3.0 dataset at ``root`` (see the module docstring).

    ``fps``: positive int frame rate (timestamps are ``frame_index / fps`` s). ``features``: name ->
    :class:`Feature` (the five default columns are added). ``data_file_size_mb``: start a new data
    file when the next episode would take the current one past this size (estimated from the bytes
    per frame written so far, as lerobot). ``gaitdata_meta``: our provenance (``sources`` with
    sha256, ``mapping`` …) stored in ``meta/gaitdata.json``.
    """

    def __init__(
        self,
        root: str | os.PathLike[str],
        *,
        fps: int,
        features: Mapping[str, Feature | Mapping[str, Any]] | None,
        robot_type: str | None = None,
        mode: Literal["create", "append"] = "create",
        data_file_size_mb: float = DEFAULT_DATA_FILE_SIZE_MB,
        chunks_size: int = DEFAULT_CHUNKS_SIZE,
        gaitdata_meta: Mapping[str, Any] | None = None,
    ) -> None:
        self.root = Path(root)
        self.mode = mode
        problems: list[str] = []
        if mode not in ("create", "append"):
            problems.append(f"mode {mode!r} is invalid; expected 'create' or 'append'")
        if isinstance(fps, bool) or not isinstance(fps, int | np.integer) or fps <= 0:
            problems.append(f"fps {fps!r} must be a positive int (LeRobot timestamps are "
                            "frame_index / fps); resample the recording onto a whole-number rate")
        if not (isinstance(data_file_size_mb, int | float) and data_file_size_mb > 0):
            problems.append(f"data_file_size_mb {data_file_size_mb!r} must be a positive number")
        if isinstance(chunks_size, bool) or not isinstance(chunks_size, int) or chunks_size < 1:
            problems.append(f"chunks_size {chunks_size!r} must be a positive int")
        if robot_type is not None and not isinstance(robot_type, str):
            problems.append(f"robot_type {robot_type!r} must be a string or None")
        if features is None and mode == "create":
            problems.append("features must be given when mode='create'")
        parsed: dict[str, Feature] = {}
        for name, ft in (features or {}).items():
            msg = check_feature_name(name)
            if msg:
                problems.append(msg)
            if isinstance(ft, Feature):
                parsed[name] = ft
            elif isinstance(ft, Mapping):  # an info.json-style dict {"dtype", "shape", "names"}
                try:
                    parsed[name] = Feature.from_info(ft)
                except ConfigError as err:
                    problems += [p.replace("feature 'feature'", f"feature {name!r}")
                                 for p in err.problems]
            else:
                problems.append(f"feature {name!r}: expected a gaitdata.lerobot.Feature or a "
                                f"dict with dtype/shape/names, got {type(ft).__name__}")
        meta = dict(gaitdata_meta or {})
        clash = sorted(_RESERVED_META & set(meta))
        if clash:
            problems.append(f"gaitdata_meta keys {clash} are reserved (written by the writer); "
                            "pass per-episode metadata through add_episode(metadata=...)")
        if problems:
            raise ConfigError(problems)
        self.fps = int(fps)
        self.robot_type = robot_type
        self.data_file_size_mb = float(data_file_size_mb)
        self.chunks_size = int(chunks_size)
        self._caller_meta: dict[str, Any] = _jsonable(meta, "gaitdata_meta")
        self._features: dict[str, Feature] = parsed
        self._tmp: Path | None = None
        self._closed = False
        self._writer: pq.ParquetWriter | None = None
        self._writer_path: Path | None = None
        self._file_frames = 0
        self._chunk, self._file = 0, 0
        self._total_frames = 0
        self._n_old_episodes = 0
        self._tasks: dict[str, int] = {}
        self._ep_rows: list[dict[str, Any]] = []
        self._old_episodes: pa.Table | None = None
        self._stats: dict[str, list[dict[str, NDArray[Any]]]] = {}
        self._old_meta: dict[str, Any] | None = None
        self._old_info: dict[str, Any] | None = None
        self._ep_meta: dict[str, Any] = {}
        self._schema: pa.Schema | None = None
        self._user_info: dict[str, dict[str, Any]] | None = None
        self._part: PartSpec | None = None
        self._start()

    # ------------------------------------------------------------------ set-up
    def _start(self) -> None:
        parent = self.root.parent
        if self.mode == "create":
            if self.root.exists():
                raise ConfigError(
                    f"{self.root}: a file or dataset already exists there; pass mode='append' to "
                    "add episodes, or choose another output path"
                )
        elif not self.root.is_dir():
            raise ConfigError(f"{self.root}: no dataset to append to; use mode='create'")
        self.stale_removed: list[str] = remove_stale(self.root)  # a killed writer's litter
        tmp = parent / staging_name(self.root)
        try:
            parent.mkdir(parents=True, exist_ok=True)
            tmp.mkdir()
        except OSError as err:  # a file in the way, a read-only or virtual file system
            raise ConfigError(
                f"{self.root}: cannot create the dataset folder here ({err.strerror or err}: "
                f"{err.filename}); choose a writable output path"
            ) from err
        self._tmp = tmp
        try:
            if self.mode == "append":
                self._load_existing()
            self._schema = self._make_schema()
        except BaseException:
            self._cleanup()
            raise

    def _load_existing(self) -> None:
        from gaitdata.lerobot.reader import Dataset

        assert self._tmp is not None
        ds = Dataset.open(self.root)
        problems: list[str] = []
        if ds.fps != self.fps:
            problems.append(f"{self.root}: fps {self.fps} differs from the dataset's fps {ds.fps}")
        old_user = {k: v for k, v in ds.info["features"].items() if k not in DEFAULT_FEATURES}
        if not self._features:  # take the dataset's features, keeping their dicts verbatim
            try:
                self._features = {k: Feature.from_info(v) for k, v in old_user.items()}
            except ConfigError as err:
                raise DatasetFormatError(
                    [f"{self.root / INFO_PATH}: cannot append: {p}" for p in err.problems]
                ) from err
            self._user_info = old_user
        new_user = self._user_info or {k: v.to_info() for k, v in self._features.items()}
        if new_user != old_user:
            for k in sorted(set(old_user) | set(new_user)):
                if old_user.get(k) != new_user.get(k):
                    problems.append(
                        f"{self.root / INFO_PATH}: feature {k!r} is {old_user.get(k)!r} in the "
                        f"dataset but {new_user.get(k)!r} in this append; features must match "
                        "exactly (write a new dataset instead)"
                    )
        if self.robot_type is None:
            self.robot_type = ds.info.get("robot_type")
        if problems:
            raise ConfigError(problems)
        self._old_info = ds.info
        self._n_old_episodes = ds.num_episodes
        self._total_frames = ds.num_frames
        self._tasks = {t: i for i, t in enumerate(ds.tasks)}
        self._old_meta = ds.meta if ds.meta else None
        if ds.meta:
            self._ep_meta = dict(ds.meta.get("episodes", {}))
        self._old_episodes = ds._episodes_table
        all_names = [*self._features, *DEFAULT_FEATURES]
        for name in all_names:
            cols = {s: self._old_episodes.column(f"stats/{name}/{s}").to_pylist()
                    for s in STATS_KEYS}
            self._stats[name] = [
                {s: np.asarray(cols[s][i]) for s in STATS_KEYS}
                for i in range(self._old_episodes.num_rows)
            ]
        # carry every existing file except the metadata we rewrite (hard links: never modified)
        last = (-1, -1)
        for src in sorted(self.root.rglob("*")):
            rel = src.relative_to(self.root).as_posix()
            if src.is_dir() or rel in _META_FILES or rel.startswith("meta/episodes/"):
                continue
            dst = self._tmp / rel
            dst.parent.mkdir(parents=True, exist_ok=True)
            try:
                os.link(src, dst)
            except OSError:
                shutil.copy2(src, dst)
        for ci, fi in zip(
            self._old_episodes.column("data/chunk_index").to_pylist(),
            self._old_episodes.column("data/file_index").to_pylist(),
            strict=True,
        ):
            last = max(last, (int(ci), int(fi)))
        # new episodes go to a new data file, as lerobot does when resuming
        self._chunk, self._file = next_chunk_file(last[0], last[1], self.chunks_size)

    def _make_schema(self) -> pa.Schema:
        info_features = self._info_features()
        fields = [pa.field(n, arrow_type(f["dtype"], f["shape"])) for n, f in info_features.items()]
        return pa.schema(fields, metadata=hf_schema_metadata(info_features))

    def _info_features(self) -> dict[str, dict[str, Any]]:
        out = dict(self._user_info) if self._user_info else {
            k: v.to_info() for k, v in self._features.items()
        }
        out.update({k: {**v, "shape": list(v["shape"])} for k, v in DEFAULT_FEATURES.items()})
        return out

    # ------------------------------------------------------------------ context manager
    def __enter__(self) -> DatasetWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    @property
    def num_episodes(self) -> int:
        """Episodes in the dataset so far (existing ones included when appending)."""
        return self._n_old_episodes + len(self._ep_rows)

    # ------------------------------------------------------------------ episodes
    def _coerce(
        self, data: Mapping[str, ArrayLike], where: str
    ) -> tuple[dict[str, NDArray[Any]], int]:
        problems: list[str] = []
        missing = [k for k in self._features if k not in data]
        extra = [k for k in data if k not in self._features]
        if missing:
            problems.append(f"{where}: missing features {missing}")
        if extra:
            hint = " (the writer writes the default columns itself)" if set(extra) & set(
                DEFAULT_FEATURES) else ""
            problems.append(f"{where}: unknown features {extra}{hint}; declared: "
                            f"{list(self._features)}")
        arrays: dict[str, NDArray[Any]] = {}
        lengths: dict[str, int] = {}
        for name, ft in self._features.items():
            if name not in data:
                continue
            arr = np.asarray(data[name])
            if arr.dtype == object or arr.dtype.kind not in "biuf":
                problems.append(f"{where}: feature {name!r} has dtype {arr.dtype}; expected "
                                f"numbers castable to {ft.dtype}")
                continue
            k = ft.width
            if arr.ndim == 2 and arr.shape[1] == k:
                pass
            elif arr.ndim == 1 and k == 1:
                arr = arr.reshape(-1, 1)
            else:
                problems.append(f"{where}: feature {name!r} has shape {arr.shape}; expected "
                                f"(T, {k})" + (" or (T,)" if k == 1 else ""))
                continue
            if not np.can_cast(arr.dtype, ft.np_dtype, casting="same_kind"):
                problems.append(f"{where}: feature {name!r} has dtype {arr.dtype} which cannot be "
                                f"stored as {ft.dtype} without losing its kind; convert it first")
                continue
            arr = np.ascontiguousarray(arr, dtype=ft.np_dtype)
            if arr.dtype.kind == "f":
                bad = int(arr.size - np.count_nonzero(np.isfinite(arr)))
                if bad:
                    problems.append(f"{where}: feature {name!r} has {bad} non-finite values "
                                    "(NaN/inf); fill or drop them (LeRobot stats must be finite)")
                    continue
            arrays[name] = arr
            lengths[name] = arr.shape[0]
        if len(set(lengths.values())) > 1:
            problems.append(f"{where}: features have different lengths {lengths}; every feature "
                            "needs one row per frame")
        if lengths and min(lengths.values()) == 0:
            problems.append(f"{where}: the episode has no frames")
        if problems:
            raise ConfigError(problems)
        n = next(iter(lengths.values())) if lengths else 0
        return arrays, n

    def add_episode(
        self,
        data: Mapping[str, ArrayLike],
        *,
        task: str,
        metadata: Mapping[str, Any] | None = None,
    ) -> int:
        """Append one episode; ``data`` maps every feature to (T,) or (T, k). Returns its index."""
        if self._closed:
            raise ConfigError(f"{self.root}: the writer is closed; open a new DatasetWriter")
        ep = self.num_episodes
        where = f"episode {ep}"
        if not isinstance(task, str) or not task:
            raise ConfigError(f"{where}: task must be a non-empty string, got {task!r}")
        meta = _jsonable(dict(metadata or {}), f"{where}: metadata")
        arrays, n = self._coerce(data, where)
        task_index = self._tasks.setdefault(task, len(self._tasks))
        start = self._total_frames
        frame_index = np.arange(n, dtype=np.int64)
        arrays["timestamp"] = (frame_index / self.fps).astype(np.float32).reshape(-1, 1)
        arrays["frame_index"] = frame_index.reshape(-1, 1)
        arrays["episode_index"] = np.full((n, 1), ep, dtype=np.int64)
        arrays["index"] = np.arange(start, start + n, dtype=np.int64).reshape(-1, 1)
        arrays["task_index"] = np.full((n, 1), task_index, dtype=np.int64)

        assert self._schema is not None and self._tmp is not None
        columns: list[pa.Array] = []
        for fld in self._schema:
            arr = arrays[fld.name]
            if pa.types.is_fixed_size_list(fld.type):  # no pa.array: it imports pandas
                flat = numpy_array(arr, fld.type.value_type)
                columns.append(pa.FixedSizeListArray.from_arrays(flat, type=fld.type))
            else:
                columns.append(numpy_array(arr, fld.type))
        table = pa.Table.from_arrays(columns, schema=self._schema)
        self._roll_if_needed(n)
        if self._writer is None:
            rel = DATA_PATH.format(chunk_index=self._chunk, file_index=self._file)
            self._writer_path = self._tmp / rel
            self._writer_path.parent.mkdir(parents=True, exist_ok=True)
            self._writer = pq.ParquetWriter(
                self._writer_path,
                self._schema,
                compression="snappy",
                use_dictionary=["episode_index", "task_index"],
            )
            self._file_frames = 0
        self._writer.write_table(table, row_group_size=n)
        self._file_frames += n
        self._total_frames += n

        row: dict[str, Any] = {
            "episode_index": ep,
            "tasks": [task],
            "length": n,
            "data/chunk_index": self._chunk,
            "data/file_index": self._file,
            "dataset_from_index": start,
            "dataset_to_index": start + n,
        }
        for name in self._schema.names:
            st = episode_stats(arrays[name])
            self._stats.setdefault(name, []).append(st)
            for s in STATS_KEYS:
                row[f"stats/{name}/{s}"] = st[s].tolist()
        row["meta/episodes/chunk_index"] = 0
        row["meta/episodes/file_index"] = 0
        self._ep_rows.append(row)
        self._ep_meta[str(ep)] = meta
        return ep

    def _roll_if_needed(self, n_next: int) -> None:
        if self._writer is None or self._writer_path is None or self._file_frames == 0:
            return
        size = self._writer_path.stat().st_size
        per_frame = size / self._file_frames
        if size + per_frame * n_next >= self.data_file_size_mb * 1024 * 1024:
            self._writer.close()
            self._writer = None
            self._chunk, self._file = next_chunk_file(self._chunk, self._file, self.chunks_size)

    # ------------------------------------------------------------------ finalise
    def _episodes_table(self) -> pa.Table:
        assert self._schema is not None
        fields: list[pa.Field] = [
            pa.field("episode_index", pa.int64()),
            pa.field("tasks", pa.list_(pa.string())),
            pa.field("length", pa.int64()),
            pa.field("data/chunk_index", pa.int64()),
            pa.field("data/file_index", pa.int64()),
            pa.field("dataset_from_index", pa.int64()),
            pa.field("dataset_to_index", pa.int64()),
        ]
        for fld in self._schema:
            value_type = fld.type.value_type if pa.types.is_fixed_size_list(fld.type) else fld.type
            minmax = pa.float64() if pa.types.is_floating(value_type) else value_type
            for s in STATS_KEYS:
                t = minmax if s in ("min", "max") else pa.int64() if s == "count" else pa.float64()
                fields.append(pa.field(f"stats/{fld.name}/{s}", pa.list_(t)))
        fields += [pa.field("meta/episodes/chunk_index", pa.int64()),
                   pa.field("meta/episodes/file_index", pa.int64())]
        schema = pa.schema(fields)
        new = pa.Table.from_arrays(  # as from_pylist (which imports pandas)
            [pylist_array([r[f.name] for r in self._ep_rows], f.type) for f in schema],
            schema=schema,
        )
        if self._old_episodes is None:
            return new
        old = self._old_episodes
        zeros = numpy_array(np.zeros(old.num_rows, dtype=np.int64), pa.int64())
        old = old.set_column(old.schema.get_field_index("meta/episodes/chunk_index"),
                             "meta/episodes/chunk_index", zeros)
        old = old.set_column(old.schema.get_field_index("meta/episodes/file_index"),
                             "meta/episodes/file_index", zeros)
        try:
            return pa.concat_tables([old, new], promote_options="permissive")
        except (pa.ArrowInvalid, pa.ArrowTypeError) as err:
            raise DatasetFormatError(
                f"{self.root / 'meta/episodes'}: existing episodes table cannot be extended: {err}"
            ) from err

    def _gaitdata_json(self) -> dict[str, Any]:
        now = _utc_now()
        write: dict[str, Any] = {
            "mode": self.mode,
            "time_utc": now,
            "toolkit_version": VERSION,
            "episodes": [self._n_old_episodes, self.num_episodes],
        }
        if self._caller_meta:
            write["meta"] = self._caller_meta
        if self._old_meta is None:
            out: dict[str, Any] = {
                "format": "gaitdata",
                "format_version": GAITDATA_FORMAT_VERSION,
                "toolkit_version": VERSION,
                "created_utc": now,
                "updated_utc": now,
            }
            for k, v in self._caller_meta.items():
                out[k] = v
            out["writes"] = [write]
        else:
            out = {k: v for k, v in self._old_meta.items() if k != "episodes"}
            out["toolkit_version"] = VERSION
            out["updated_utc"] = now
            for k, v in self._caller_meta.items():
                if k == "sources" and isinstance(v, list) and isinstance(out.get(k), list):
                    out[k] = out[k] + [s for s in v if s not in out[k]]
                else:
                    out.setdefault(k, v)
            out["writes"] = [*list(out.get("writes", [])), write]
        out["episodes"] = {str(i): self._ep_meta.get(str(i), {}) for i in range(self.num_episodes)}
        return out

    def close(self) -> None:
        """Finalise: write the metadata and rename the dataset into place (atomic)."""
        if self._closed:
            return
        try:
            self._finalize()
        except BaseException:
            self.abort()
            raise
        self._closed = True

    def _finalize(self) -> None:
        assert self._tmp is not None and self._schema is not None
        if self._writer is not None:
            self._writer.close()
            self._writer = None
        if self.mode == "append" and not self._ep_rows:
            self.abort()
            return
        if self.num_episodes == 0:
            raise ConfigError(f"{self.root}: no episodes were added; nothing was written "
                              "(a LeRobot dataset needs at least one episode)")
        tmp = self._tmp
        remove_part_folders(tmp)  # a killed worker's leftovers
        episodes = self._episodes_table()
        path = tmp / EPISODES_PATH.format(chunk_index=0, file_index=0)
        path.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(episodes, path, compression="snappy")
        # as pd.DataFrame({"task_index": ...}, index=pd.Index(tasks, name="task")).to_parquet
        pq.write_table(tasks_table(list(self._tasks)), tmp / TASKS_PATH, compression="snappy")
        stats = {
            name: {s: v.tolist() for s, v in aggregate_stats(per_ep).items()}
            for name, per_ep in self._stats.items()
        }
        _write_json(tmp / STATS_PATH, stats)
        size_mb: float | int = self.data_file_size_mb
        if float(size_mb).is_integer():
            size_mb = int(size_mb)
        info: dict[str, Any] = {
            "codebase_version": CODEBASE_VERSION,
            "robot_type": self.robot_type,
            "total_episodes": self.num_episodes,
            "total_frames": self._total_frames,
            "total_tasks": len(self._tasks),
            "chunks_size": self.chunks_size,
            "data_files_size_in_mb": size_mb,
            "video_files_size_in_mb": (self._old_info or {}).get(
                "video_files_size_in_mb", DEFAULT_VIDEO_FILE_SIZE_MB),
            "fps": self.fps,
            "splits": {"train": f"0:{self.num_episodes}"},
            "data_path": DATA_PATH,
            "video_path": None,
            "features": self._info_features(),
        }
        _write_json(tmp / INFO_PATH, info)
        meta = self._gaitdata_json()
        _write_json(tmp / GAITDATA_PATH, meta)
        card = dataset_card(info, meta, list(self._tasks), list(zip(
            episodes.column("episode_index").to_pylist(),
            [t[0] for t in episodes.column("tasks").to_pylist()],
            episodes.column("length").to_pylist(), strict=True)), name=self.root.name)
        atomic_write(tmp / CARD_PATH, lambda p: p.write_text(card, encoding="utf-8"))
        self._swap()

    def _swap(self) -> None:
        assert self._tmp is not None
        if self.mode == "create":
            try:
                os.rename(self._tmp, self.root)
            except OSError as err:
                raise ConfigError(f"{self.root}: cannot move the finished dataset into place "
                                  f"({err}); nothing was written") from err
            self._tmp = None
            return
        old = self.root.parent / f".{self.root.name}.gaitdata-old-{uuid.uuid4().hex[:8]}"
        os.rename(self.root, old)
        try:
            os.rename(self._tmp, self.root)
        except BaseException:
            os.rename(old, self.root)
            raise
        self._tmp = None
        shutil.rmtree(old, ignore_errors=True)

    # ------------------------------------------------------------ data files written elsewhere
    # The part protocol (gaitdata.lerobot.parts): workers write data files into this writer's
    # staging folder through part writers (open_part / finish_part), this writer adopts them in
    # input order (adopt_part): rows, stats and metadata, never frames.
    @property
    def staging(self) -> Path:
        """The temporary folder the dataset is built in (renamed onto ``root`` by :meth:`close`)."""
        if self._tmp is None:
            raise ConfigError(f"{self.root}: the writer is closed; open a new DatasetWriter")
        return self._tmp

    def set_meta(self, key: str, value: Any) -> None:
        """Set (replace) one key of the ``gaitdata_meta`` written into ``meta/gaitdata.json``."""
        if key in _RESERVED_META:
            raise ConfigError(f"gaitdata_meta key {key!r} is reserved (written by the writer)")
        self._caller_meta[key] = _jsonable(value, f"gaitdata_meta[{key!r}]")

    @property
    def total_frames(self) -> int:
        """Frames in the dataset so far (existing ones included when appending)."""
        return self._total_frames

    @property
    def next_data_file(self) -> tuple[int, int]:
        """(chunk, file) index of the next data file this writer would start."""
        if self._writer is not None:
            return next_chunk_file(self._chunk, self._file, self.chunks_size)
        return self._chunk, self._file

    def part_spec(
        self, *, chunk_index: int, file_index: int, first_episode: int, first_frame: int, task: str
    ) -> PartSpec:
        """What a worker needs to write one data file of this dataset (picklable)."""
        tasks = dict(self._tasks)
        tasks.setdefault(task, len(tasks))
        return PartSpec(
            staging=str(self.staging),
            fps=self.fps,
            features=dict(self._features),
            user_info=self._user_info,
            robot_type=self.robot_type,
            chunks_size=self.chunks_size,
            chunk_index=chunk_index,
            file_index=file_index,
            first_episode=first_episode,
            first_frame=first_frame,
            tasks=tasks,
        )

    @classmethod
    def open_part(cls, spec: PartSpec) -> DatasetWriter:
        """A writer of the single data file ``spec`` names inside an existing staging folder."""
        part = cls(
            spec.folder(),
            fps=spec.fps,
            features=spec.features,
            robot_type=spec.robot_type,
            chunks_size=spec.chunks_size,
        )
        part.data_file_size_mb = float("inf")  # one data file per part: no rollover
        part._user_info = spec.user_info
        part._schema = part._make_schema()
        part._n_old_episodes = spec.first_episode
        part._total_frames = spec.first_frame
        part._tasks = dict(spec.tasks)
        part._chunk, part._file = spec.chunk_index, spec.file_index
        part._part = spec
        return part

    def finish_part(self) -> WrittenPart:
        """Close a part writer: move its data file into the staging folder (by rename) and return
        its episodes' rows, stats and metadata for :meth:`adopt_part`."""
        spec = self._part
        if spec is None or self._closed:
            raise ConfigError(f"{self.root}: not an open part writer (see open_part)")
        try:
            if self._writer is not None:
                self._writer.close()
                self._writer = None
            spec.publish(self._writer_path)
            part = WrittenPart(
                chunk_index=spec.chunk_index,
                file_index=spec.file_index,
                first_episode=spec.first_episode,
                first_frame=spec.first_frame,
                frames=self._total_frames - spec.first_frame,
                rows=self._ep_rows,
                stats=self._stats,
                episode_meta=self._ep_meta,
                tasks=self._tasks,
            )
        finally:
            self.abort()
        return part

    def adopt_part(self, part: WrittenPart) -> None:
        """Take over the episodes of a part written into :attr:`staging` (in input order)."""
        if self._closed or self._tmp is None:
            raise ConfigError(f"{self.root}: the writer is closed; open a new DatasetWriter")
        part.check_follows(self.root, self.num_episodes, self._total_frames)
        if not part.rows:
            return
        part.merge_into(tasks=self._tasks, rows=self._ep_rows, stats=self._stats,
                        episode_meta=self._ep_meta)
        self._total_frames += part.frames
        self._chunk, self._file = next_chunk_file(
            part.chunk_index, part.file_index, self.chunks_size
        )

    def abort(self) -> None:
        """Discard everything this writer wrote; an existing dataset is left as it was."""
        if self._writer is not None:
            with contextlib.suppress(Exception):
                self._writer.close()
            self._writer = None
        self._cleanup()
        self._closed = True

    def _cleanup(self) -> None:
        if self._tmp is not None:
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = None


def write_dataset(
    root: str | os.PathLike[str],
    episodes: Iterable[tuple[Mapping[str, ArrayLike], str] | tuple[Mapping[str, ArrayLike], str,
                                                                     Mapping[str, Any]]],
    *,
    fps: int,
    features: Mapping[str, Feature | Mapping[str, Any]] | None,
    **writer_options: Any,
) -> Any:
    """Write ``episodes`` — ``(data, task)`` or ``(data, task, metadata)`` — and open the result.

    ``writer_options`` are passed to :class:`DatasetWriter` (``mode``, ``robot_type``,
    ``data_file_size_mb``, ``chunks_size``, ``gaitdata_meta``). Returns the :class:`Dataset`.
    """
    from gaitdata.lerobot.reader import Dataset

    with DatasetWriter(root, fps=fps, features=features, **writer_options) as w:
        for ep in episodes:
            data, task = ep[0], ep[1]
            metadata = ep[2] if len(ep) > 2 else None
            w.add_episode(data, task=task, metadata=metadata)
    return Dataset.open(root)
