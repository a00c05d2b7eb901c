"""Closed-loop validation fanned out over a dask cluster (``gait replay … --cluster SPEC``).

The E episodes of :func:`replay.validate` (one simulated subject and one initial setting each,
for one seed) are split into chunks; each chunk runs the simulator's own
:meth:`~replay.simulator.Simulator.rollout` on a worker with that chunk's initial settings, subject
ids
and the run's simulator seed; the coordinator concatenates the chunks in episode order and
applies the gates exactly as the local run (``validate`` does that part itself).

Why that is bit-identical to the local run (checked by the tests, and by hand for every chunking
of 9 episodes of knee-fsm):

* the simulators draw per episode, not per batch: knee-fsm's subject parameters come from
  ``SeedSequence(population_seed, spawn_key=(id,))`` and its per-cycle variability from
  ``SeedSequence(seed, spawn_key=(id, occurrence))``, and its physics is element-wise over the
  batch, so an episode's trajectory does not depend on which episodes share its batch — **except**
  through ``occurrence``, which counts repeats of a subject id *within one batch*. Split naively,
  ``--subject 3 --episodes 20`` would restart the count in every chunk and change the streams.
  Hence :func:`plan_chunks` keeps every repeat of an id in one chunk, in episode order (so a run
  on one repeated subject is one chunk: correct, but not parallel).
* the policy must give each row the same output whatever the batch: a fitted learner's
  ``predict`` usually does, but numpy ``matmul`` of a 1-row batch takes BLAS's matrix-vector path
  and differs from the many-row result in the last bits (measured). Chunks are therefore at least
  2 episodes where possible, and :func:`batch_independent` checks the policy on random states with
  the planned chunks first: when it is not row-independent a warning says the result can differ
  by rounding.
"""

from __future__ import annotations

import sys
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from gaitdata.problems import ProblemSpec
from replay.gates import Trajectories
from replay.simulator import Simulator, predict_batch

__all__ = ["batch_independent", "concat_trajectories", "plan_chunks", "rollout_on_cluster"]


def plan_chunks(subjects: Sequence[int], n_chunks: int) -> list[list[int]]:
    """Episode indices in at most ``n_chunks`` chunks of similar size, every repeat of a subject id
    in one chunk, each chunk in episode order (largest groups first to the lightest chunk)."""
    groups: dict[int, list[int]] = {}
    for e, s in enumerate(subjects):
        groups.setdefault(int(s), []).append(e)
    n = max(1, min(int(n_chunks), len(groups)))
    chunks: list[list[int]] = [[] for _ in range(n)]
    for g in sorted(groups.values(), key=lambda g: (-len(g), g[0])):
        min(chunks, key=len).extend(g)
    return [sorted(c) for c in chunks if c]


def _concat(parts: list[Any], sizes: list[int], where: str) -> Any:
    """Stack per-episode values of chunks along axis 0 (dicts key by key; equal scalars kept)."""
    first = parts[0]
    if isinstance(first, dict):
        return {k: _concat([p[k] for p in parts], sizes, f"{where}.{k}") for k in first}
    if isinstance(first, np.ndarray) and first.ndim >= 1 and first.shape[0] == sizes[0]:
        return np.concatenate(parts, axis=0)
    if all(np.array_equal(np.asarray(p), np.asarray(first)) for p in parts[1:]):
        return first
    raise ConfigError(f"sweep: {where} differs between chunks and is not per episode; "
                      "run this simulator without --cluster")


def concat_trajectories(parts: Sequence[Trajectories], chunks: Sequence[Sequence[int]]
                        ) -> Trajectories:
    """The chunks' trajectories as one run of E episodes in episode order."""
    order = np.argsort(np.concatenate([np.asarray(c, dtype=np.int64) for c in chunks]),
                       kind="stable")
    sizes = [len(c) for c in chunks]

    def cat(values: list[Any], where: str) -> Any:
        joined = _concat(values, sizes, where)
        return _reorder(joined, order, len(order))

    return Trajectories(
        state=cat([p.state for p in parts], "state"),
        settings=cat([p.settings for p in parts], "settings"),
        actions=cat([p.actions for p in parts], "actions"),
        signals=cat([p.signals for p in parts], "signals"),
        finite=None if parts[0].finite is None else cat([p.finite for p in parts], "finite"),
        extras=cat([p.extras for p in parts], "extras"),
    )


