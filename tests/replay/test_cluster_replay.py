"""Closed-loop validation fanned out over a dask LocalCluster gives the local report, bit for bit:
a real policy artifact (loaded by each worker), distinct subjects, a repeated subject (whose
variability streams are numbered within a batch), and the chunk planner's invariants."""

from __future__ import annotations

import json
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import cloudpickle
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from knee_tuples import knee_tuples

import learners
from replay.simulated import validate
from replay.sweep import batch_independent, plan_chunks


class Matmul:
    """A linear policy through numpy matmul (a 1-row batch takes BLAS's matrix-vector path)."""

    def __init__(self) -> None:
        self.k = np.random.default_rng(0).normal(size=(8, 12)) * 0.01

    def predict(self, x: Any) -> Any:
        return np.asarray(x) @ self.k


class RowWise(Matmul):
    def predict(self, x: Any) -> Any:
        return (np.asarray(x)[:, :, None] * self.k[None]).sum(axis=1)


@pytest.fixture(scope="module")
def client() -> Iterator[Any]:
    import logging

    from distributed import Client, LocalCluster

    cloudpickle.register_pickle_by_value(sys.modules[__name__])  # workers lack this test module
    with LocalCluster(n_workers=2, threads_per_worker=1, silence_logs=logging.ERROR,
                      dashboard_address=None) as lc, Client(lc) as c:
        yield c


def _same(a: Any, b: Any) -> None:
    da, db = a.to_dict(max_violations=None), b.to_dict(max_violations=None)
    da.pop("elapsed_s", None)
    db.pop("elapsed_s", None)
    assert json.dumps(da, sort_keys=True) == json.dumps(db, sort_keys=True)
    ta, tb = a.trajectories, b.trajectories
    for name in ("state", "settings", "actions", "finite"):
        assert np.array_equal(getattr(ta, name), getattr(tb, name), equal_nan=True), name
    assert ta.signals.keys() == tb.signals.keys()
    for k in ta.signals:
        assert np.array_equal(ta.signals[k], tb.signals[k], equal_nan=True), k
    for w in ("first", "last"):
        for k in ta.extras[w]:
            assert np.array_equal(ta.extras[w][k], tb.extras[w][k], equal_nan=True), (w, k)


def test_artifact_on_cluster_gives_the_local_report_bit_for_bit(
    tmp_path: Path, client: Any
) -> None:
    art = learners.PhasedPolicy(base=learners.QuadraticPolicyIteration()).fit(knee_tuples())
    path = Path(art.save(tmp_path / "pi"))
    kw: dict[str, Any] = {"episodes": 7, "updates": 3, "hold_updates": 2, "seed": 11,
                          "spread": 1.0}
    _same(validate(path, "knee-fsm", **kw), validate(path, "knee-fsm", cluster=client, **kw))


def test_repeated_subject_and_set_options_on_cluster(client: Any) -> None:
    kw: dict[str, Any] = {"episodes": 6, "updates": 2, "hold_updates": 1, "seed": 4,
                          "subjects": [3, 5, 3, 3, 5, 8], "sim_config": {"cycles_per_update": 3}}
    _same(validate(RowWise(), "knee-fsm", **kw),
          validate(RowWise(), "knee-fsm", cluster=client, **kw))


def test_a_batch_dependent_policy_is_detected() -> None:
    from replay.systems.knee_fsm.problem import KNEE_FSM

    chunks = [[0], [1, 2, 3, 4]]
    assert not batch_independent(Matmul(), KNEE_FSM, chunks)
    assert batch_independent(RowWise(), KNEE_FSM, chunks)


@given(st.lists(st.integers(0, 6), min_size=1, max_size=40), st.integers(1, 8))
def test_chunks_cover_every_episode_once_and_keep_repeats_together(
    subjects: list[int], n: int
) -> None:
    chunks = plan_chunks(subjects, n)
    flat = [e for c in chunks for e in c]
    assert sorted(flat) == list(range(len(subjects)))
    assert len(chunks) <= max(1, n) and all(c == sorted(c) for c in chunks)
    owner = {subjects[e]: i for i, c in enumerate(chunks) for e in c}
    assert all(owner[subjects[e]] == i for i, c in enumerate(chunks) for e in c)


def test_cli_replay_cluster_errors_are_one_line_each(
    tmp_path: Path, run_gait: Any
) -> None:
    art = learners.PhasedPolicy(base=learners.QuadraticPolicyIteration()).fit(knee_tuples())
    path = Path(art.save(tmp_path / "pi"))
    status, _, err = run_gait("replay", path, "--cluster", "local:zero")
    assert status == 2 and err.count("\n") == 1 and "local:N" in err
    status, _, err = run_gait("replay", path, "--dataset", tmp_path, "--cluster", "local:2")
    assert status == 2 and "does not go with --dataset" in err
