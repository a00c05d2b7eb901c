"""Dataset.open rejects every malformed-dataset case, naming the file and the field.

Each test corrupts one rule of a good dataset (DESIGN.md, "LeRobot v3.0 rules") and asserts the
message; the last one corrupts several and asserts that every problem is reported at once.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest

from gaitdata.errors import DatasetFormatError
from gaitdata.lerobot import Dataset, DatasetWriter, Feature

FEATURES = {
    "observation.state": Feature("float32", (2,), names=["knee_angle_rad", "load_z_n"]),
    "action": Feature("float64", (1,)),
}
DATA0 = "data/chunk-000/file-000.parquet"
DATA1 = "data/chunk-000/file-001.parquet"
EPISODES = "meta/episodes/chunk-000/file-000.parquet"


@pytest.fixture
def good(tmp_path: Path) -> Path:
    """3 episodes (30, 20, 25 frames), 2 tasks, 2 data files (append starts a new file)."""
    rng = np.random.default_rng(0)
    root = tmp_path / "ds"

    def ep(n: int) -> dict[str, Any]:
        return {"observation.state": rng.normal(size=(n, 2)), "action": rng.normal(size=n)}

    with DatasetWriter(root, fps=100, features=FEATURES) as w:
        w.add_episode(ep(30), task="walk")
        w.add_episode(ep(20), task="stairs")
    with DatasetWriter(root, fps=100, features=FEATURES, mode="append") as w:
        w.add_episode(ep(25), task="walk")
    Dataset.open(root)  # valid before corruption
    return root


def _edit_json(path: Path, fn: Callable[[dict[str, Any]], None]) -> None:
    obj = json.loads(path.read_text())
    fn(obj)
    path.write_text(json.dumps(obj))


def _edit_table(path: Path, fn: Callable[[pa.Table], pa.Table]) -> None:
    pq.write_table(fn(pq.read_table(path)), path)


def _problems(root: Path) -> list[str]:
    with pytest.raises(DatasetFormatError) as err:
        Dataset.open(root)
    return err.value.problems


def _one(root: Path, *needles: str) -> str:
    """The single problem line containing every needle (fails listing all problems otherwise)."""
    probs = _problems(root)
    hits = [p for p in probs if all(n in p for n in needles)]
    assert hits, f"no problem mentions {needles}; got:\n" + "\n".join(probs)
    return hits[0]


def _set(key: str, value: Any) -> Callable[[dict[str, Any]], None]:
    def fn(d: dict[str, Any]) -> None:
        d[key] = value
    return fn


def test_total_frames_wrong(good: Path) -> None:
    _edit_json(good / "meta/info.json", _set("total_frames", 74))
    line = _one(good, "meta/info.json", "'total_frames' is 74")
    assert "75" in line


def test_total_episodes_too_large(good: Path) -> None:
    _edit_json(good / "meta/info.json", _set("total_episodes", 4))
    _one(good, "meta/info.json", "'total_episodes' is 4", "has 3 episodes")


def test_codebase_version(good: Path) -> None:
    _edit_json(good / "meta/info.json", _set("codebase_version", "v2.1"))
    _one(good, "meta/info.json", "'codebase_version' is 'v2.1'", "expected 'v3.0'")


@pytest.mark.parametrize("fps", [30.0, 0, -5, "100", True])
def test_fps_not_positive_int(good: Path, fps: Any) -> None:
    _edit_json(good / "meta/info.json", _set("fps", fps))
    _one(good, "meta/info.json", f"'fps' is {fps!r}", "positive int")


def test_splits_wrong(good: Path) -> None:
    _edit_json(good / "meta/info.json", _set("splits", {"train": "0:2"}))
    _one(good, "meta/info.json", "'splits'", "0:3")


def test_info_missing_default_feature(good: Path) -> None:
    _edit_json(good / "meta/info.json", lambda d: d["features"].pop("timestamp"))
    _one(good, "meta/info.json", "'features.timestamp' is missing")


def test_info_feature_bad_dtype_and_shape(good: Path) -> None:
    def fn(d: dict[str, Any]) -> None:
        d["features"]["action"]["dtype"] = "complex64"
        d["features"]["observation.state"]["shape"] = [2, 3]
    _edit_json(good / "meta/info.json", fn)
    _one(good, "meta/info.json", "'features.action.dtype' is 'complex64'")
    _one(good, "meta/info.json", "'features.observation.state.shape' is [2, 3]")


def test_info_missing_key(good: Path) -> None:
    _edit_json(good / "meta/info.json", lambda d: d.pop("data_path"))
    _one(good, "meta/info.json", "'data_path' is missing")


def test_data_extra_column(good: Path) -> None:
    _edit_table(good / DATA0, lambda t: t.append_column("torque", pa.array(np.zeros(t.num_rows))))
    _one(good, DATA0, "columns ['torque'] are not features")


def test_data_missing_column(good: Path) -> None:
    _edit_table(good / DATA1, lambda t: t.drop_columns(["action"]))
    _one(good, DATA1, "columns ['action'] are missing")


def test_data_column_wrong_type(good: Path) -> None:
    def fn(t: pa.Table) -> pa.Table:
        i = t.schema.get_field_index("action")
        return t.set_column(i, "action", pc.cast(t.column("action"), pa.float32()))
    _edit_table(good / DATA0, fn)
    _one(good, DATA0, "column 'action' has type float", "expected double")


def test_index_not_in_row_order(good: Path) -> None:
    def fn(t: pa.Table) -> pa.Table:
        i = t.schema.get_field_index("index")
        idx = t.column("index").to_numpy().copy()
        idx[[3, 4]] = idx[[4, 3]]
        return t.set_column(i, "index", pa.array(idx))
    _edit_table(good / DATA0, fn)
    _one(good, DATA0, "column 'index' is not 0..74 in row order", "first at row 3")


def test_data_files_sort_out_of_index_order(good: Path) -> None:
    (good / DATA1).rename(good / "data/chunk-000/file-000a.parquet")
    (good / DATA0).rename(good / "data/chunk-000/file-001.parquet")
    (good / "data/chunk-000/file-000a.parquet").rename(good / DATA0)
    _one(good, "column 'index' is not 0..74 in row order")


def test_dataset_from_index_wrong(good: Path) -> None:
    def fn(t: pa.Table) -> pa.Table:
        i = t.schema.get_field_index("dataset_from_index")
        return t.set_column(i, "dataset_from_index", pa.array([0, 31, 50], pa.int64()))
    _edit_table(good / EPISODES, fn)
    _one(good, EPISODES, "'dataset_from_index' is wrong for 1 episodes", "episode 1 has 31")


def test_dataset_to_index_wrong(good: Path) -> None:
    def fn(t: pa.Table) -> pa.Table:
        i = t.schema.get_field_index("dataset_to_index")
        return t.set_column(i, "dataset_to_index", pa.array([30, 50, 74], pa.int64()))
    _edit_table(good / EPISODES, fn)
    _one(good, EPISODES, "'dataset_to_index' is wrong", "episode 2 has 74, expected 75")


@pytest.mark.parametrize("col", ["length", "dataset_from_index", "dataset_to_index"])
def test_episode_bound_null_is_a_problem_not_a_crash(good: Path, col: str) -> None:
    """A null in an episode's length or row bound (was a ValueError traceback from gait info)."""
    def fn(t: pa.Table) -> pa.Table:
        i = t.schema.get_field_index(col)
        values = t.column(col).to_pylist()
        values[1] = None
        return t.set_column(i, col, pa.array(values, pa.int64()))
    _edit_table(good / EPISODES, fn)
    _one(good, EPISODES, f"column {col!r} has no value for 1 episodes (first: [1])")


