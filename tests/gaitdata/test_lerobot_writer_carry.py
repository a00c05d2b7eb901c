"""The writer's carry-over, hard-link fallback and data-file roll-over, with known answers.

Each test builds its own small dataset and reads the result back with pyarrow / json (not the
gaitdata reader), next to values computed here: which files an append carries over and how
(hard link, or a byte-identical copy when linking fails), what it leaves behind (old
``meta/episodes`` files), the feature dicts it keeps verbatim, the episodes table's column types,
and when a data file rolls over for a bytes-per-frame measured on the same bytes the writer writes.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from gaitdata.errors import DatasetFormatError
from gaitdata.lerobot import DatasetWriter, Feature
from gaitdata.util import VERSION

FPS = 50
FEATURES = {
    "observation.state": Feature("float32", (2,)),
    "phase": Feature("int64", (1,)),
    "loaded": Feature("bool", (1,)),
}
EPISODES_FILE = "meta/episodes/chunk-000/file-000.parquet"
MB = 1024 * 1024


def _episode(n: int, e: int = 0) -> dict[str, np.ndarray]:
    t = np.arange(n, dtype=np.float64)
    return {"observation.state": np.stack([0.5 * t + e, -t], axis=1).astype(np.float32),
            "phase": (np.arange(n) + e) % 3, "loaded": (np.arange(n) + e) % 2 == 0}


def _write(root: Path, lengths: list[int], **options: Any) -> None:
    with DatasetWriter(root, fps=FPS, features=FEATURES, **options) as w:
        for e, n in enumerate(lengths):
            w.add_episode(_episode(n, e), task="walk")


def _data_files(root: Path) -> list[str]:
    return sorted(p.relative_to(root).as_posix() for p in (root / "data").rglob("*.parquet"))


def _json(root: Path, rel: str) -> Any:
    return json.loads((root / rel).read_text())


def _append_one(root: Path, n: int = 2, **options: Any) -> None:
    with DatasetWriter(root, fps=FPS, features=None, mode="append", **options) as w:
        w.add_episode(_episode(n, 9), task="walk")


# ------------------------------------------------------------------ carrying a dataset over
def test_an_append_hard_links_the_old_data_files(tmp_path: Path) -> None:
    root = tmp_path / "ds"
    _write(root, [3, 4])
    old = root / "data/chunk-000/file-000.parquet"
    keep = tmp_path / "keep.parquet"
    os.link(old, keep)  # a second name of the old file's inode, outside the dataset
    _append_one(root)
    carried = root / "data/chunk-000/file-000.parquet"
    assert carried.stat().st_ino == keep.stat().st_ino  # linked, not copied
    assert _data_files(root) == ["data/chunk-000/file-000.parquet",
                                 "data/chunk-000/file-001.parquet"]


def test_an_append_copies_the_old_files_when_a_hard_link_fails(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A file system without hard links: every carried file is a copy with the same bytes."""
    root = tmp_path / "ds"
    _write(root, [3, 4])
    (root / "notes.txt").write_text("kept as it is\n")  # a file of the user's, not ours
    keep = tmp_path / "keep"
    keep.mkdir()
    before: dict[str, tuple[bytes, int]] = {}
    for rel in ("data/chunk-000/file-000.parquet", "notes.txt"):
        os.link(root / rel, keep / rel.replace("/", "_"))
        before[rel] = ((root / rel).read_bytes(), (root / rel).stat().st_ino)
    calls: list[tuple[str, str]] = []

    def no_link(src: Any, dst: Any, *args: Any, **kwargs: Any) -> None:
        calls.append((str(src), str(dst)))
        raise OSError(18, "Invalid cross-device link")

    monkeypatch.setattr(os, "link", no_link)
    _append_one(root)
    monkeypatch.undo()
    assert len(calls) == 2  # the one old data file and notes.txt (not the rewritten metadata)
    for rel, (data, ino) in before.items():
        assert (root / rel).read_bytes() == data, rel
        assert (root / rel).stat().st_ino != ino, rel  # a copy, not the old inode
        assert (keep / rel.replace("/", "_")).read_bytes() == data  # the old file untouched
    assert _data_files(root) == ["data/chunk-000/file-000.parquet",
                                 "data/chunk-000/file-001.parquet"]
    assert pq.read_table(root / EPISODES_FILE).column("length").to_pylist() == [3, 4, 2]


