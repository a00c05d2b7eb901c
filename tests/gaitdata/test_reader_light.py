"""The reader opens a dataset without pandas, with the same result as the pandas path (issue 31).

Opening validates with pyarrow's ParquetFile and numpy views of the value buffers; a tasks file in
the writer's layout is read with pyarrow, anything else still goes through pandas. Checked here:
what a fresh interpreter imports, the tasks and problems of the pyarrow and pandas paths on good
and damaged files, the buffer conversion against pyarrow's ``to_numpy``, and ``gait info``'s
episode figures against the pandas episodes table.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pytest

from gaitdata.commands.info import summary
from gaitdata.errors import DatasetFormatError
from gaitdata.lerobot import Dataset, write_example_dataset
from gaitdata.lerobot import reader as reader_mod

HEAVY = ("pandas", "pyarrow.dataset", "pyarrow.compute", "scipy", "sklearn")


@pytest.fixture(scope="module")
def example(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("light") / "ds"
    write_example_dataset(root)
    return root


def _loaded(code: str) -> list[str]:
    probe = (f"import json, sys\n{code}\n"
             f"print(json.dumps(sorted(m for m in {HEAVY!r} if m in sys.modules)))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         check=True).stdout
    loaded: list[str] = json.loads(out.strip().splitlines()[-1])
    return loaded


def test_open_and_info_without_cycles_import_no_pandas(example: Path) -> None:
    assert _loaded(f"from gaitdata.lerobot import Dataset\nDataset.open({str(example)!r})") == []
    code = ("import contextlib, io\nfrom gaitdata.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            f"    assert main(['info', {str(example)!r}, '--no-cycles']) == 0")
    assert _loaded(code) == []


def _variants(example: Path, tmp: Path) -> dict[str, Path]:
    out = {}
    for name in ("good", "reset_index", "duplicate", "total", "int32_index"):
        d = tmp / name
        shutil.copytree(example, d)
        out[name] = d
    tasks = example / "meta" / "tasks.parquet"
    df = pd.read_parquet(tasks)
    df.reset_index().to_parquet(out["reset_index"] / "meta" / "tasks.parquet")
    pd.DataFrame({"task_index": [0, 1]}, index=pd.Index(["a", "a"], name="task")).to_parquet(
        out["duplicate"] / "meta" / "tasks.parquet")
    info = out["total"] / "meta" / "info.json"
    doc = json.loads(info.read_text())
    doc["total_tasks"] = 7
    info.write_text(json.dumps(doc, indent=4))
    df.astype({"task_index": "int32"}).to_parquet(out["int32_index"] / "meta" / "tasks.parquet")
    return out


def _open(root: Path) -> tuple[list[str], list[str]]:
    try:
        return Dataset.open(root).tasks, []
    except DatasetFormatError as err:
        return [], list(err.problems)


def test_tasks_pyarrow_path_equals_the_pandas_path(example: Path, tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    variants = _variants(example, tmp_path)
    light = {k: _open(p) for k, p in variants.items()}
    monkeypatch.setattr(reader_mod, "_canonical_tasks", lambda path: None)
    heavy = {k: _open(p) for k, p in variants.items()}
    assert light == heavy
    assert light["good"][0] == list(pd.read_parquet(example / "meta" / "tasks.parquet").index)
    assert light["good"][1] == [] and light["int32_index"][1] == []
    assert any("not unique" in p for p in light["duplicate"][1])
    assert any("'total_tasks' is 7" in p for p in light["total"][1])
    assert any("columns are ['task', 'task_index']" in p for p in light["reset_index"][1])


@pytest.mark.parametrize("arr", [
    pa.chunked_array([pa.array([1, 2, 3], pa.int64())]),
    pa.chunked_array([pa.array([1, 2, 3], pa.int64()).slice(1)]),
    pa.chunked_array([pa.array([1.5, 2.5], pa.float32()), pa.array([3.5], pa.float32())]),
    pa.chunked_array([pa.array([7, 8], pa.uint16())]),
    pa.chunked_array([pa.array([1, None], pa.int64())]),
    pa.chunked_array([], type=pa.int32()),
    pa.chunked_array([pa.array(["a", "b"])]),
])
def test_buffer_conversion_equals_pyarrow(arr: pa.ChunkedArray) -> None:
    ours, theirs = reader_mod._column_to_numpy(arr), arr.to_numpy()
    assert ours.dtype == theirs.dtype and ours.shape == theirs.shape
    np.testing.assert_array_equal(ours, theirs)


def test_info_episode_figures_match_the_pandas_table(example: Path) -> None:
    ds = Dataset.open(example)
    s = summary(ds)
    lengths = ds.episodes["length"].to_numpy()
    assert s["episode_length_frames"] == {
        "min": int(lengths.min()), "mean": float(lengths.mean()), "max": int(lengths.max())}
    counts = {t: sum(t in list(ts) for ts in ds.episodes["tasks"]) for t in ds.tasks}
    assert {t["task"]: t["episodes"] for t in s["tasks"]} == counts