def test_episode_length_wrong(good: Path) -> None:
    def fn(t: pa.Table) -> pa.Table:
        i = t.schema.get_field_index("length")
        return t.set_column(i, "length", pa.array([30, 21, 25], pa.int64()))
    _edit_table(good / EPISODES, fn)
    _one(good, EPISODES, "'dataset_to_index' is wrong")
    _one(good, "meta/info.json", "episode lengths sum to 76")
    _one(good, EPISODES, "stats/action/count", "expected [21]")


def test_episode_index_wrong(good: Path) -> None:
    def fn(t: pa.Table) -> pa.Table:
        i = t.schema.get_field_index("episode_index")
        return t.set_column(i, "episode_index", pa.array([0, 2, 1], pa.int64()))
    _edit_table(good / EPISODES, fn)
    _one(good, EPISODES, "'episode_index' is not 0..2 in row order")


def test_episode_data_file_wrong(good: Path) -> None:
    def fn(t: pa.Table) -> pa.Table:
        i = t.schema.get_field_index("data/file_index")
        return t.set_column(i, "data/file_index", pa.array([0, 0, 0], pa.int64()))
    _edit_table(good / EPISODES, fn)
    _one(good, "meta/episodes", "episode 2", "'data/file_index'", DATA1)


def test_episodes_missing_stats_column(good: Path) -> None:
    _edit_table(good / EPISODES, lambda t: t.drop_columns(["stats/action/q01"]))
    _one(good, EPISODES, "column 'stats/action/q01' is missing")


def test_episodes_missing_bounds_column(good: Path) -> None:
    _edit_table(good / EPISODES, lambda t: t.drop_columns(["dataset_to_index"]))
    _one(good, EPISODES, "column 'dataset_to_index' is missing")


def test_episode_frame_index_and_episode_index_in_data(good: Path) -> None:
    def fn(t: pa.Table) -> pa.Table:
        fi = t.column("frame_index").to_numpy().copy()
        fi[5] = 99
        ep = t.column("episode_index").to_numpy().copy()
        ep[40] = 0
        t = t.set_column(t.schema.get_field_index("frame_index"), "frame_index", pa.array(fi))
        return t.set_column(t.schema.get_field_index("episode_index"), "episode_index",
                            pa.array(ep))
    _edit_table(good / DATA0, fn)
    _one(good, DATA0, "column 'frame_index'", "first at row 5: 99, expected 5")
    _one(good, DATA0, "column 'episode_index'", "first at row 40: 0, expected 1")