def test_an_append_drops_old_episodes_files_it_rewrites(tmp_path: Path) -> None:
    """An old dataset whose episodes table is split over two files (as lerobot writes a long
    one): the append writes one table of every episode, and leaves no old episodes file."""
    root = tmp_path / "ds"
    _write(root, [3, 4, 5])
    table = pq.read_table(root / EPISODES_FILE)
    second = "meta/episodes/chunk-000/file-001.parquet"
    for rel, part, fi in ((EPISODES_FILE, table.slice(0, 1), 0), (second, table.slice(1), 1)):
        col = part.schema.get_field_index("meta/episodes/file_index")
        part = part.set_column(col, "meta/episodes/file_index",
                               pa.array([fi] * part.num_rows, pa.int64()))
        pq.write_table(part, root / rel)
    _append_one(root)
    files = sorted(p.relative_to(root).as_posix() for p in (root / "meta/episodes").rglob("*")
                   if p.is_file())
    assert files == [EPISODES_FILE]
    ep = pq.read_table(root / EPISODES_FILE)
    assert ep.column("length").to_pylist() == [3, 4, 5, 2]
    assert ep.column("meta/episodes/file_index").to_pylist() == [0, 0, 0, 0]


def test_an_append_keeps_the_dataset_feature_dicts_verbatim(tmp_path: Path) -> None:
    """Feature dicts with lerobot's keys as lerobot writes them (``names`` as a dict of one list,
    an ``info`` key of its own) are carried into the new info.json as they were."""
    root = tmp_path / "ds"
    _write(root, [3])
    info = _json(root, "meta/info.json")
    info["features"]["observation.state"]["names"] = {"motors": ["knee", "ankle"]}
    info["features"]["phase"]["info"] = {"unit": "1"}
    (root / "meta/info.json").write_text(json.dumps(info))
    want = {k: info["features"][k] for k in FEATURES}
    _append_one(root)
    got = _json(root, "meta/info.json")["features"]
    assert {k: got[k] for k in FEATURES} == want
    assert got["observation.state"]["names"] == {"motors": ["knee", "ankle"]}


def test_an_unreadable_feature_cannot_be_appended_to(tmp_path: Path) -> None:
    root = tmp_path / "ds"
    _write(root, [3])
    info = _json(root, "meta/info.json")
    info["features"]["observation.state"]["names"] = ["knee", "knee"]  # the reader accepts it
    (root / "meta/info.json").write_text(json.dumps(info))
    with pytest.raises(DatasetFormatError) as err:
        _append_one(root)
    assert err.value.problems == [
        f"{root / 'meta/info.json'}: cannot append: feature 'feature': names ['knee', 'knee'] "
        "are not unique"]


def test_an_old_episodes_table_with_other_columns_is_extended(tmp_path: Path) -> None:
    """A column the writer does not write (a later lerobot's) is kept, empty for new episodes;
    a column whose type cannot be merged is refused, naming the folder."""
    root = tmp_path / "ds"
    _write(root, [3, 4])
    table = pq.read_table(root / EPISODES_FILE)
    pq.write_table(table.append_column("videos/extra", pa.array([7, 8], pa.int64())),
                   root / EPISODES_FILE)
    _append_one(root)
    ep = pq.read_table(root / EPISODES_FILE)
    assert ep.column("videos/extra").to_pylist() == [7, 8, None]
    assert ep.column("length").to_pylist() == [3, 4, 2]

    table = pq.read_table(root / EPISODES_FILE)
    col = table.schema.get_field_index("data/chunk_index")
    pq.write_table(table.set_column(col, "data/chunk_index", pa.array(["0", "0", "0"])),
                   root / EPISODES_FILE)
    with pytest.raises(DatasetFormatError) as err:
        _append_one(root)
    (msg,) = err.value.problems
    assert msg.startswith(f"{root / 'meta/episodes'}: existing episodes table cannot be "
                          "extended: ")
    assert "data/chunk_index" in msg


