"""Edit LeRobot v3.0 datasets: merge, split, delete episodes, select features, rename a task.

Every operation reads its inputs with :class:`~gaitdata.lerobot.Dataset` (validated) and writes a
NEW dataset with :class:`~gaitdata.lerobot.DatasetWriter`, so the result is built in a staging
folder and renamed into place (atomic), and everything derived is recomputed from the frames, never
copied: ``index``, ``episode_index``, ``frame_index``, ``timestamp = frame_index / fps`` (s),
``task_index`` (tasks renumbered in order of first use), per-episode and global statistics, the
episodes table and the dataset card. Inputs are never modified.

Provenance (``meta/gaitdata.json``): ``sources`` is the union of the inputs' sources (a merge keeps
every source's), ``edit`` names the operation and its arguments, ``edited_from`` holds each input's
path, content hash (:func:`~gaitdata.lerobot.dataset_sha256`) and its whole former provenance
(without the per-episode table); each episode's metadata gains ``origin = {"input": k,
"episode": e}`` (input ``k`` of ``edited_from``, its old index ``e``).

Bad input (missing episodes, different features or fps, an empty result, an existing output)
raises :class:`~gaitdata.errors.ConfigError` before anything is written.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from gaitdata.lerobot._format import DEFAULT_FEATURES
from gaitdata.lerobot._staging import staging_name
from gaitdata.lerobot.reader import Dataset, dataset_sha256
from gaitdata.lerobot.writer import DatasetWriter

__all__ = [
    "EpisodePredicate",
    "delete_episodes",
    "merge_datasets",
    "parse_predicate",
    "rename_task",
    "select_features",
    "split_dataset",
]

EpisodePredicate = Callable[[Mapping[str, Any]], bool]
"""A test on one episode's metadata (``Dataset.episode_metadata(e)`` plus ``task`` and
``length``)."""


@dataclass(frozen=True)
class _Pick:
    """Episodes ``episodes`` of input ``k`` (``ds``), in this order."""

    k: int
    ds: Dataset
    episodes: list[int]


def _open(root: str | os.PathLike[str]) -> Dataset:
    return Dataset.open(root)


def _user_features(ds: Dataset) -> dict[str, dict[str, Any]]:
    return {k: v for k, v in ds.features.items() if k not in DEFAULT_FEATURES}


def _check_out(out: str | os.PathLike[str], inputs: Sequence[Dataset]) -> Path:
    p = Path(out)
    if p.exists():
        raise ConfigError(f"{p}: a file or folder already exists there; choose a new output path "
                          "(edits never overwrite)")
    for ds in inputs:
        if p.resolve() == ds.root.resolve():
            raise ConfigError(f"{p}: the output is an input; choose a new output path")
    return p


def _episode_task(ds: Dataset, ep: int, task_index: NDArray[Any]) -> str:
    used = np.unique(task_index)
    if len(used) != 1:
        tasks = [ds.tasks[int(i)] for i in used]
        raise ConfigError(f"{ds.root}: episode {ep} has {len(used)} tasks {tasks}; gait edit "
                          "writes one task per episode (split the episode first)")
    return ds.tasks[int(used[0])]


def _provenance(ds: Dataset) -> dict[str, Any]:
    meta = {k: v for k, v in ds.meta.items() if k != "episodes"}
    return {"path": str(ds.root), "sha256": dataset_sha256(ds.root), "meta": meta}


def _union_sources(inputs: Sequence[Dataset]) -> list[Any]:
    out: list[Any] = []
    for ds in inputs:
        for s in ds.meta.get("sources", []) or []:
            if s not in out:
                out.append(s)
    return out


def _common(inputs: Sequence[Dataset], key: str) -> Any:
    values = [ds.meta.get(key) for ds in inputs]
    first = values[0]
    return first if all(v == first for v in values) else None


def _write(
    out: Path,
    picks: Sequence[_Pick],
    *,
    op: dict[str, Any],
    keep: Sequence[str] | None = None,
    task_map: Mapping[str, str] | None = None,
) -> Dataset:
    """Write the episodes ``picks`` (in order) into a new dataset at ``out``."""
    inputs = list({id(p.ds): p.ds for p in picks}.values())
    all_inputs = sorted({p.k: p.ds for p in picks}.items())
    first = picks[0].ds
    feats = _user_features(first)
    if keep is not None:
        feats = {k: feats[k] for k in keep}
    if not any(p.episodes for p in picks):
        raise ConfigError(f"{out}: the edit leaves no episode; nothing was written (a LeRobot "
                          "dataset needs at least one episode)")
    meta: dict[str, Any] = {
        "sources": _union_sources(inputs),
        "edit": op,
        "edited_from": [_provenance(ds) for _, ds in all_inputs],
    }
    for key in ("mapping", "mapping_file", "license", "source_license"):
        value = _common(inputs, key)
        if value is not None:
            meta[key] = value
    names = list(feats)
    with DatasetWriter(out, fps=first.fps, features=feats, robot_type=first.info.get("robot_type"),
                       gaitdata_meta=meta) as w:
        for pick in picks:
            if not pick.episodes:
                continue
            ds = pick.ds
            order = sorted(pick.episodes)
            cols = {n: ds.to_numpy(n, episodes=order) for n in [*names, "task_index"]}
            starts: dict[int, int] = {}
            pos = 0
            for ep in order:
                lo, hi = ds.episode_bounds(ep)
                starts[ep] = pos
                pos += hi - lo
            for ep in pick.episodes:
                lo, hi = ds.episode_bounds(ep)
                a, b = starts[ep], starts[ep] + hi - lo
                task = _episode_task(ds, ep, cols["task_index"][a:b])
                if task_map:
                    task = task_map.get(task, task)
                epmeta = dict(ds.episode_metadata(ep))
                epmeta["origin"] = {"input": pick.k, "episode": ep}
                w.add_episode({n: cols[n][a:b] for n in names}, task=task, metadata=epmeta)
    return Dataset.open(out)


def _episode_list(ds: Dataset, episodes: Iterable[int], what: str) -> list[int]:
    out: list[int] = []
    bad: list[str] = []
    for e in episodes:
        if isinstance(e, bool) or not isinstance(e, int | np.integer):
            bad.append(repr(e))
        elif not 0 <= int(e) < ds.num_episodes:
            bad.append(str(int(e)))
        else:
            out.append(int(e))
    if bad:
        raise ConfigError(f"{ds.root}: {what}: episodes {', '.join(bad)} do not exist; the "
                          f"dataset has episodes 0..{ds.num_episodes - 1}")
    return sorted(set(out))


# ---------------------------------------------------------------------------- operations
def merge_datasets(
    roots: Sequence[str | os.PathLike[str]], out: str | os.PathLike[str]
) -> Dataset:
    """One dataset with every episode of ``roots``, in input order (episode indices 0..E-1).

    The inputs must have the same fps and the same features (dtype, shape, names, units).
    Tasks are renumbered in order of first use. Returns the opened result.
    """
    if len(roots) < 2:
        raise ConfigError(f"merge needs at least two datasets, got {len(roots)}")
    inputs = [_open(r) for r in roots]
    p = _check_out(out, inputs)
    problems: list[str] = []
    ref, ref_feats = inputs[0], _user_features(inputs[0])
    for ds in inputs[1:]:
        if ds.fps != ref.fps:
            problems.append(f"{ds.root}: fps {ds.fps} differs from {ref.root}'s fps {ref.fps}; "
                            "resample one of them (merge needs one frame rate)")
        feats = _user_features(ds)
        for k in sorted(set(feats) | set(ref_feats)):
            if feats.get(k) != ref_feats.get(k):
                problems.append(f"{ds.root}: feature {k!r} is {feats.get(k)!r} but "
                                f"{ref_feats.get(k)!r} in {ref.root}; merge needs the same "
                                "features (use `gait edit select` first)")
    if problems:
        raise ConfigError(problems)
    picks = [_Pick(k, ds, list(range(ds.num_episodes))) for k, ds in enumerate(inputs)]
    return _write(p, picks, op={"op": "merge", "inputs": [str(r) for r in roots]})


def delete_episodes(
    root: str | os.PathLike[str], episodes: Iterable[int], out: str | os.PathLike[str]
) -> Dataset:
    """A copy of ``root`` without ``episodes`` (the rest renumbered 0..E-1 in order)."""
    ds = _open(root)
    p = _check_out(out, [ds])
    drop = _episode_list(ds, episodes, "delete")
    keep = [e for e in range(ds.num_episodes) if e not in set(drop)]
    return _write(p, [_Pick(0, ds, keep)], op={"op": "delete", "input": str(root),
                                               "episodes": drop})


def select_features(
    root: str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    keep: Sequence[str] | None = None,
    drop: Sequence[str] | None = None,
) -> Dataset:
    """A copy of ``root`` with only the features ``keep`` (or all but ``drop``); the five default
    columns are always written."""
    ds = _open(root)
    p = _check_out(out, [ds])
    feats = list(_user_features(ds))
    if (keep is None) == (drop is None):
        raise ConfigError("select: give exactly one of keep= or drop= (feature names)")
    asked = list(keep if keep is not None else drop or [])
    unknown = [n for n in asked if n not in feats]
    if unknown:
        hint = (" (the default columns are always kept)"
                if set(unknown) & set(DEFAULT_FEATURES) else "")
        raise ConfigError(f"{ds.root}: select: no features {unknown}{hint}; features: {feats}")
    names = [f for f in feats if f in asked] if keep is not None else [
        f for f in feats if f not in asked]
    if not names:
        raise ConfigError(f"{ds.root}: select leaves no feature; keep at least one of {feats}")
    return _write(p, [_Pick(0, ds, list(range(ds.num_episodes)))], keep=names,
                  op={"op": "select", "input": str(root), "features": names})


def rename_task(
    root: str | os.PathLike[str], old: str, new: str, out: str | os.PathLike[str]
) -> Dataset:
    """A copy of ``root`` where task ``old`` is called ``new`` (if ``new`` exists, they merge)."""
    ds = _open(root)
    p = _check_out(out, [ds])
    if old not in ds.tasks:
        raise ConfigError(f"{ds.root}: rename-task: no task {old!r}; tasks: {ds.tasks}")
    if not isinstance(new, str) or not new:
        raise ConfigError(f"rename-task: the new task name must be a non-empty string, got "
                          f"{new!r}")
    return _write(p, [_Pick(0, ds, list(range(ds.num_episodes)))], task_map={old: new},
                  op={"op": "rename-task", "input": str(root), "old": old, "new": new})


_PRED = re.compile(r"^\s*([A-Za-z_][\w.]*)\s*(==|!=|<=|>=|=|<|>)\s*(.*?)\s*$")


def _value(text: str) -> Any:
    try:
        return json.loads(text)
    except ValueError:
        return text


def _lookup(meta: Mapping[str, Any], key: str) -> Any:
    cur: Any = meta
    for part in key.split("."):
        if not isinstance(cur, Mapping) or part not in cur:
            return None
        cur = cur[part]
    return cur


def parse_predicate(text: str) -> EpisodePredicate:
    """``"subject=S1"``, ``"speed_m_s>=1.2"``, ``"device.side!=left"`` -> a predicate on episode
    metadata. Operators ``= == != < <= > >=``; the value is read as JSON (numbers, ``true``,
    ``"quoted"``), else taken as a string; a dotted key looks into nested dicts. An episode that
    lacks the key never matches (not even ``!=``); an order comparison of unlike types fails."""
    m = _PRED.match(text)
    if not m:
        raise ConfigError(f"predicate {text!r} is not KEY OP VALUE (OP one of = != < <= > >=), "
                          "e.g. subject=S1 or speed_m_s>=1.2")
    key, op, raw = m.group(1), m.group(2), m.group(3)
    want = _value(raw)

    def pred(meta: Mapping[str, Any]) -> bool:
        have = _lookup(meta, key)
        if have is None:
            return False
        if op in ("=", "=="):
            return bool(have == want or str(have) == str(want))
        if op == "!=":
            return not (have == want or str(have) == str(want))
        try:
            return bool({"<": have < want, "<=": have <= want, ">": have > want,
                         ">=": have >= want}[op])
        except TypeError as err:
            raise ConfigError(f"predicate {text!r}: cannot compare {have!r} with {want!r} "
                              f"({err})") from err

    return pred


def split_dataset(
    root: str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    episodes: Iterable[int] | None = None,
    fraction: float | None = None,
    seed: int | None = None,
    by_task: bool = False,
    where: str | EpisodePredicate | None = None,
) -> dict[str, Dataset]:
    """Split ``root`` into datasets in the folder ``out`` (built beside it, renamed into place).

    Exactly one criterion:

    - ``episodes``: ``out/selected`` (those episodes) and ``out/rest``;
    - ``fraction`` in (0, 1) with ``seed``: ``out/train`` gets ``round(fraction * E)`` episodes
      drawn by ``numpy.random.default_rng(seed).permutation(E)`` (kept in their original order),
      ``out/test`` the others;
    - ``by_task``: one dataset per task, ``out/task-<task_index>`` (the card names the task);
    - ``where``: a predicate on episode metadata (see :func:`parse_predicate`; ``task`` and
      ``length`` are available as keys): ``out/match`` and ``out/rest``.

    A part that would be empty is refused (ConfigError, nothing written). Returns name -> dataset.
    """
    ds = _open(root)
    p = _check_out(out, [ds])
    given = sum(x for x in (episodes is not None, fraction is not None, by_task,
                            where is not None))
    if given != 1:
        raise ConfigError("split: give exactly one of episodes, fraction (with seed), by_task, "
                          f"where; got {given}")
    n = ds.num_episodes
    parts: dict[str, list[int]] = {}
    if episodes is not None:
        sel = _episode_list(ds, episodes, "split")
        parts = {"selected": sel, "rest": [e for e in range(n) if e not in set(sel)]}
    elif fraction is not None:
        if not (isinstance(fraction, int | float) and 0 < fraction < 1 and math.isfinite(fraction)):
            raise ConfigError(f"split: fraction {fraction!r} must be a number in (0, 1)")
        if seed is None or isinstance(seed, bool) or not isinstance(seed, int):
            raise ConfigError("split: fraction needs an int seed (the split must be reproducible)")
        k = round(fraction * n)
        perm = np.random.default_rng(seed).permutation(n)
        train = sorted(int(e) for e in perm[:k])
        parts = {"train": train, "test": [e for e in range(n) if e not in set(train)]}
    elif by_task:
        ti = ds.to_numpy("task_index")
        ep_task = [int(ti[ds.episode_bounds(e)[0] - ds.episode_bounds(0)[0]]) for e in range(n)]
        parts = {f"task-{t}": [e for e in range(n) if ep_task[e] == t]
                 for t in sorted(set(ep_task))}
    else:
        pred = parse_predicate(where) if isinstance(where, str) else where
        assert pred is not None
        ep_df = ds.episodes
        match = []
        for e in range(n):
            meta = {**ds.episode_metadata(e), "task": next(iter(ep_df["tasks"].iloc[e])),
                    "length": int(ep_df["length"].iloc[e])}
            if pred(meta):
                match.append(e)
        parts = {"match": match, "rest": [e for e in range(n) if e not in set(match)]}
    empty = [name for name, eps in parts.items() if not eps]
    if empty:
        raise ConfigError(f"{ds.root}: split: part(s) {empty} would have no episode (of {n}); "
                          "nothing was written — choose another criterion")
    op: dict[str, Any] = {"op": "split", "input": str(root)}
    staging = p.parent / staging_name(p)
    staging.mkdir(parents=True)
    try:
        for name, eps in parts.items():
            _write(staging / name, [_Pick(0, ds, eps)], op={**op, "part": name, "episodes": eps})
        os.rename(staging, p)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return {name: Dataset.open(p / name) for name in parts}
