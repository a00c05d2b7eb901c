"""Frames: per-frame (X, Y) arrays selected from a dataset's features — what regressors fit.

Behaviour cloning (observation -> action) and GMR (phase, state -> robot motion) learn from
frames, not from transition tuples. :func:`select` picks the input and output columns by feature
name, keeping their names and the units the dataset declares (``Dataset.units``), and which episode
and frame every row came from::

    fr = gaitdata.frames.select(ds, x=["observation.state"], y=["action"])
    fr.X (n, d_in), fr.Y (n, d_out), fr.x_names, fr.y_units, fr.episode (n,), fr.frame_index (n,)

A column spec is a feature name (all its dimensions), ``feature.dim`` (one named dimension) or
``feature[i]`` (one dimension by index).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError, DatasetFormatError

__all__ = ["Frames", "resolve_columns", "select"]

Array = NDArray[np.float64]
_INDEX = re.compile(r"^(?P<feat>.+)\[(?P<i>\d+)\]$")


@dataclass
class Frames:
    """Rows of (X, Y): ``X`` (n, d_in), ``Y`` (n, d_out) float64; ``x_names``/``y_names`` and
    ``x_units``/``y_units`` per column (``None``: not declared); ``episode`` and ``frame_index``
    (n,) int64 say where each row came from; ``provenance`` the dataset path, hash and selection."""

    X: Array
    Y: Array
    x_names: list[str]
    y_names: list[str]
    x_units: list[str | None] = field(default_factory=list)
    y_units: list[str | None] = field(default_factory=list)
    episode: NDArray[np.int64] = field(default_factory=lambda: np.array([], dtype=np.int64))
    frame_index: NDArray[np.int64] = field(default_factory=lambda: np.array([], dtype=np.int64))
    provenance: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.X = np.atleast_2d(np.asarray(self.X, dtype=np.float64))
        self.Y = np.atleast_2d(np.asarray(self.Y, dtype=np.float64))
        n = self.X.shape[0]
        problems = []
        if self.Y.shape[0] != n:
            problems.append(f"frames: X has {n} rows, Y {self.Y.shape[0]}")
        if len(self.x_names) != self.X.shape[1] or len(self.y_names) != self.Y.shape[1]:
            problems.append(
                f"frames: {len(self.x_names)} x names for {self.X.shape[1]} columns, "
                f"{len(self.y_names)} y names for {self.Y.shape[1]} columns"
            )
        self.x_units = list(self.x_units) or [None] * self.X.shape[1]
        self.y_units = list(self.y_units) or [None] * self.Y.shape[1]
        for name in ("episode", "frame_index"):
            arr = np.asarray(getattr(self, name), dtype=np.int64).reshape(-1)
            if arr.size == 0:
                arr = np.full(n, -1, dtype=np.int64)
            if arr.shape != (n,):
                problems.append(f"frames: {name} has {arr.size} values for {n} rows")
            setattr(self, name, arr)
        if problems:
            raise DatasetFormatError(problems)

    def __len__(self) -> int:
        return int(self.X.shape[0])

    @property
    def episodes(self) -> list[int]:
        """Distinct episode indices in order of first appearance."""
        return [int(e) for e in dict.fromkeys(self.episode.tolist())]

    def take(self, rows: NDArray[Any]) -> Frames:
        """The rows selected by an index or boolean array (same names, units, provenance)."""
        return Frames(
            X=self.X[rows],
            Y=self.Y[rows],
            x_names=list(self.x_names),
            y_names=list(self.y_names),
            x_units=list(self.x_units),
            y_units=list(self.y_units),
            episode=self.episode[rows],
            frame_index=self.frame_index[rows],
            provenance=dict(self.provenance),
        )

    def select_episodes(self, episodes: Sequence[int]) -> Frames:
        return self.take(np.isin(self.episode, np.asarray(list(episodes), dtype=np.int64)))


def resolve_columns(ds: Any, specs: Sequence[str]) -> list[tuple[str, int, str, str | None]]:
    """``(feature, dim index, column name, unit)`` for every column the specs name.

    ConfigError listing every spec that names no feature or dimension of ``ds``.
    """
    out: list[tuple[str, int, str, str | None]] = []
    problems = []
    for spec in specs:
        feat, idx = spec, None
        if spec not in ds.features:
            m = _INDEX.match(spec)
            if m and m["feat"] in ds.features:
                feat, idx = m["feat"], int(m["i"])
            else:
                head, _, dim = spec.rpartition(".")
                names = ds.dim_names(head) if head in ds.features else None
                if names is not None and dim in names:
                    feat, idx = head, names.index(dim)
                else:
                    problems.append(
                        f"{ds.root}: no feature or dimension {spec!r}; features are "
                        f"{', '.join(sorted(ds.features))} (a dimension as feature.name or "
                        "feature[i])"
                    )
                    continue
        k = int(np.prod(ds.features[feat].get("shape", [1])))
        names = ds.dim_names(feat)
        units = ds.units(feat) or [None] * k
        dims = range(k) if idx is None else [idx]
        for i in dims:
            if i >= k:
                problems.append(f"{ds.root}: {spec!r}: {feat} has {k} dimensions")
                continue
            label = (
                feat
                if k == 1 and idx is None
                else (f"{feat}.{names[i]}" if names else f"{feat}[{i}]")
            )
            out.append((feat, i, label, units[i] if i < len(units) else None))
    if problems:
        raise ConfigError(problems)
    return out


def _block(ds: Any, cols: list[tuple[str, int, str, str | None]], eps: list[int] | None) -> Array:
    cache: dict[str, Array] = {}
    parts = []
    for feat, i, _, _ in cols:
        if feat not in cache:
            a = np.asarray(ds.to_numpy(feat, episodes=eps), dtype=np.float64)
            cache[feat] = a.reshape(a.shape[0], -1)
        parts.append(cache[feat][:, i])
    return np.column_stack(parts) if parts else np.zeros((0, 0))


def select(
    ds: Any, *, x: Sequence[str], y: Sequence[str], episodes: Sequence[int] | None = None
) -> Frames:
    """The frames of ``ds`` (a :class:`gaitdata.lerobot.Dataset`) with inputs ``x`` and outputs
    ``y`` (column specs, see the module docstring), optionally only ``episodes``. Rows with a
    non-finite value are kept (learners refuse or drop them, saying how many)."""
    from gaitdata.lerobot import dataset_sha256

    if isinstance(x, str) or isinstance(y, str):
        raise ConfigError(
            'frames: x and y are lists of feature names, e.g. x = ["observation.state"]'
        )
    if not x or not y:
        raise ConfigError("frames: name at least one input (x) and one output (y) feature")
    problems: list[str] = []
    resolved = []
    for specs in (x, y):
        try:
            resolved.append(resolve_columns(ds, specs))
        except ConfigError as err:
            problems += err.problems
    if problems:
        raise ConfigError(problems)
    xc, yc = resolved
    eps = None if episodes is None else [int(e) for e in episodes]
    return Frames(
        X=_block(ds, xc, eps),
        Y=_block(ds, yc, eps),
        x_names=[c[2] for c in xc],
        y_names=[c[2] for c in yc],
        x_units=[c[3] for c in xc],
        y_units=[c[3] for c in yc],
        episode=np.asarray(ds.to_numpy("episode_index", episodes=eps)).reshape(-1),
        frame_index=np.asarray(ds.to_numpy("frame_index", episodes=eps)).reshape(-1),
        provenance={
            "dataset": str(ds.root),
            "dataset_sha256": dataset_sha256(ds.root),
            "x": list(x),
            "y": list(y),
            "episodes": eps,
        },
    )
