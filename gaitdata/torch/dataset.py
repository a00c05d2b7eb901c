"""Map-style torch dataset over a LeRobot v3.0 dataset, items equal to ``LeRobotDataset``'s.

What lerobot 0.4.4 (``lerobot/datasets/lerobot_dataset.py``) returns for frame ``i`` and this
class reproduces, key for key:

- every non-video feature of the frame (``timestamp``, ``frame_index``, ``episode_index``,
  ``index``, ``task_index`` included) as a tensor: shape ``()`` for a feature of shape ``(1,)``,
  ``(k,)`` for shape ``(k,)``; floats (float32 *and* float64 columns) as ``torch.float32``,
  integers as ``torch.int64``, booleans as ``torch.bool`` (lerobot converts python values with
  ``torch.tensor``);
- for each key of ``delta_timestamps``: the frames at ``d = round(Δt·fps)`` steps from ``i``,
  stacked ``(T,)`` / ``(T, k)``, each query index clamped to the frame's episode
  ``[from, to - 1]``, and ``<key>_is_pad`` ``(T,)`` bool true where ``i + d`` left the episode;
- ``task``: the task string of ``task_index``.

``delta_timestamps`` must be multiples of ``1/fps`` within ``tolerance_s`` (lerobot's check,
default 1e-4 s). Indexing with an integer array (or list, or tensor) of ``B`` indices gathers
the batch in one numpy fancy-indexing step: the same keys with a leading ``B`` axis and
``task`` a list of ``B`` strings (what ``default_collate`` makes of ``B`` items).
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from gaitdata.lerobot import DEFAULT_FEATURES, Dataset
from gaitdata.torch.sampler import BatchSampler

__all__ = ["GaitDataset"]

_UNSUPPORTED_DTYPES = ("image", "video", "string")


def _torch() -> Any:
    try:
        import torch
    except ImportError as err:  # pragma: no cover - the torch extra is installed in CI
        raise ConfigError("gaitdata.torch needs torch: pip install 'gaitdata[torch]'") from err
    return torch


def _delta_indices(delta_timestamps: Mapping[str, Sequence[float]], fps: int,
                   tolerance_s: float, where: str) -> dict[str, NDArray[np.int64]]:
    """``{key: round(Δt·fps)}`` after lerobot's check that each Δt is a multiple of ``1/fps``."""
    problems = []
    out: dict[str, NDArray[np.int64]] = {}
    for key, deltas in delta_timestamps.items():
        ts = [float(t) for t in deltas]
        if not ts:
            problems.append(f"{where}: delta_timestamps[{key!r}] is empty; give at least one "
                            "offset in seconds, e.g. [0.0]")
            continue
        off = [t for t in ts if abs(t * fps - round(t * fps)) / fps > tolerance_s]
        if off:
            problems.append(f"{where}: delta_timestamps[{key!r}] has {off}, not multiples of "
                            f"1/fps = {1 / fps:g} s within tolerance_s={tolerance_s:g}; use "
                            f"k/{fps} s offsets")
            continue
        out[key] = np.asarray([round(t * fps) for t in ts], dtype=np.int64)
    if problems:
        raise ConfigError(problems)
    return out


def _torch_dtype_name(arr: NDArray[Any]) -> str:
    """The dtype lerobot's ``torch.tensor(python value)`` gives a column of ``arr``'s dtype."""
    if arr.dtype.kind == "b":
        return "bool"
    if arr.dtype.kind in "iu":
        return "int64"
    return "float32"


