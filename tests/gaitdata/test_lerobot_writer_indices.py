"""The writer's indices and meta files, read back with pyarrow / json (not the gaitdata reader).

A dataset of five episodes written in two sessions (create, then append), with a data-file size
small enough that every episode starts a new file and ``chunks_size = 2`` (so files roll into new
chunk folders): every frame's ``frame_index`` / ``index`` / ``episode_index`` / ``task_index`` /
``timestamp``, the episodes table (lengths, from/to indices, the data file each episode is in, its
stats computed with numpy from its frames), ``tasks.parquet``, ``info.json``, ``stats.json`` and
``gaitdata.json`` are checked against values computed here from the episodes themselves.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest

from gaitdata.errors import ConfigError
from gaitdata.lerobot import DatasetWriter, Feature

FPS = 40
FEATURES = {
    "observation.state": Feature("float32", (2,), names=["knee_rad", "ankle_rad"]),
    "phase": Feature("int64", (1,)),
}
LENGTHS = [4, 6, 3, 5, 2]
TASKS = ["walk", "stairs", "walk", "ramp", "stairs"]
META = [{"subject": "S1"}, {}, {"trial": 3}, {"subject": "S2"}, {}]
FIRST = 3  # episodes of the first (create) session


def _episode(e: int) -> dict[str, np.ndarray]:
    n = LENGTHS[e]
    t = np.arange(n, dtype=np.float64)
    state = np.stack([0.1 * t + e, -0.2 * t * t + 2 * e], axis=1).astype(np.float32)
    return {"observation.state": state, "phase": (np.arange(n) * (e + 1)) % 4}


def _write(root: Path) -> None:
    size_mb = 1e-6  # every episode goes past it: one data file per episode
    with DatasetWriter(root, fps=FPS, features=FEATURES, data_file_size_mb=size_mb,
                       chunks_size=2, robot_type="knee",
                       gaitdata_meta={"sources": [{"path": "a.bag"}], "mapping": "m1"}) as w:
        for e in range(FIRST):
            assert w.add_episode(_episode(e), task=TASKS[e], metadata=META[e]) == e
    with DatasetWriter(root, fps=FPS, features=None, mode="append", data_file_size_mb=size_mb,
                       chunks_size=2, gaitdata_meta={"sources": [{"path": "a.bag"},
                                                                 {"path": "b.bag"}],
                                                     "mapping": "m2", "note": "x"}) as w:
        assert w.num_episodes == FIRST
        for e in range(FIRST, len(LENGTHS)):
            assert w.add_episode(_episode(e), task=TASKS[e], metadata=META[e]) == e


@pytest.fixture
def root(tmp_path: Path) -> Path:
    """Written anew for every test (a shared one would hide from mutation testing which test
    depends on which part of the writer)."""
    r = tmp_path / "w" / "ds"
    _write(r)
    return r


def _json(root: Path, rel: str) -> Any:
    return json.loads((root / rel).read_text())


def _task_index() -> dict[str, int]:
    out: dict[str, int] = {}
    for t in TASKS:
        out.setdefault(t, len(out))
    return out


def test_every_frame_carries_its_indices(root: Path) -> None:
    files = sorted((root / "data").rglob("*.parquet"))
    rows = [pq.read_table(f).to_pylist() for f in files]
    frames = [r for part in rows for r in part]
    frames.sort(key=lambda r: r["index"])
    assert [r["index"] for r in frames] == list(range(sum(LENGTHS)))
    want_ep = [e for e, n in enumerate(LENGTHS) for _ in range(n)]
    want_fi = [i for n in LENGTHS for i in range(n)]
    tix = _task_index()
    assert [r["episode_index"] for r in frames] == want_ep
    assert [r["frame_index"] for r in frames] == want_fi
    assert [r["task_index"] for r in frames] == [tix[TASKS[e]] for e in want_ep]
    ts = np.array([r["timestamp"] for r in frames], dtype=np.float32)
    np.testing.assert_array_equal(ts, (np.array(want_fi) / FPS).astype(np.float32))
    for e in range(len(LENGTHS)):
        mine = [r for r in frames if r["episode_index"] == e]
        np.testing.assert_array_equal(np.array([r["observation.state"] for r in mine]),
                                      _episode(e)["observation.state"])
        assert [r["phase"] for r in mine] == _episode(e)["phase"].tolist()


def test_episodes_table_points_at_the_files_and_ranges(root: Path) -> None:
    ep = pq.read_table(root / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    assert [r["episode_index"] for r in ep] == list(range(len(LENGTHS)))
    assert [r["tasks"] for r in ep] == [[t] for t in TASKS]
    assert [r["length"] for r in ep] == LENGTHS
    ends = np.cumsum(LENGTHS).tolist()
    assert [r["dataset_from_index"] for r in ep] == [0, *ends[:-1]]
    assert [r["dataset_to_index"] for r in ep] == ends
    # one file per episode, two files per chunk folder; the append starts a new file
    assert [(r["data/chunk_index"], r["data/file_index"]) for r in ep] == [
        (0, 0), (0, 1), (1, 0), (1, 1), (2, 0)]
    for r in ep:
        ci, fi = r["data/chunk_index"], r["data/file_index"]
        path = root / f"data/chunk-{ci:03d}/file-{fi:03d}.parquet"
        got = pq.read_table(path).column("episode_index").to_pylist()
        assert got == [r["episode_index"]] * r["length"]
        assert (r["meta/episodes/chunk_index"], r["meta/episodes/file_index"]) == (0, 0)
    for e, r in enumerate(ep):
        state = _episode(e)["observation.state"].astype(np.float64)
        np.testing.assert_array_equal(r["stats/observation.state/min"], state.min(0))
        np.testing.assert_array_equal(r["stats/observation.state/max"], state.max(0))
        np.testing.assert_allclose(r["stats/observation.state/mean"], state.mean(0), rtol=1e-12)
        np.testing.assert_allclose(r["stats/observation.state/std"], state.std(0), rtol=1e-9,
                                   atol=1e-12)
        assert r["stats/observation.state/count"] == [LENGTHS[e]]
        idx = np.arange(ends[e] - LENGTHS[e], ends[e])
        assert r["stats/index/min"] == [idx[0]] and r["stats/index/max"] == [idx[-1]]
        assert r["stats/episode_index/mean"] == [float(e)]
        assert r["stats/task_index/max"] == [_task_index()[TASKS[e]]]
        assert r["stats/frame_index/max"] == [LENGTHS[e] - 1]


def test_tasks_info_and_stats_files(root: Path) -> None:
    tasks = pq.read_table(root / "meta/tasks.parquet").to_pylist()
    assert {r["task"]: r["task_index"] for r in tasks} == _task_index() == {
        "walk": 0, "stairs": 1, "ramp": 2}
    info = _json(root, "meta/info.json")
    assert info["total_episodes"] == 5 and info["total_frames"] == sum(LENGTHS)
    assert info["total_tasks"] == 3 and info["chunks_size"] == 2 and info["fps"] == FPS
    assert info["splits"] == {"train": "0:5"} and info["robot_type"] == "knee"
    assert info["data_files_size_in_mb"] == 1e-6 and info["video_files_size_in_mb"] == 200
    assert info["codebase_version"] == "v3.0" and info["video_path"] is None
    assert info["features"]["observation.state"]["shape"] == [2]
    assert info["features"]["index"] == {"dtype": "int64", "shape": [1], "names": None}
    stats = _json(root, "meta/stats.json")
    state = np.concatenate([_episode(e)["observation.state"] for e in range(5)]).astype(np.float64)
    np.testing.assert_allclose(stats["observation.state"]["mean"], state.mean(0), rtol=1e-12)
    np.testing.assert_allclose(stats["observation.state"]["std"], state.std(0), rtol=1e-9)
    np.testing.assert_array_equal(stats["observation.state"]["min"], state.min(0))
    assert stats["index"]["count"] == [sum(LENGTHS)]
    assert stats["index"]["max"] == [sum(LENGTHS) - 1]
    assert stats["episode_index"]["max"] == [4]
    assert stats["frame_index"]["max"] == [max(LENGTHS) - 1]
    assert stats["task_index"]["min"] == [0] and stats["task_index"]["max"] == [2]


def test_gaitdata_json_keeps_the_history_of_writes(root: Path) -> None:
    meta = _json(root, "meta/gaitdata.json")
    assert meta["format"] == "gaitdata" and "format_version" in meta
    assert meta["created_utc"] <= meta["updated_utc"]
    assert meta["episodes"] == {str(e): META[e] for e in range(5)}
    assert meta["sources"] == [{"path": "a.bag"}, {"path": "b.bag"}]  # union, in order
    assert meta["mapping"] == "m1" and meta["note"] == "x"  # the first write's keys win
    writes = meta["writes"]
    assert [w["mode"] for w in writes] == ["create", "append"]
    assert [w["episodes"] for w in writes] == [[0, FIRST], [FIRST, 5]]
    assert writes[0]["meta"] == {"sources": [{"path": "a.bag"}], "mapping": "m1"}
    assert writes[1]["meta"]["mapping"] == "m2"
    assert writes[0]["time_utc"] == meta["created_utc"]
    assert writes[1]["time_utc"] == meta["updated_utc"]
    assert all(w["toolkit_version"] == meta["toolkit_version"] for w in writes)


def test_one_file_when_the_episodes_fit(tmp_path: Path) -> None:
    root = tmp_path / "one"
    with DatasetWriter(root, fps=FPS, features=FEATURES, data_file_size_mb=2.0) as w:
        for e in range(3):
            w.add_episode(_episode(e), task="walk")
    ep = pq.read_table(root / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    assert [(r["data/chunk_index"], r["data/file_index"]) for r in ep] == [(0, 0)] * 3
    assert sorted(p.name for p in (root / "data").rglob("*.parquet")) == ["file-000.parquet"]
    info = _json(root, "meta/info.json")
    assert info["data_files_size_in_mb"] == 2 and isinstance(info["data_files_size_in_mb"], int)
    assert info["robot_type"] is None and info["total_tasks"] == 1
    meta = _json(root, "meta/gaitdata.json")
    assert "meta" not in meta["writes"][0] and meta["writes"][0]["episodes"] == [0, 3]
    assert meta["episodes"] == {"0": {}, "1": {}, "2": {}}


def test_an_append_without_episodes_changes_nothing(root: Path, tmp_path: Path) -> None:
    before = {p.relative_to(root): p.read_bytes() for p in root.rglob("*") if p.is_file()}
    with DatasetWriter(root, fps=FPS, features=None, mode="append"):
        pass
    after = {p.relative_to(root): p.read_bytes() for p in root.rglob("*") if p.is_file()}
    assert after == before
    assert sorted(p.name for p in root.parent.iterdir()) == ["ds"]  # no staging left
    with (pytest.raises(ConfigError, match="no episodes were added"),
          DatasetWriter(tmp_path / "empty", fps=FPS, features=FEATURES)):
        pass
    assert not (tmp_path / "empty").exists()


def test_an_append_must_match_the_dataset(root: Path) -> None:
    """Every mismatch at once, each naming what differs; the dataset is left as it was."""
    before = {p.relative_to(root): p.read_bytes() for p in root.rglob("*") if p.is_file()}
    other = {**FEATURES, "phase": Feature("float64", (1,)), "load_n": Feature("float32", (1,))}
    with pytest.raises(ConfigError) as err:
        DatasetWriter(root, fps=FPS + 10, features=other, mode="append")
    problems = err.value.problems
    assert len(problems) == 3, problems
    assert problems[0] == f"{root}: fps {FPS + 10} differs from the dataset's fps {FPS}"
    assert "feature 'load_n' is None in the dataset but {'dtype': 'float32'" in problems[1]
    assert "feature 'phase' is {'dtype': 'int64'" in problems[2]
    assert "but {'dtype': 'float64'" in problems[2]
    assert all("features must match exactly (write a new dataset instead)" in p
               for p in problems[1:])
    after = {p.relative_to(root): p.read_bytes() for p in root.rglob("*") if p.is_file()}
    assert after == before
    # the same features given explicitly are accepted, and the robot type is kept
    with DatasetWriter(root, fps=FPS, features=FEATURES, mode="append") as w:
        w.add_episode(_episode(0), task="walk")
    info = _json(root, "meta/info.json")
    assert info["robot_type"] == "knee" and info["total_episodes"] == 6
    with DatasetWriter(root, fps=FPS, features=None, mode="append", robot_type="hip") as w:
        w.add_episode(_episode(1), task="walk")
    assert _json(root, "meta/info.json")["robot_type"] == "hip"


def test_an_append_continues_after_the_last_data_file(tmp_path: Path) -> None:
    """One data file (chunk 0, file 0): the appended episodes start file 1 of chunk 0; a dataset
    without ``meta/gaitdata.json`` (as lerobot writes one) gets a fresh one; the old info's
    video file size is kept."""
    root = tmp_path / "one"
    with DatasetWriter(root, fps=FPS, features=FEATURES) as w:
        w.add_episode(_episode(0), task="walk")
    (root / "meta/gaitdata.json").unlink()
    info = _json(root, "meta/info.json")
    info["video_files_size_in_mb"] = 500
    (root / "meta/info.json").write_text(json.dumps(info))
    with DatasetWriter(root, fps=FPS, features=None, mode="append",
                       gaitdata_meta={"mapping": "m"}) as w:
        w.add_episode(_episode(1), task="walk")
    ep = pq.read_table(root / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    assert [(r["data/chunk_index"], r["data/file_index"]) for r in ep] == [(0, 0), (0, 1)]
    assert _json(root, "meta/info.json")["video_files_size_in_mb"] == 500
    meta = _json(root, "meta/gaitdata.json")
    assert meta["format"] == "gaitdata" and meta["mapping"] == "m"
    assert meta["created_utc"] == meta["updated_utc"]
    assert [w["mode"] for w in meta["writes"]] == ["append"]
    assert meta["episodes"] == {"0": {}, "1": {}}
    # a gaitdata.json without per-episode metadata: the appended episode's is added
    doc = _json(root, "meta/gaitdata.json")
    del doc["episodes"]
    (root / "meta/gaitdata.json").write_text(json.dumps(doc))
    with DatasetWriter(root, fps=FPS, features=None, mode="append") as w:
        w.add_episode(_episode(2), task="walk", metadata={"trial": 9})
    assert _json(root, "meta/gaitdata.json")["episodes"] == {"0": {}, "1": {}, "2": {"trial": 9}}


def test_episode_errors_name_the_episode_and_a_closed_writer(tmp_path: Path) -> None:
    root = tmp_path / "e"
    w = DatasetWriter(root, fps=FPS, features=FEATURES)
    w.add_episode(_episode(0), task="walk")
    with pytest.raises(ConfigError, match=r"^episode 1: missing features \['phase'\]"):
        w.add_episode({"observation.state": _episode(1)["observation.state"]}, task="walk")
    with pytest.raises(ConfigError, match=r"^episode 1: task must be a non-empty string"):
        w.add_episode(_episode(1), task="")
    w.close()
    with pytest.raises(ConfigError, match=r"the writer is closed; open a new DatasetWriter$"):
        w.add_episode(_episode(1), task="walk")
    assert _json(root, "meta/info.json")["total_episodes"] == 1


def test_data_files_are_laid_out_as_lerobot_writes_them(tmp_path: Path) -> None:
    """Snappy, one row group per episode, dictionary-encoded episode / task indices."""
    root = tmp_path / "l"
    with DatasetWriter(root, fps=FPS, features=FEATURES) as w:
        for e in range(3):
            w.add_episode(_episode(e), task=TASKS[e])
    md = pq.ParquetFile(root / "data/chunk-000/file-000.parquet").metadata
    assert md.num_row_groups == 3
    assert [md.row_group(g).num_rows for g in range(3)] == LENGTHS[:3]
    names = [md.schema.column(i).name for i in range(md.num_columns)]
    for g in range(3):
        rg = md.row_group(g)
        for i, name in enumerate(names):
            col = rg.column(i)
            assert col.compression == "SNAPPY", name
            dict_enc = any("DICTIONARY" in enc for enc in col.encodings)
            assert dict_enc == (name in ("episode_index", "task_index")), (name, col.encodings)