def test_an_append_updates_the_toolkit_version_and_drops_nothing_else(tmp_path: Path) -> None:
    root = tmp_path / "ds"
    _write(root, [3], gaitdata_meta={"mapping": "m"})
    meta = _json(root, "meta/gaitdata.json")
    meta["toolkit_version"] = "0.0.1"  # written by an older gaitdata
    (root / "meta/gaitdata.json").write_text(json.dumps(meta))
    _append_one(root)
    got = _json(root, "meta/gaitdata.json")
    assert got["toolkit_version"] == VERSION
    assert set(got) == {"format", "format_version", "toolkit_version", "created_utc",
                        "updated_utc", "mapping", "writes", "episodes"}
    assert [set(w) for w in got["writes"]] == [
        {"mode", "time_utc", "toolkit_version", "episodes", "meta"},
        {"mode", "time_utc", "toolkit_version", "episodes"}]
    assert [w["toolkit_version"] for w in got["writes"]] == [VERSION, VERSION]


# ------------------------------------------------------------------ the episodes table's types
def test_episodes_table_column_types(tmp_path: Path) -> None:
    """min / max in the feature's own kind (float features as float64), count int64, the rest
    float64 — for each of float32, int64 and bool."""
    root = tmp_path / "ds"
    _write(root, [3, 2])
    _append_one(root)
    schema = pq.read_schema(root / EPISODES_FILE)
    minmax = {"observation.state": pa.float64(), "phase": pa.int64(), "loaded": pa.bool_(),
              "timestamp": pa.float64(), "index": pa.int64()}
    for name, t in minmax.items():
        for s in ("min", "max", "mean", "std", "count", "q01", "q50", "q99"):
            want = t if s in ("min", "max") else pa.int64() if s == "count" else pa.float64()
            assert schema.field(f"stats/{name}/{s}").type == pa.list_(want), (name, s)
    assert schema.field("tasks").type == pa.list_(pa.string())
    assert schema.field("meta/episodes/chunk_index").type == pa.int64()


# ------------------------------------------------------------------ data-file roll-over
def _sizes(tmp_path: Path, lengths: list[int]) -> list[int]:
    """The data file's size after each episode, as the writer sees it (same bytes written)."""
    out = []
    with DatasetWriter(tmp_path / "probe", fps=FPS, features=FEATURES,
                       data_file_size_mb=1e6) as w:
        for e, n in enumerate(lengths):
            w.add_episode(_episode(n, e), task="walk")
            out.append((w.staging / "data/chunk-000/file-000.parquet").stat().st_size)
        w.abort()
    return out


def _files_of(tmp_path: Path, name: str, lengths: list[int], limit_bytes: float) -> list[int]:
    root = tmp_path / name
    _write(root, lengths, data_file_size_mb=limit_bytes / MB)
    return [int(i) for i in
            pq.read_table(root / EPISODES_FILE).column("data/file_index").to_pylist()]


def test_a_data_file_rolls_over_at_its_estimated_size(tmp_path: Path) -> None:
    """After a first episode of 1 frame (S bytes), a next one of 4 frames is estimated at
    S + 4·S: a limit of exactly that rolls (``>=``), a byte more does not."""
    (s1,) = _sizes(tmp_path, [1])
    estimate = s1 + s1 / 1 * 4
    assert _files_of(tmp_path, "at", [1, 4], estimate) == [0, 1]
    assert _files_of(tmp_path, "above", [1, 4], estimate + 1) == [0, 0]


def test_the_roll_over_estimate_counts_every_frame_of_the_file(tmp_path: Path) -> None:
    """Two episodes (3 + 1 frames, S bytes) in a file: the third (4 frames) is estimated at
    S + 4·S/4; a frame counted wrong (S/1, S/5 per frame) moves the decision."""
    s1, s2 = _sizes(tmp_path, [3, 1])
    estimate = s2 + s2 / 4 * 4
    assert estimate < s2 + s2 / 1 * 4  # counting only the last episode's frames
    assert _files_of(tmp_path, "at", [3, 1, 4], estimate) == [0, 0, 1]
    assert _files_of(tmp_path, "above", [3, 1, 4], estimate + 1) == [0, 0, 0]
    # the first two share the file: the second's estimate (s1 + s1/3) is below the limit
    assert s1 + s1 / 3 < estimate