class GaitDataset:
    """A LeRobot v3.0 dataset in memory, indexed like ``LeRobotDataset`` (module docstring).

    ``root``: the dataset folder (validated by :meth:`gaitdata.lerobot.Dataset.open`).
    ``features``: the features to load (default all; the five index/timestamp columns are always
    loaded). ``delta_timestamps``: ``{feature: [Δt_s, ...]}`` windows. ``episodes``: a subset of
    episode indices (items then run over those episodes' frames, in index order).
    ``len(ds)`` frames; ``ds[i]`` an item; ``ds[indices]`` a batch; :meth:`batches` an epoch of
    batches; :meth:`frames` the ``(X, Y)`` rows behaviour cloning fits on.
    """

    def __init__(self, root: str | os.PathLike[str], features: Sequence[str] | None = None,
                 delta_timestamps: Mapping[str, Sequence[float]] | None = None, *,
                 episodes: Sequence[int] | None = None, tolerance_s: float = 1e-4) -> None:
        self.reader = Dataset.open(root)
        self.root = self.reader.root
        where = str(self.root)
        all_features = self.reader.features
        if isinstance(features, str):
            raise ConfigError(f"{where}: features is a list of names, e.g. [{features!r}]")
        wanted = set(all_features) if features is None else set(features) | set(DEFAULT_FEATURES)
        problems = [f"{where}: no feature {f!r}; features: {list(all_features)}"
                    for f in sorted(wanted - set(all_features))]
        problems += [f"{where}: feature {f!r} has dtype {all_features[f]['dtype']}, which "
                     f"GaitDataset does not load; leave it out of features="
                     for f in sorted(wanted & set(all_features))
                     if all_features[f]["dtype"] in _UNSUPPORTED_DTYPES and features is not None]
        if problems:
            raise ConfigError(problems)
        self.keys = [f for f in all_features if f in wanted
                     and all_features[f]["dtype"] not in _UNSUPPORTED_DTYPES]
        """The item's feature keys, in ``info.json`` order."""
        self.episodes = None if episodes is None else sorted({int(e) for e in episodes})
        self.delta_indices = {} if delta_timestamps is None else _delta_indices(
            delta_timestamps, self.reader.fps, float(tolerance_s), where)
        missing = [k for k in self.delta_indices if k not in self.keys]
        if missing:
            raise ConfigError(f"{where}: delta_timestamps names {missing}, not among the loaded "
                              f"features {self.keys}; add them to features= or drop them")
        self._cols: dict[str, NDArray[Any]] = {
            k: np.ascontiguousarray(self.reader.to_numpy(k, episodes=self.episodes))
            for k in self.keys
        }
        self._dtype = {k: _torch_dtype_name(a) for k, a in self._cols.items()}
        n = len(self._cols["index"])
        abs_index = self._cols["index"].astype(np.int64)
        self._rel_of_abs = np.full(self.reader.num_frames, -1, dtype=np.int64)
        self._rel_of_abs[abs_index] = np.arange(n, dtype=np.int64)
        bounds = np.asarray([self.reader.episode_bounds(e)
                             for e in range(self.reader.num_episodes)], dtype=np.int64)
        ep = self._cols["episode_index"].astype(np.int64)
        self._abs = abs_index
        self._ep_from = bounds[ep, 0] if n else np.zeros(0, dtype=np.int64)
        self._ep_to = bounds[ep, 1] if n else np.zeros(0, dtype=np.int64)
        self._tasks = np.asarray(self.reader.tasks, dtype=object)

    # ------------------------------------------------------------------ lerobot-like
    @property
    def fps(self) -> int:
        return self.reader.fps

    @property
    def features(self) -> dict[str, dict[str, Any]]:
        """The loaded features' ``info.json`` entries."""
        return {k: self.reader.features[k] for k in self.keys}

    @property
    def num_episodes(self) -> int:
        return self.reader.num_episodes if self.episodes is None else len(self.episodes)

    def __len__(self) -> int:
        return len(self._abs)

    def _rows(self, idx: Any) -> NDArray[np.int64]:
        rows = np.asarray(idx.numpy() if hasattr(idx, "numpy") else idx).astype(np.int64,
                                                                                 copy=False)
        n = len(self)
        if rows.size and (rows.min() < -n or rows.max() >= n):
            raise IndexError(f"{self.root}: index out of range for {n} frames")
        return np.where(rows < 0, rows + n, rows)

    def gather(self, rows: NDArray[np.int64]) -> dict[str, NDArray[Any]]:
        """The batch of rows ``rows (B,)`` as numpy arrays (the torch item's dtypes).

        Feature ``f`` ``(B,)`` / ``(B, k)``; a delta key ``(B, T)`` / ``(B, T, k)`` and
        ``f_is_pad (B, T)``; ``task`` ``(B,)`` object array of strings.
        """
        out: dict[str, NDArray[Any]] = {}
        pads: dict[str, NDArray[np.bool_]] = {}
        for k in self.keys:
            col = self._cols[k]
            d = self.delta_indices.get(k)
            if d is None:
                v = col[rows]
            else:
                q = self._abs[rows][:, None] + d[None, :]
                lo, hi = self._ep_from[rows][:, None], self._ep_to[rows][:, None]
                pads[f"{k}_is_pad"] = (q < lo) | (q >= hi)
                v = col[self._rel_of_abs[np.clip(q, lo, hi - 1)]]
            out[k] = v.astype(self._dtype[k], copy=False)
        out.update({f"{k}_is_pad": pads[f"{k}_is_pad"] for k in self.delta_indices})
        out["task"] = self._tasks[self._cols["task_index"][rows]]
        return out

    def __getitem__(self, idx: Any) -> dict[str, Any]:
        """``ds[i]``: one item as ``LeRobotDataset`` returns it; ``ds[indices]``: a batch."""
        torch = _torch()
        scalar = isinstance(idx, int | np.integer) or (hasattr(idx, "ndim") and idx.ndim == 0)
        rows = self._rows(np.reshape(np.asarray(idx), (1,)) if scalar else idx)
        batch = self.gather(rows)
        out: dict[str, Any] = {}
        for k, v in batch.items():
            if k == "task":
                out[k] = str(v[0]) if scalar else [str(t) for t in v]
            else:
                out[k] = torch.from_numpy(np.array(v[0]) if scalar else np.ascontiguousarray(v))
        return out

    def batches(self, batch_size: int, *, shuffle: bool = True, seed: int = 0,
                drop_last: bool = False) -> Iterator[dict[str, Any]]:
        """One pass over the frames in batches (:class:`BatchSampler` order): ``ds[indices]``."""
        for rows in BatchSampler(len(self), batch_size, shuffle=shuffle, seed=seed,
                                 drop_last=drop_last):
            yield self[rows]

    # ------------------------------------------------------------------ frames for learners
    def dim_names(self, feature: str) -> list[str] | None:
        return self.reader.dim_names(feature)

    def units(self, feature: str) -> list[str | None] | None:
        return self.reader.units(feature)

    def to_numpy(self, name: str, episodes: Sequence[int] | None = None) -> NDArray[Any]:
        """A loaded feature in its stored dtype, (N,) or (N, k), from memory."""
        if name not in self._cols:
            raise ConfigError(f"{self.root}: feature {name!r} is not loaded; loaded: {self.keys}")
        col = self._cols[name]
        if episodes is None:
            return col
        keep = np.isin(self._cols["episode_index"], np.asarray(list(episodes), dtype=np.int64))
        return col[keep]

    def frames(self, *, x: Sequence[str], y: Sequence[str]) -> Any:
        """Rows ``X (n, d_in)``, ``Y (n, d_out)`` float64 of the loaded frames
        (:func:`gaitdata.frames.select` on the in-memory columns): what
        ``learners.bc.BehaviourCloning.fit`` trains on, e.g.
        ``BehaviourCloning().fit(ds.frames(x=["observation.state"], y=["action"]))``."""
        from gaitdata.frames import select

        return select(self, x=x, y=y, episodes=self.episodes)

    def __repr__(self) -> str:
        return (f"GaitDataset({str(self.root)!r}, frames={len(self)}, "
                f"episodes={self.num_episodes}, delta_timestamps="
                f"{ {k: v.tolist() for k, v in self.delta_indices.items()} })")
