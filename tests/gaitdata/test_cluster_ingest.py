"""Ingest on dask.distributed equals the local ingest: a real scheduler + two workers started with
``dask scheduler`` / ``dask worker`` on 127.0.0.1 (killed by pid at the end), and a LocalCluster.
A worker killed mid-ingest changes nothing; a bad file fails the ingest (or is skipped) and
leaves nothing behind."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from bagfactory import write_bag

from gaitdata import SourceError, ingest
from gaitdata.lerobot import Dataset

REPO = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
MAPPING: dict[str, Any] = {
    "fps": 100,
    "task": "cluster walking",
    "robot_type": "knee_prosthesis",
    "features": {
        "observation.state": {
            "knee": {"topic": "/knee/joint_states", "field": "position", "key": "knee",
                     "unit": "rad"},
            "load_z": {"topic": "/load_cell", "field": "wrench.force.z", "unit": "N"},
            "gyro_y": {"topic": "/imu", "field": "angular_velocity.y", "unit": "rad/s"},
        },
        "action": {"stiffness": {"topic": "/impedance", "field": "data[0]", "interp": "hold"}},
    },
}
_VOLATILE = {"created_utc", "updated_utc", "time_utc"}
_LAYOUT = {"data/chunk_index", "data/file_index"}  # one data file per source on the cluster


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _wait_for(cond: Callable[[], bool], timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            raise TimeoutError(f"{what} within {timeout_s} s")
        time.sleep(0.05)


class DaskProcs:
    """``dask scheduler`` + ``dask worker`` processes on loopback, stopped by pid."""

    def __init__(self, cwd: Path, n_workers: int) -> None:
        self.port = _free_port()
        self.address = f"tcp://127.0.0.1:{self.port}"
        env = {**os.environ, "PYTHONPATH": str(REPO)}
        self._popen: dict[str, Any] = {"cwd": cwd, "env": env, "stdout": subprocess.DEVNULL,
                                       "stderr": subprocess.DEVNULL}
        self.procs = [subprocess.Popen(
            [str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(self.port),
             "--no-dashboard", "--no-show"], **self._popen)]
        for _ in range(n_workers):
            self.add_worker()
        from distributed import Client

        self.client = Client(self.address, timeout="60s")
        self.client.wait_for_workers(n_workers, timeout=60)

    def add_worker(self) -> subprocess.Popen[bytes]:
        p = subprocess.Popen(
            [str(BIN / "dask"), "worker", self.address, "--host", "127.0.0.1", "--nthreads", "1",
             "--no-nanny", "--no-dashboard", "--death-timeout", "60"], **self._popen)
        self.procs.append(p)
        return p

    def n_workers(self) -> int:
        return len(self.client.scheduler_info()["workers"])

    def stop(self) -> None:
        self.client.close()
        for p in self.procs:  # by pid; only the processes started here
            if p.poll() is None:
                os.kill(p.pid, signal.SIGKILL)
            p.wait(timeout=30)


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    d = tmp_path_factory.mktemp("bags")
    out = []
    for i in range(4):
        fmt = "mcap" if i % 2 else "ros1"
        name = f"s{i}_mcap" if fmt == "mcap" else f"s{i}.bag"
        out.append(write_bag(d / name, fmt, duration_s=0.6 + 0.15 * i, fast=True))
    return out


@pytest.fixture(scope="module")
def local(tmp_path_factory: pytest.TempPathFactory, bags: list[Path]) -> Path:
    """The local (in-process) ingest of ``bags``: the reference."""
    out = tmp_path_factory.mktemp("local") / "ds"
    ds = ingest(bags, mapping=MAPPING, out=out, progress=False)
    assert ds.num_episodes == len(bags)
    return out


@pytest.fixture(scope="module")
def external(tmp_path_factory: pytest.TempPathFactory) -> Iterator[DaskProcs]:
    procs = DaskProcs(tmp_path_factory.mktemp("workers-cwd"), 2)
    try:
        yield procs
    finally:
        procs.stop()


def _gaitdata_json(root: Path) -> Any:
    def scrub(obj: Any) -> Any:
        if isinstance(obj, dict):
            return {k: scrub(v) for k, v in obj.items() if k not in _VOLATILE}
        if isinstance(obj, list):
            return [scrub(v) for v in obj]
        return obj

    return scrub(json.loads((root / "meta" / "gaitdata.json").read_text()))


def assert_same_dataset(a: Path, b: Path) -> None:
    """info.json, tasks, gaitdata.json (but times) equal; episodes (but the data file layout) and
    frame values equal; stats to 1e-6 relative."""
    for name in ("info.json",):
        assert json.loads((a / "meta" / name).read_text()) == json.loads(
            (b / "meta" / name).read_text())
    assert _gaitdata_json(a) == _gaitdata_json(b)
    sa, sb = (json.loads((r / "meta" / "stats.json").read_text()) for r in (a, b))
    assert sa.keys() == sb.keys()
    for feat, stats in sa.items():
        assert stats.keys() == sb[feat].keys()
        for key, v in stats.items():
            np.testing.assert_allclose(np.asarray(sb[feat][key], float), np.asarray(v, float),
                                       rtol=1e-6, atol=0, err_msg=f"{feat}/{key}")
    da, db = Dataset.open(a), Dataset.open(b)
    assert da.tasks == db.tasks
    ea = da._episodes_table.to_pandas().drop(columns=sorted(_LAYOUT))
    eb = db._episodes_table.to_pandas().drop(columns=sorted(_LAYOUT))
    pd.testing.assert_frame_equal(ea, eb, check_exact=False, rtol=1e-6)
    assert da.frames().equals(db.frames())


def test_scheduler_workers_and_local_cluster_equal_local_ingest(
    tmp_path: Path, bags: list[Path], local: Path, external: DaskProcs
) -> None:
    ingest(bags, mapping=MAPPING, out=tmp_path / "ext", progress=False, cluster=external.address)
    ingest(bags, mapping=MAPPING, out=tmp_path / "lc", progress=False, cluster="local:2")
    assert_same_dataset(local, tmp_path / "ext")
    assert_same_dataset(local, tmp_path / "lc")
    # one data file per source on the cluster, in input order
    files = sorted(p.name for p in (tmp_path / "ext" / "data" / "chunk-000").iterdir())
    assert files == [f"file-{i:03d}.parquet" for i in range(len(bags))]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ext", "lc"]


def test_worker_killed_mid_ingest_still_gives_the_local_dataset(
    tmp_path: Path, bags: list[Path], local: Path, external: DaskProcs
) -> None:
    """A third worker joins, runs ingest tasks and is killed (SIGKILL by pid) while it runs one:
    its tasks are rerun on the others and the dataset is still the local one."""
    victim = external.add_worker()
    _wait_for(lambda: external.n_workers() == 3, 60, "the third worker to join")
    addr = next(a for a, pid in external.client.run(os.getpid).items() if pid == victim.pid)
    killed: list[int] = []

    def ours_running() -> bool:
        running = external.client.run(
            lambda dask_worker: [str(t.key) for t in dask_worker.state.executing], workers=[addr]
        )
        return any("gait-ingest" in k for k in running.get(addr, []))

    def killer() -> None:
        _wait_for(ours_running, 60, "the third worker to run an ingest task")
        os.kill(victim.pid, signal.SIGKILL)
        killed.append(victim.pid)

    t = threading.Thread(target=killer, daemon=True)
    t.start()
    ingest(bags, mapping=MAPPING, out=tmp_path / "ext", progress=False, cluster=external.address)
    t.join(timeout=60)
    assert killed == [victim.pid] and victim.wait(timeout=30) == -signal.SIGKILL
    _wait_for(lambda: external.n_workers() == 2, 60, "the scheduler to drop the killed worker")
    assert_same_dataset(local, tmp_path / "ext")


def _damaged(path: Path) -> Path:
    write_bag(path, "ros1", duration_s=0.5, fast=True, compression="lz4")
    b = bytearray(path.read_bytes())
    for i in range(len(b) // 3, len(b) // 3 + 64):
        b[i] ^= 0xFF
    path.write_bytes(bytes(b))
    return path


def test_bad_file_fails_with_its_line_and_writes_nothing_or_is_skipped(
    tmp_path: Path, bags: list[Path], external: DaskProcs
) -> None:
    bad = _damaged(tmp_path / "bad.bag")
    files = [bags[0], bad, bags[1]]
    with pytest.raises(SourceError) as exc:
        ingest(files, mapping=MAPPING, out=tmp_path / "o", progress=False,
               cluster=external.address)
    assert len(exc.value.problems) == 1 and str(bad) in exc.value.problems[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.bag"]  # no output, no staging

    from gaitdata.pipeline import ingest_with_summary

    ds, summary = ingest_with_summary(files, mapping=MAPPING, out=tmp_path / "o", progress=False,
                                      cluster=external.address, skip_bad=True)
    assert [s["path"] for s in summary.skipped] == [str(bad)]
    assert "skipped (bad input): 1 file(s)" in summary.lines()
    ingest([bags[0], bags[1]], mapping=MAPPING, out=tmp_path / "good", progress=False)
    assert ds.num_episodes == 2
    meta = _gaitdata_json(tmp_path / "o")
    assert [s["path"] for s in meta["skipped"]] == [str(bad)]
    assert [s["path"] for s in meta["sources"]] == [str(bags[0]), str(bags[1])]
    assert Dataset.open(tmp_path / "o").frames().equals(Dataset.open(tmp_path / "good").frames())


def test_cluster_spec_errors_are_one_line(tmp_path: Path, bags: list[Path]) -> None:
    from gaitdata import ConfigError

    for spec, needle in [("local:0", "positive number"), ("spark://x", "expected local:N")]:
        with pytest.raises(ConfigError) as exc:
            ingest(bags[:1], mapping=MAPPING, out=tmp_path / "o", progress=False, cluster=spec)
        assert needle in str(exc.value) and len(exc.value.problems) == 1
    with pytest.raises(ConfigError, match="goes with cluster"):
        ingest(bags[:1], mapping=MAPPING, out=tmp_path / "o", progress=False, skip_bad=True)
    assert list(tmp_path.iterdir()) == []


def test_ctrl_c_cancels_the_cluster_tasks_and_leaves_nothing(
    tmp_path: Path, bags: list[Path], external: DaskProcs, monkeypatch: pytest.MonkeyPatch
) -> None:
    from gaitdata.lerobot import DatasetWriter

    def interrupted(self: DatasetWriter, part: Any) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(DatasetWriter, "adopt_part", interrupted)  # Ctrl-C at the first file
    with pytest.raises(KeyboardInterrupt):
        ingest(bags, mapping=MAPPING, out=tmp_path / "o", progress=False,
               cluster=external.address)
    assert list(tmp_path.iterdir()) == []
    running = external.client.run(
        lambda dask_worker: [str(t.key) for t in dask_worker.state.executing])
    assert not any("gait-ingest" in k for keys in running.values() for k in keys)
    assert not any("gait-ingest" in str(k) for keys in external.client.processing().values()
                   for k in keys)


MAPPING_TOML = """\
fps = 100
task = "cluster walking"
robot_type = "knee_prosthesis"
[features."observation.state"]
knee = { topic = "/knee/joint_states", field = "position", key = "knee", unit = "rad" }
load_z = { topic = "/load_cell", field = "wrench.force.z", unit = "N" }
gyro_y = { topic = "/imu", field = "angular_velocity.y", unit = "rad/s" }
[features.action]
stiffness = { topic = "/impedance", field = "data[0]", interp = "hold" }
"""


def test_cli_ingest_on_the_cluster_and_its_errors(
    tmp_path: Path, bags: list[Path], external: DaskProcs,
    run_gait: Callable[..., tuple[int, str, str]],
) -> None:
    m = tmp_path / "m.toml"
    m.write_text(MAPPING_TOML, encoding="utf-8")
    status, out, err = run_gait("ingest", *bags, "--mapping", m, "--out", tmp_path / "o",
                                "--cluster", external.address, "--json")
    assert status == 0, err
    summary = json.loads(out)
    assert summary["episodes"] == len(bags) and summary["skipped"] == []
    assert run_gait("ingest", *bags, "--mapping", m, "--out", tmp_path / "ref")[0] == 0
    assert_same_dataset(tmp_path / "ref", tmp_path / "o")
    status, _, err = run_gait("ingest", bags[0], "--mapping", m, "--out", tmp_path / "p",
                              "--cluster", "local:x")
    assert status == 2 and len(err.strip().splitlines()) == 1 and "local:N" in err
    status, _, err = run_gait("ingest", bags[0], "--mapping", m, "--out", tmp_path / "p",
                              "--skip-bad")
    assert status == 2 and "goes with cluster" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.toml", "o", "ref"]


def test_append_on_the_cluster_equals_a_local_append(
    tmp_path: Path, bags: list[Path], external: DaskProcs
) -> None:
    for name, cluster in (("loc", None), ("ext", external.address)):
        ingest(bags[:2], mapping=MAPPING, out=tmp_path / name, progress=False)
        ingest(bags[2:], mapping=MAPPING, out=tmp_path / name, progress=False, append=True,
               cluster=cluster)
    assert_same_dataset(tmp_path / "loc", tmp_path / "ext")
    # the appended episodes went to new data files after the existing one, one per source
    files = sorted(p.name for p in (tmp_path / "ext" / "data" / "chunk-000").iterdir())
    assert files == ["file-000.parquet", "file-001.parquet", "file-002.parquet"]


@pytest.mark.slow
def test_cluster_written_dataset_loads_in_the_real_lerobot(
    tmp_path: Path, bags: list[Path], external: DaskProcs
) -> None:
    """One data file per source (and a cluster append after a local ingest): lerobot 0.4.4 loads
    both with zero mismatches (tests/compat/lerobot_compat.py, cached env)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "lerobot_compat", Path(__file__).resolve().parents[1] / "compat" / "lerobot_compat.py"
    )
    assert spec is not None and spec.loader is not None
    compat = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(compat)
    ingest(bags, mapping=MAPPING, out=tmp_path / "a", progress=False, cluster=external.address)
    ingest(bags[:1], mapping=MAPPING, out=tmp_path / "b", progress=False)
    ingest(bags[1:], mapping=MAPPING, out=tmp_path / "b", progress=False, append=True,
           cluster=external.address)
    assert compat.check_with_real_lerobot([tmp_path / "a", tmp_path / "b"]) == []