# ------------------------------------------------------------------ episode columns
def test_timestamps_are_float32_and_their_stats_too(tmp_path: Path) -> None:
    """``frame_index / fps`` rounded to float32 before the stats (1/50 s is not a float32)."""
    root = tmp_path / "ds"
    _write(root, [7])
    frames = pq.read_table(root / "data/chunk-000/file-000.parquet")
    assert frames.schema.field("timestamp").type == pa.float32()
    ts32 = (np.arange(7) / FPS).astype(np.float32)
    assert frames.column("timestamp").to_pylist() == ts32.tolist()
    ep = pq.read_table(root / EPISODES_FILE).to_pylist()[0]
    assert ep["stats/timestamp/max"] == [float(ts32[-1])]
    assert ep["stats/timestamp/max"] != [6 / FPS]  # the float64 value differs


def test_metadata_that_is_not_json_names_the_episode(tmp_path: Path) -> None:
    from gaitdata.errors import ConfigError

    with DatasetWriter(tmp_path / "ds", fps=FPS, features=FEATURES) as w:
        w.add_episode(_episode(2), task="walk")
        with pytest.raises(ConfigError) as err:
            w.add_episode(_episode(2), task="walk", metadata={"when": object()})
        (msg,) = err.value.problems
        assert msg.startswith("episode 1: metadata is not JSON-serialisable (")
        assert msg.endswith("); pass plain dicts, lists, strings and finite numbers")


# ------------------------------------------------------------------ the meta files
def test_meta_files_as_lerobot_reads_them(tmp_path: Path) -> None:
    """tasks.parquet's index is a plain ``string`` column (as lerobot's pandas writes it, not
    pandas 3's ``large_string``), the episodes file is snappy-compressed, the card is UTF-8 with
    the dataset's folder name as its title."""
    root = tmp_path / "marche_ds"
    with DatasetWriter(root, fps=FPS, features=FEATURES) as w:
        w.add_episode(_episode(3), task="marche à pied")
    schema = pq.read_schema(root / "meta/tasks.parquet")
    assert schema.field("task").type == pa.string()
    assert schema.field("task_index").type == pa.int64()
    md = pq.ParquetFile(root / EPISODES_FILE).metadata
    assert {md.row_group(0).column(i).compression for i in range(md.num_columns)} == {"SNAPPY"}
    card = (root / "README.md").read_bytes().decode("utf-8")
    assert "\n# marche_ds\n" in card and "marche à pied" in card


def test_no_episodes_message_word_for_word(tmp_path: Path) -> None:
    from gaitdata.errors import ConfigError

    root = tmp_path / "empty"
    with pytest.raises(ConfigError) as err, DatasetWriter(root, fps=FPS, features=FEATURES):
        pass
    assert err.value.problems == [
        f"{root}: no episodes were added; nothing was written (a LeRobot dataset needs at least "
        "one episode)"]


def test_an_append_merges_only_sources_and_starts_a_history(tmp_path: Path) -> None:
    """Only ``sources`` lists are merged; another list-valued key keeps the first write's value;
    an old gaitdata.json without ``writes`` gets a history of this write only."""
    root = tmp_path / "ds"
    _write(root, [3], gaitdata_meta={"tags": ["a"], "sources": [{"path": "a.bag"}]})
    meta = _json(root, "meta/gaitdata.json")
    del meta["writes"]
    (root / "meta/gaitdata.json").write_text(json.dumps(meta))
    _append_one(root, gaitdata_meta={"tags": ["b"], "sources": {"path": "c.bag"}})
    got = _json(root, "meta/gaitdata.json")
    assert got["tags"] == ["a"]
    assert got["sources"] == [{"path": "a.bag"}]  # not a list: the first write's value stays
    assert [w["mode"] for w in got["writes"]] == ["append"]
    assert got["writes"][0]["meta"] == {"tags": ["b"], "sources": {"path": "c.bag"}}


def test_every_parquet_file_is_snappy_compressed_as_lerobot_writes_it(tmp_path: Path) -> None:
    """Data, episodes and tasks files all use snappy (lerobot's own files: pandas' and pyarrow's
    default codec), in every column chunk."""
    root = tmp_path / "ds"
    _write(root, [3, 4])
    files = [*_data_files(root), EPISODES_FILE, "meta/tasks.parquet"]
    for rel in files:
        meta = pq.ParquetFile(root / rel).metadata
        codecs = {meta.row_group(g).column(c).compression
                  for g in range(meta.num_row_groups) for c in range(meta.num_columns)}
        assert codecs == {"SNAPPY"}, (rel, codecs)
