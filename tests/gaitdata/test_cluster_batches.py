"""Batched cluster ingest: consecutive files are read by one task and written as one data file by
another; the dataset equals the in-process ingest (info.json, gaitdata.json, stats, episodes but
their data-file layout, frames), also when the write task runs where the reads are not cached
(the worker that read them was lost: it reads them again)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from bagfactory import write_bag
from hypothesis import given, settings
from hypothesis import strategies as st

from gaitdata import ingest
from gaitdata.lerobot import Dataset
from gaitdata.pipeline import cluster as pcluster

MAPPING: dict[str, Any] = {
    "fps": 100,
    "task": "batched walking",
    "robot_type": "knee_prosthesis",
    "features": {
        "observation.state": {
            "knee": {"topic": "/knee/joint_states", "field": "position", "key": "knee",
                     "unit": "rad"},
            "load_z": {"topic": "/load_cell", "field": "wrench.force.z", "unit": "N"},
        },
        "action": {"stiffness": {"topic": "/impedance", "field": "data[0]", "interp": "hold"}},
    },
}
_VOLATILE = {"created_utc", "updated_utc", "time_utc"}
_LAYOUT = ["data/chunk_index", "data/file_index"]
N_BAGS = 10


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    d = tmp_path_factory.mktemp("bags")
    return [write_bag(d / (f"b{i}.bag" if i % 2 else f"b{i}_mcap"), "ros1" if i % 2 else "mcap",
                      duration_s=0.4 + 0.05 * i, fast=True) for i in range(N_BAGS)]


@pytest.fixture(scope="module")
def local(tmp_path_factory: pytest.TempPathFactory, bags: list[Path]) -> Path:
    out = tmp_path_factory.mktemp("local") / "ds"
    ingest(bags, mapping=MAPPING, out=out, progress=False)
    return out


@pytest.fixture(scope="module")
def client() -> Any:
    """An in-process LocalCluster (one worker, two threads): fast to start, and the workers'
    read cache is this module's, so a test can make it forget."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as lc, distributed.Client(lc) as c:
        yield c


def _scrubbed(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _scrubbed(v) for k, v in obj.items() if k not in _VOLATILE}
    if isinstance(obj, list):
        return [_scrubbed(v) for v in obj]
    return obj


def _assert_same(a: Path, b: Path) -> None:
    def meta(root: Path, name: str) -> Any:
        return json.loads((root / "meta" / name).read_text())

    assert meta(a, "info.json") == meta(b, "info.json")
    assert _scrubbed(meta(a, "gaitdata.json")) == _scrubbed(meta(b, "gaitdata.json"))
    sa, sb = meta(a, "stats.json"), meta(b, "stats.json")
    assert sa.keys() == sb.keys()
    for feat, stats in sa.items():
        for key, v in stats.items():
            np.testing.assert_allclose(np.asarray(sb[feat][key], float), np.asarray(v, float),
                                       rtol=1e-6, atol=0, err_msg=f"{feat}/{key}")
    da, db = Dataset.open(a), Dataset.open(b)
    assert da.tasks == db.tasks
    pd.testing.assert_frame_equal(da._episodes_table.to_pandas().drop(columns=_LAYOUT),
                                  db._episodes_table.to_pandas().drop(columns=_LAYOUT),
                                  check_exact=False, rtol=1e-6)
    assert da.frames().equals(db.frames())


def _data_files(root: Path) -> int:
    return len(list((root / "data").rglob("*.parquet")))


def test_batched_cluster_ingest_equals_the_local_ingest(
    tmp_path: Path, bags: list[Path], local: Path, client: Any
) -> None:
    out = tmp_path / "c"
    ingest(bags, mapping=MAPPING, out=out, progress=False, cluster=client)
    _assert_same(local, out)
    # 10 files on 2 threads: batches of ceil(10 / 4) = 3 files (3, 3, 3, 1) -> 4 data files
    assert _data_files(out) == 4
    assert len(pcluster._READS) == 0  # every cached read was taken by its write


class _Forgetful(dict[str, Any]):
    """A read cache that has lost everything by the time the write task asks (as on a worker
    that was replaced between the read and the write)."""

    def pop(self, key: str, default: Any = None) -> Any:
        super().pop(key, None)
        return default


def test_write_task_reads_again_when_the_reads_are_not_cached(
    tmp_path: Path, bags: list[Path], local: Path, client: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(pcluster, "_READS", _Forgetful())
    out = tmp_path / "c"
    ingest(bags, mapping=MAPPING, out=out, progress=False, cluster=client)
    _assert_same(local, out)
    assert len(pcluster._READS) == 0  # the coordinator dropped what the workers kept


@settings(max_examples=60, deadline=None)
@given(n=st.integers(0, 60), threads=st.integers(1, 8), max_files=st.none() | st.integers(1, 9))
def test_batches_keep_input_order_and_bounds(n: int, threads: int, max_files: int | None) -> None:
    jobs = [pcluster.FileJob(i, f"/nonexistent/{i}", f"/nonexistent/{i}") for i in range(n)]
    batches = pcluster.make_batches(jobs, threads, "p-", max_files=max_files)
    assert [j for b in batches for j in b.jobs] == jobs
    assert len({b.key for b in batches}) == len(batches)
    per = max_files if max_files is not None else max(1, -(-n // (2 * threads)))
    assert all(1 <= len(b.jobs) <= per for b in batches)
    # greedy: every batch but the last is full (the files have no size here)
    assert all(len(b.jobs) == per for b in batches[:-1])
    if n >= 2 * threads and max_files is None:
        assert len(batches) >= threads  # a batch per thread or more (two when n divides)