def _reorder(value: Any, order: NDArray[np.int64], n: int) -> Any:
    if isinstance(value, dict):
        return {k: _reorder(v, order, n) for k, v in value.items()}
    if isinstance(value, np.ndarray) and value.ndim >= 1 and value.shape[0] == n:
        return value[order]
    return value


def batch_independent(policy: Any, spec: ProblemSpec, chunks: Sequence[Sequence[int]]) -> bool:
    """Whether ``policy`` gives the rows of a batch of random states the same outputs, bit for
    bit, when called on the planned chunks instead of the whole batch."""
    n = sum(len(c) for c in chunks)
    x = np.random.default_rng(0).standard_normal((n, spec.n_state)) * 0.1
    whole = predict_batch(policy, x, spec)
    for c in chunks:
        part = predict_batch(policy, x[list(c)], spec)
        if not np.array_equal(part, whole[list(c)], equal_nan=True):
            return False
    return True


def _rollout_chunk(
    policy: Any,
    sim: str | Simulator,
    sim_config: Mapping[str, Any] | None,
    initial: NDArray[np.float64],
    n_updates: int,
    seed: int,
    subjects: list[int],
    spec: ProblemSpec,
) -> Trajectories:
    """Worker: the simulator's own rollout of one chunk (policy artifacts loaded here)."""
    if isinstance(policy, str | Path):
        from learners import load

        policy = load(policy)
    if isinstance(sim, str):
        from replay.simulators import make

        simulator = make(sim, sim_config)
    else:
        simulator = sim
    return simulator.rollout(policy, initial=initial, n_updates=n_updates, seed=seed,
                             subjects=subjects, spec=spec)


def rollout_on_cluster(
    cluster: str | Any,
    policy: Any,
    sim: str | Simulator,
    sim_config: Mapping[str, Any] | None,
    *,
    resolved_policy: Any,
    initial: NDArray[np.float64],
    n_updates: int,
    seed: int,
    subjects: Sequence[int] | None,
    spec: ProblemSpec,
    progress: bool = False,
) -> Trajectories:
    """:meth:`Simulator.rollout` of E = ``len(initial)`` episodes, in chunks on ``cluster``.

    ``policy``: what to send (an artifact path is loaded on each worker, from a file system they
    share; an object is pickled); ``resolved_policy``: the loaded policy (for the batch check).
    ``sim``: a registered name (built on the worker with ``sim_config``) or an instance.
    """
    from tqdm import tqdm

    from gaitdata.cluster import connect

    init = np.asarray(initial, dtype=np.float64)
    n_ep = init.shape[0]
    ids = list(range(n_ep)) if subjects is None else [int(s) for s in subjects]
    send = str(Path(policy).resolve()) if isinstance(policy, str | Path) else policy
    with connect(cluster, announce=progress) as session:
        distributed = sys.modules["distributed"]
        n_chunks = min(2 * session.n_threads, max(1, n_ep // 2))
        chunks = plan_chunks(ids, n_chunks)
        if not batch_independent(resolved_policy, spec, chunks):
            warnings.warn(
                f"policy {type(resolved_policy).__name__}: its outputs for a row depend on the "
                "batch it is in (last-bit rounding); the cluster run can differ from the local "
                "run by rounding", RuntimeWarning, stacklevel=2)
        futures = [
            session.client.submit(_rollout_chunk, send, sim, sim_config, init[c], n_updates,
                                  seed, [ids[e] for e in c], spec, pure=False, priority=-i)
            for i, c in enumerate(chunks)
        ]
        index = {f.key: i for i, f in enumerate(futures)}
        parts: list[Trajectories | None] = [None] * len(chunks)
        bar = tqdm(total=n_ep, desc="replay", unit="episode", file=sys.stderr,
                   disable=not progress or not sys.stderr.isatty(), leave=False)
        try:
            for fut in distributed.as_completed(futures):
                i = index[fut.key]
                parts[i] = fut.result()
                bar.update(len(chunks[i]))
        except BaseException:
            session.client.cancel(futures, force=True)
            raise
        finally:
            bar.close()
    done = [p for p in parts if p is not None]
    if len(done) != len(chunks):  # pragma: no cover - as_completed yields every future
        raise ConfigError(f"sweep: {len(done)} of {len(chunks)} chunks came back")
    return concat_trajectories(done, chunks)
