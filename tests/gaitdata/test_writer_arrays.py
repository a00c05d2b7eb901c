"""The writer's arrow arrays built from buffers (``gaitdata.lerobot._arrays``): equal to what
``pa.array`` / ``Table.from_pylist`` / ``DataFrame.to_parquet`` make of the same values (the
files byte-identical), and writing a dataset imports no pandas."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gaitdata.lerobot._arrays import numpy_array, pylist_array, tasks_table

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(
    ("dtype", "atype"),
    [(np.float32, pa.float32()), (np.float64, pa.float64()), (np.int64, pa.int64()),
     (np.int32, pa.int32()), (np.bool_, pa.bool_())],
)
@pytest.mark.parametrize("n", [0, 1, 7, 8, 9, 1000])
def test_numpy_array_equals_pa_array(dtype: type, atype: pa.DataType, n: int) -> None:
    rng = np.random.default_rng(n)
    values = (rng.normal(size=n) * 100).astype(dtype)
    got = numpy_array(values, atype)
    want = pa.array(values, type=atype)
    assert got.type == atype and got.null_count == 0
    assert got.equals(want)
    assert got.to_pylist() == values.tolist()


def test_numpy_array_of_a_2d_block_and_a_view() -> None:
    block = np.arange(24, dtype=np.float64).reshape(6, 4)
    assert numpy_array(block, pa.float64()).to_pylist() == list(range(24))
    strided = block[:, 1]  # not contiguous: copied
    assert numpy_array(strided, pa.float64()).to_pylist() == [1, 5, 9, 13, 17, 21]
    assert numpy_array(np.array([1, 0, 2], np.int64), pa.bool_()).to_pylist() == [True, False,
                                                                                   True]


scalars = {
    pa.float64(): st.floats(allow_nan=False, allow_infinity=False) | st.integers(-2**53, 2**53),
    pa.int64(): st.integers(-2**63, 2**63 - 1),
    pa.bool_(): st.booleans(),
    pa.string(): st.text(),
}


@settings(max_examples=60, deadline=None)
@given(data=st.data(), atype=st.sampled_from(list(scalars)), as_list=st.booleans())
def test_pylist_array_equals_pa_array(data: st.DataObject, atype: pa.DataType,
                                      as_list: bool) -> None:
    elem = scalars[atype]
    if as_list:
        values = data.draw(st.lists(st.lists(elem, max_size=4), max_size=6))
        atype = pa.list_(atype)
    else:
        values = data.draw(st.lists(elem, max_size=6))
    got = pylist_array(values, atype)
    want = pa.array(values, type=atype)
    assert got.type == want.type and got.equals(want)
    assert got.to_pylist() == want.to_pylist()


def test_pylist_array_falls_back_to_pa_array() -> None:
    for values, atype in [
        ([1, None, 3], pa.int64()),  # a null
        ([[1.0], None], pa.list_(pa.float64())),
        ([np.float64(1.5)], pa.float64()),  # not a Python float
        ([[1, 2]], pa.list_(pa.int16())),  # a type not built from buffers
    ]:
        assert pylist_array(values, atype).equals(pa.array(values, type=atype))
    with pytest.raises(OverflowError):
        pylist_array([2**64], pa.int64())  # too large: pa.array raises as before


def test_tasks_table_is_the_bytes_pandas_writes(tmp_path: Path) -> None:
    for tasks in (["walking"], ["walk", "stairs é", "ramp ascent", "ünïcödé ✓", ""]):
        pd.DataFrame(
            {"task_index": np.arange(len(tasks), dtype=np.int64)},
            index=pd.Index(tasks, name="task", dtype=object),
        ).to_parquet(tmp_path / "pandas.parquet")
        pq.write_table(tasks_table(tasks), tmp_path / "ours.parquet", compression="snappy")
        ours, theirs = tmp_path / "ours.parquet", tmp_path / "pandas.parquet"
        assert ours.read_bytes() == theirs.read_bytes()
        back = pd.read_parquet(tmp_path / "ours.parquet")
        assert back.index.name == "task" and list(back.index) == tasks
        assert back["task_index"].tolist() == list(range(len(tasks)))


_WRITE = """
import sys, numpy as np
from gaitdata.lerobot import DatasetWriter, Feature, Dataset
feats = {"s": Feature("float32", (3,)), "a": Feature("float64", (1,)), "b": Feature("bool", (1,))}
with DatasetWriter(sys.argv[1], fps=100, features=feats) as w:
    for e in range(2):
        w.add_episode({"s": np.ones((20, 3)), "a": np.arange(20.0), "b": np.arange(20) % 2 == 0},
                      task="walk")
with DatasetWriter(sys.argv[1], fps=100, features=None, mode="append") as w:
    w.add_episode({"s": np.zeros((5, 3)), "a": np.ones(5), "b": np.ones(5, bool)}, task="run")
ds = Dataset.open(sys.argv[1])
assert ds.num_episodes == 3 and ds.num_frames == 45, (ds.num_episodes, ds.num_frames)
print("pandas" in sys.modules)
"""


def test_writing_and_appending_import_no_pandas(tmp_path: Path) -> None:
    res = subprocess.run([sys.executable, "-c", _WRITE, str(tmp_path / "ds")], cwd=REPO,
                         capture_output=True, text=True, check=True)
    assert res.stdout.strip() == "False"
    # and the dataset reads back in pandas as lerobot reads it (tasks as the index)
    tasks = pd.read_parquet(tmp_path / "ds" / "meta" / "tasks.parquet")
    assert list(tasks.index) == ["walk", "run"] and tasks["task_index"].tolist() == [0, 1]
    eps = pq.read_table(tmp_path / "ds" / "meta" / "episodes" / "chunk-000" / "file-000.parquet")
    assert eps.column("tasks").to_pylist() == [["walk"], ["walk"], ["run"]]
    assert eps.column("stats/b/min").to_pylist() == [[False], [False], [True]]


def test_episodes_file_is_what_from_pylist_writes(tmp_path: Path) -> None:
    """The episodes table the writer builds from buffers, against ``Table.from_pylist`` of the
    same rows (the writer's former path), written alike: the same bytes."""
    subprocess.run([sys.executable, "-c", _WRITE, str(tmp_path / "ds")], cwd=REPO, check=True,
                   capture_output=True)
    path = tmp_path / "ds" / "meta" / "episodes" / "chunk-000" / "file-000.parquet"
    table = pq.read_table(path)
    again = pa.Table.from_pylist(table.to_pylist(), schema=table.schema)
    pq.write_table(again, tmp_path / "again.parquet", compression="snappy")
    assert (tmp_path / "again.parquet").read_bytes() == path.read_bytes()