def test_timestamps_not_frame_index_over_fps(good: Path) -> None:
    def fn(t: pa.Table) -> pa.Table:
        ts = t.column("timestamp").to_numpy().copy()
        ts[7] += np.float32(0.003)
        return t.set_column(t.schema.get_field_index("timestamp"), "timestamp",
                            pa.array(ts, pa.float32()))
    _edit_table(good / DATA0, fn)
    _one(good, DATA0, "column 'timestamp' is not frame_index / fps", "fps 100", "row 7")


def test_task_index_out_of_range(good: Path) -> None:
    def fn(t: pa.Table) -> pa.Table:
        ti = t.column("task_index").to_numpy().copy()
        ti[0] = 5
        return t.set_column(t.schema.get_field_index("task_index"), "task_index", pa.array(ti))
    _edit_table(good / DATA0, fn)
    _one(good, DATA0, "column 'task_index' is 5 at row 0")


def test_task_index_not_the_episode_task(good: Path) -> None:
    def fn(t: pa.Table) -> pa.Table:
        ti = t.column("task_index").to_numpy().copy()
        ti[2] = 1
        return t.set_column(t.schema.get_field_index("task_index"), "task_index", pa.array(ti))
    _edit_table(good / DATA0, fn)
    _one(good, DATA0, "'task_index' of episode 0 uses [0, 1]", "['walk']")


def test_tasks_as_column_with_range_index(good: Path) -> None:
    pd.DataFrame({"task": ["walk", "stairs"], "task_index": [0, 1]}).to_parquet(
        good / "meta/tasks.parquet")
    line = _one(good, "meta/tasks.parquet", "columns are ['task', 'task_index']")
    assert "index" in line
    _one(good, "meta/tasks.parquet", "non-string index values")


def test_tasks_index_order(good: Path) -> None:
    pd.DataFrame({"task_index": [1, 0]}, index=pd.Index(["stairs", "walk"], name="task")
                 ).to_parquet(good / "meta/tasks.parquet")
    _one(good, "meta/tasks.parquet", "'task_index' is [1, 0]", "in row order")


def test_total_tasks_wrong(good: Path) -> None:
    _edit_json(good / "meta/info.json", _set("total_tasks", 3))
    _one(good, "meta/info.json", "'total_tasks' is 3", "has 2 tasks")


def test_episode_task_unknown(good: Path) -> None:
    def fn(t: pa.Table) -> pa.Table:
        i = t.schema.get_field_index("tasks")
        return t.set_column(i, "tasks", pa.array([["walk"], ["jump"], ["walk"]]))
    _edit_table(good / EPISODES, fn)
    _one(good, EPISODES, "column 'tasks' of episode 1", "['jump']")


def test_stats_missing_key_and_feature(good: Path) -> None:
    def fn(d: dict[str, Any]) -> None:
        del d["observation.state"]["q99"]
        del d["timestamp"]
        d["action"]["mean"] = [0.0, 1.0]
    _edit_json(good / "meta/stats.json", fn)
    _one(good, "meta/stats.json", "'observation.state.q99' is missing")
    _one(good, "meta/stats.json", "feature 'timestamp' has no stats")
    _one(good, "meta/stats.json", "'action.mean'", "list of 1 values")


def test_stats_count_wrong(good: Path) -> None:
    _edit_json(good / "meta/stats.json", lambda d: d["action"].update(count=[7]))
    _one(good, "meta/stats.json", "'action.count' is [7]", "[75]")


@pytest.mark.parametrize("rel", ["meta/stats.json", "meta/tasks.parquet", "meta/info.json"])
def test_missing_metadata_file(good: Path, rel: str) -> None:
    (good / rel).unlink()
    _one(good, rel, "missing")


def test_damaged_files(good: Path) -> None:
    (good / "meta/info.json").write_text("{not json")
    _one(good, "meta/info.json", "not valid JSON")


def test_damaged_parquet(good: Path) -> None:
    (good / DATA1).write_bytes(b"PAR1 garbage")
    _one(good, DATA1, "cannot be read as parquet")


def test_no_data_files(good: Path) -> None:
    for p in (good / "data").glob("*/*.parquet"):
        p.unlink()
    _one(good, "data", "no data parquet files")


def test_every_problem_reported_at_once(good: Path) -> None:
    _edit_json(good / "meta/info.json", _set("total_frames", 80))
    _edit_table(good / DATA0, lambda t: t.append_column("torque", pa.array(np.zeros(t.num_rows))))
    _edit_json(good / "meta/stats.json", lambda d: d["action"].pop("std"))
    (good / "meta/tasks.parquet").unlink()
    probs = _problems(good)
    text = "\n".join(probs)
    for needle in ("'total_frames' is 80", "columns ['torque'] are not features",
                   "'action.std' is missing", "meta/tasks.parquet: missing"):
        assert needle in text, text
    assert all(str(good) in p for p in probs)
