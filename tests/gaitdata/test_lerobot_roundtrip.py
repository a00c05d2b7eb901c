"""Writer -> reader round trips of gaitdata.lerobot (known answers and hypothesis properties)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gaitdata.errors import ConfigError, DatasetFormatError
from gaitdata.lerobot import Dataset, DatasetWriter, Feature, write_dataset, write_example_dataset

FEATURES = {
    "observation.state": Feature("float32", (3,), names=["knee_angle_rad", "knee_vel", "load_z"],
                                 extra={"unit": ["rad", "rad/s", "N"]}),
    "action": Feature("float64", (1,), names=["torque_nm"], extra={"unit": ["N*m"]}),
    "phase": Feature("int64", (1,)),
    "contact": Feature("bool", (2,), names=["heel", "toe"]),
}


def _episode(rng: np.random.Generator, n: int) -> dict[str, np.ndarray]:
    return {
        "observation.state": rng.normal(size=(n, 3)).astype(np.float32),
        "action": rng.normal(size=n),
        "phase": rng.integers(0, 4, size=n),
        "contact": rng.random((n, 2)) > 0.5,
    }


def test_known_answer_layout_and_counts(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    eps = [_episode(rng, n) for n in (5, 7, 1)]
    root = tmp_path / "ds"
    ds = write_dataset(root, [(eps[0], "walk"), (eps[1], "stairs", {"subject": "S2"}),
                              (eps[2], "walk")], fps=50, features=FEATURES)
    info = json.loads((root / "meta/info.json").read_text())
    assert list(info) == ["codebase_version", "robot_type", "total_episodes", "total_frames",
                          "total_tasks", "chunks_size", "data_files_size_in_mb",
                          "video_files_size_in_mb", "fps", "splits", "data_path", "video_path",
                          "features"]
    assert (info["total_episodes"], info["total_frames"], info["total_tasks"]) == (3, 13, 2)
    assert info["splits"] == {"train": "0:3"} and info["fps"] == 50 and info["video_path"] is None
    assert info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    assert list(info["features"])[-5:] == ["timestamp", "frame_index", "episode_index", "index",
                                           "task_index"]
    assert info["features"]["observation.state"] == {
        "dtype": "float32", "shape": [3], "names": ["knee_angle_rad", "knee_vel", "load_z"],
        "unit": ["rad", "rad/s", "N"]}
    tasks = pd.read_parquet(root / "meta/tasks.parquet")
    assert list(tasks.index) == ["walk", "stairs"] and tasks.index.name == "task"
    assert tasks["task_index"].tolist() == [0, 1]
    pf = pq.ParquetFile(root / "data/chunk-000/file-000.parquet")
    assert pf.metadata.num_row_groups == 3
    assert [pf.metadata.row_group(i).num_rows for i in range(3)] == [5, 7, 1]
    assert ds.episodes["dataset_from_index"].tolist() == [0, 5, 12]
    assert ds.episodes["dataset_to_index"].tolist() == [5, 12, 13]
    assert [ds.episode_bounds(e) for e in range(3)] == [(0, 5), (5, 12), (12, 13)]
    assert ds.to_numpy("index").tolist() == list(range(13))
    assert ds.to_numpy("task_index").tolist() == [0] * 5 + [1] * 7 + [0]
    ts = ds.to_numpy("timestamp", episodes=1)
    assert ts.dtype == np.float32 and np.array_equal(ts, (np.arange(7) / 50).astype(np.float32))
    assert ds.episode_metadata(1) == {"subject": "S2"} and ds.episode_metadata(0) == {}
    np.testing.assert_array_equal(ds.to_numpy("observation.state"),
                                  np.concatenate([e["observation.state"] for e in eps]))
    np.testing.assert_array_equal(ds.to_numpy("observation.state.load_z", episodes=[2, 0]),
                                  np.concatenate([eps[0]["observation.state"][:, 2],
                                                  eps[2]["observation.state"][:, 2]]))
    assert ds.to_numpy("action").shape == (13,)
    assert ds.to_numpy("contact").dtype == np.bool_
    # stats: exact per-episode numbers, dataset aggregate as lerobot's aggregate_stats
    x = ds.to_numpy("observation.state").astype(np.float64)
    s = ds.stats["observation.state"]
    np.testing.assert_array_equal(s["min"], x.min(axis=0))
    np.testing.assert_array_equal(s["max"], x.max(axis=0))
    np.testing.assert_allclose(s["mean"], x.mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(s["std"], x.std(axis=0), rtol=1e-12)
    assert s["count"].tolist() == [13]
    q50 = np.average([np.quantile(e["observation.state"].astype(np.float64), 0.5, axis=0)
                      for e in eps], axis=0, weights=[5, 7, 1])
    np.testing.assert_allclose(s["q50"], q50, rtol=1e-12)
    ep1 = ds.episodes.iloc[1]
    np.testing.assert_allclose(ep1["stats/observation.state/q10"],
                               np.quantile(eps[1]["observation.state"].astype(np.float64), 0.1,
                                           axis=0))
    assert ds.stats["contact"]["min"].dtype == np.bool_
    assert ds.stats["action"]["mean"].shape == (1,)
    frames = ds.frames(episodes=[1], columns=["action", "observation.state.knee_vel"])
    assert list(frames.columns) == ["action", "observation.state.knee_vel"] and len(frames) == 7
    meta = json.loads((root / "meta/gaitdata.json").read_text())
    assert set(meta["episodes"]) == {"0", "1", "2"} and meta["toolkit_version"]
    assert not any(p.name.startswith(".ds.") for p in tmp_path.iterdir())  # no temp left


def test_rollover_and_chunks(tmp_path: Path) -> None:
    rng = np.random.default_rng(2)
    root = tmp_path / "ds"
    with DatasetWriter(root, fps=100, features=FEATURES, data_file_size_mb=0.004,
                       chunks_size=2) as w:
        for i in range(6):
            w.add_episode(_episode(rng, 200), task=f"t{i % 3}")
    files = sorted(p.relative_to(root).as_posix() for p in (root / "data").glob("*/*.parquet"))
    assert len(files) >= 3
    assert files[:3] == ["data/chunk-000/file-000.parquet", "data/chunk-000/file-001.parquet",
                         "data/chunk-001/file-000.parquet"]
    ds = Dataset.open(root)
    assert ds.num_frames == 1200 and ds.to_numpy("index").tolist() == list(range(1200))
    assert ds.to_numpy("episode_index", episodes=[4]).tolist() == [4] * 200


def test_append_adds_episodes_and_tasks(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    root = tmp_path / "ds"
    a, b, c = _episode(rng, 10), _episode(rng, 20), _episode(rng, 5)
    write_dataset(root, [(a, "walk")], fps=100, features=FEATURES,
                  gaitdata_meta={"sources": [{"path": "a.mcap", "sha256": "aa"}]})
    before = (root / "data/chunk-000/file-000.parquet").read_bytes()
    ds = write_dataset(root, [(b, "stairs", {"n": 2}), (c, "walk")], fps=100, features=FEATURES,
                       mode="append", gaitdata_meta={"sources": [{"path": "b.mcap",
                                                                 "sha256": "bb"}]})
    assert ds.num_episodes == 3 and ds.num_frames == 35 and ds.tasks == ["walk", "stairs"]
    assert (root / "data/chunk-000/file-000.parquet").read_bytes() == before
    assert (root / "data/chunk-000/file-001.parquet").exists()
    assert ds.to_numpy("task_index").tolist() == [0] * 10 + [1] * 20 + [0] * 5
    np.testing.assert_array_equal(ds.to_numpy("phase"), np.concatenate([a["phase"], b["phase"],
                                                                        c["phase"]]))
    assert [s["path"] for s in ds.meta["sources"]] == ["a.mcap", "b.mcap"]
    assert ds.episode_metadata(1) == {"n": 2} and len(ds.meta["writes"]) == 2
    assert ds.stats["phase"]["count"].tolist() == [35]
    # features omitted: taken from the dataset
    ds2 = write_dataset(root, [(a, "new task")], fps=100, features=None, mode="append")
    assert ds2.tasks == ["walk", "stairs", "new task"] and ds2.num_episodes == 4


def test_append_rejects_different_features_and_leaves_dataset(tmp_path: Path) -> None:
    rng = np.random.default_rng(4)
    root = tmp_path / "ds"
    write_dataset(root, [(_episode(rng, 4), "walk")], fps=100, features=FEATURES)
    snapshot = {p: p.read_bytes() for p in root.rglob("*") if p.is_file()}
    other = dict(FEATURES)
    other["action"] = Feature("float32", (1,), names=["torque_nm"], extra={"unit": ["N*m"]})
    with pytest.raises(ConfigError, match=r"feature 'action' .*must match exactly"):
        DatasetWriter(root, fps=100, features=other, mode="append")
    with pytest.raises(ConfigError, match="fps 200 differs"):
        DatasetWriter(root, fps=200, features=FEATURES, mode="append")
    assert {p: p.read_bytes() for p in root.rglob("*") if p.is_file()} == snapshot
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ds"]


def test_failed_write_leaves_nothing_and_never_damages(tmp_path: Path) -> None:
    rng = np.random.default_rng(5)
    root = tmp_path / "ds"
    with pytest.raises(RuntimeError), DatasetWriter(root, fps=100, features=FEATURES) as w:
        w.add_episode(_episode(rng, 8), task="walk")
        raise RuntimeError("interrupted")
    assert list(tmp_path.iterdir()) == []
    write_dataset(root, [(_episode(rng, 8), "walk")], fps=100, features=FEATURES)
    snapshot = {p: p.read_bytes() for p in root.rglob("*") if p.is_file()}
    with pytest.raises(KeyboardInterrupt), DatasetWriter(root, fps=100, features=FEATURES,
                                                         mode="append") as w:
        w.add_episode(_episode(rng, 8), task="walk")
        raise KeyboardInterrupt
    assert {p: p.read_bytes() for p in root.rglob("*") if p.is_file()} == snapshot
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ds"]
    with pytest.raises(ConfigError, match="already exists"):
        DatasetWriter(root, fps=100, features=FEATURES)


def test_bad_episode_input_messages(tmp_path: Path) -> None:
    rng = np.random.default_rng(6)
    good = _episode(rng, 6)
    with DatasetWriter(tmp_path / "ds", fps=100, features=FEATURES) as w:
        with pytest.raises(ConfigError) as err:
            w.add_episode({**good, "observation.state": good["observation.state"][:, :2],
                           "phase": good["phase"].astype(np.float64), "extra": good["action"]},
                          task="walk")
        text = str(err.value)
        assert "feature 'observation.state' has shape (6, 2); expected (T, 3)" in text
        assert "feature 'phase' has dtype float64 which cannot be stored as int64" in text
        assert "unknown features ['extra']" in text
        nan = dict(good)
        nan["action"] = good["action"].copy()
        nan["action"][2] = np.nan
        with pytest.raises(ConfigError, match="'action' has 1 non-finite values"):
            w.add_episode(nan, task="walk")
        with pytest.raises(ConfigError, match="different lengths"):
            w.add_episode({**good, "action": good["action"][:3]}, task="walk")
        with pytest.raises(ConfigError, match="task must be a non-empty string"):
            w.add_episode(good, task="")
        w.add_episode(good, task="walk")
    assert Dataset.open(tmp_path / "ds").num_episodes == 1
    with pytest.raises(ConfigError, match=r"fps 2\.5 must be a positive int"):
        DatasetWriter(tmp_path / "x", fps=2.5, features=FEATURES)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="default column"):
        DatasetWriter(tmp_path / "x", fps=10, features={"index": Feature("int64")})
    with pytest.raises(ConfigError, match="dtype 'float16' is not supported"):
        Feature("float16", (2,))
    with pytest.raises(ConfigError, match="names"):
        Feature("float32", (2,), names=["a"])
    with pytest.raises(ConfigError, match="no episodes were added"), \
            DatasetWriter(tmp_path / "empty", fps=10, features=FEATURES):
        pass
    assert not (tmp_path / "empty").exists()


def test_reader_errors_name_the_problem(tmp_path: Path) -> None:
    ds = write_example_dataset(tmp_path / "ex")
    with pytest.raises(ConfigError, match=r"no feature or feature dimension 'observation\.nope'"):
        ds.to_numpy("observation.nope")
    with pytest.raises(ConfigError, match=r"episode 7 does not exist; .*0\.\.2"):
        ds.frames(episodes=[7])
    with pytest.raises(DatasetFormatError, match="no dataset there"):
        Dataset.open(tmp_path / "missing")


def test_example_dataset(tmp_path: Path) -> None:
    ds = write_example_dataset(tmp_path / "ex", seed=0)
    assert ds.num_episodes == 3 and len(ds.tasks) == 2
    names = ds.features["observation.state"]["names"]
    assert names == ["knee_angle_rad", "knee_velocity_rad_s", "load_z_n"]
    knee = ds.to_numpy("observation.state.knee_angle_rad")
    assert 0.9 < knee.max() < 1.3 and knee.min() > -0.1  # Winter: ~65 deg peak swing flexion
    assert ds.to_numpy("observation.in_stance").dtype == np.bool_
    hs = ds.episode_metadata(0)["heel_strike_s"]
    assert hs[0] == 0.0 and len(hs) == 6
    again = write_example_dataset(tmp_path / "ex2", seed=0)
    np.testing.assert_array_equal(again.to_numpy("action"), ds.to_numpy("action"))


_DTYPE_STRAT = st.sampled_from(["float32", "float64", "int64", "bool"])


@st.composite
def _specs(draw: Any) -> tuple[dict[str, Feature], list[int], list[str], int]:
    n_feat = draw(st.integers(1, 4))
    feats = {f"f{i}": Feature(draw(_DTYPE_STRAT), (draw(st.integers(1, 4)),))
             for i in range(n_feat)}
    lengths = draw(st.lists(st.integers(1, 40), min_size=1, max_size=5))
    tasks = [draw(st.sampled_from(["walk", "run", "stairs"])) for _ in lengths]
    fps = draw(st.sampled_from([1, 30, 100, 1000]))
    return feats, lengths, tasks, fps


def _random_episode(rng: np.random.Generator, feats: dict[str, Feature], n: int) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, ft in feats.items():
        shape = (n,) if ft.width == 1 and rng.random() < 0.5 else (n, ft.width)
        if ft.dtype == "bool":
            out[name] = rng.random(shape) > 0.5
        elif ft.dtype == "int64":
            out[name] = rng.integers(-10**12, 10**12, size=shape)
        else:
            out[name] = (rng.standard_normal(shape) * 10.0 ** rng.integers(-3, 6)).astype(
                ft.np_dtype)
    return out


@settings(max_examples=25, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(spec=_specs(), seed=st.integers(0, 2**32 - 1), split=st.integers(0, 5))
def test_property_round_trip_with_append(tmp_path: Path, spec: Any, seed: int, split: int) -> None:
    feats, lengths, tasks, fps = spec
    rng = np.random.default_rng(seed)
    eps = [_random_episode(rng, feats, n) for n in lengths]
    root = tmp_path / f"p{seed}"
    shutil.rmtree(root, ignore_errors=True)
    split = min(split, len(eps) - 1) + 1  # first part non-empty
    write_dataset(root, [(e, t) for e, t in zip(eps[:split], tasks[:split], strict=True)],
                  fps=fps, features=feats, data_file_size_mb=0.002)
    if split < len(eps):
        write_dataset(root, [(e, t) for e, t in zip(eps[split:], tasks[split:], strict=True)],
                      fps=fps, features=feats, mode="append", data_file_size_mb=0.002)
    ds = Dataset.open(root)
    assert ds.num_episodes == len(lengths) and ds.num_frames == sum(lengths)
    assert ds.episodes["length"].tolist() == lengths
    assert ds.tasks == list(dict.fromkeys(tasks))
    for name, ft in feats.items():
        got = ds.to_numpy(name)
        want = np.concatenate([np.asarray(e[name]).reshape(n, ft.width)
                               for e, n in zip(eps, lengths, strict=True)])
        if ft.width == 1:
            want = want[:, 0]
        assert got.dtype == ft.np_dtype and got.shape == want.shape
        np.testing.assert_array_equal(got, want)
        e_last = len(lengths) - 1
        np.testing.assert_array_equal(ds.to_numpy(name, episodes=e_last), want[-lengths[-1]:])
        assert ds.stats[name]["count"].tolist() == [sum(lengths)]
        flat = want.reshape(len(want), -1)
        np.testing.assert_array_equal(ds.stats[name]["min"], flat.min(0))
        np.testing.assert_array_equal(ds.stats[name]["max"], flat.max(0))
        np.testing.assert_allclose(ds.stats[name]["mean"], flat.astype(np.float64).mean(0),
                                   rtol=1e-9, atol=1e-9 * float(np.abs(flat).max() or 1))
        np.testing.assert_allclose(ds.stats[name]["std"], flat.astype(np.float64).std(0),
                                   rtol=1e-6, atol=1e-6 * float(np.abs(flat).max() or 1))
    assert ds.to_numpy("frame_index").tolist() == [i for n in lengths for i in range(n)]
    assert ds.to_numpy("episode_index").tolist() == [e for e, n in enumerate(lengths)
                                                     for _ in range(n)]
    shutil.rmtree(root)


def test_dict_features_are_accepted(tmp_path: Path) -> None:
    feats = {"observation.state": {"dtype": "float32", "shape": [2], "names": ["a", "b"],
                                   "unit": ["rad", "N"]}}
    ds = write_dataset(tmp_path / "ds", [({"observation.state": np.ones((3, 2))}, "walk")],
                       fps=10, features=feats)
    assert ds.features["observation.state"]["unit"] == ["rad", "N"]
    with pytest.raises(ConfigError, match="feature 'x': dtype 'float16' is not supported"):
        DatasetWriter(tmp_path / "bad", fps=10, features={"x": {"dtype": "float16", "shape": [1]}})
    with pytest.raises(ConfigError, match="must be non-empty strings"):
        Feature("float32", (2,), names=["a", ""])


def test_interrupted_append_hint(tmp_path: Path) -> None:
    """If a crash hits between the two renames of an append, open() says where the data is."""
    ds = write_example_dataset(tmp_path / "ex")
    old = tmp_path / ".ex.gaitdata-old-12345678"
    ds.root.rename(old)
    with pytest.raises(DatasetFormatError, match="interrupted append left the previous version"):
        Dataset.open(tmp_path / "ex")
    old.rename(tmp_path / "ex")
    assert Dataset.open(tmp_path / "ex").num_episodes == 3


def test_long_episode_float32_timestamps_still_valid(tmp_path: Path) -> None:
    """Past ~2,048 s float32 timestamps round by > 1e-4 s; our own files must still validate."""
    n = 12600  # at 3 fps: up to 4,200 s, where float32 steps are 4.9e-4 s
    ds = write_dataset(tmp_path / "ds", [({"x": np.zeros(n)}, "walk")], fps=3,
                       features={"x": Feature("float64")})
    ts = ds.to_numpy("timestamp").astype(np.float64)
    assert np.abs(ts - np.arange(n) / 3).max() > 1e-4
    assert ds.num_frames == n


def test_episode_subsets_read_exactly_those_rows(tmp_path: Path) -> None:
    rng = np.random.default_rng(8)
    lengths = rng.integers(1, 60, size=30).tolist()
    feats = {"x": Feature("int64", (2,))}
    eps = [{"x": np.stack([np.full(n, e), np.arange(n)], axis=1)} for e, n in enumerate(lengths)]
    ds = write_dataset(tmp_path / "ds", [(e, "walk") for e in eps], fps=10, features=feats,
                       data_file_size_mb=0.003)
    assert len(ds._files) > 1
    for _ in range(20):
        subset = rng.choice(30, size=int(rng.integers(1, 10)), replace=False).tolist()
        got = ds.to_numpy("x", episodes=subset)
        want = np.concatenate([eps[e]["x"] for e in sorted(subset)])
        np.testing.assert_array_equal(got, want)
        assert ds.frames(episodes=subset, columns=["index"])["index"].tolist() == [
            i for e in sorted(subset) for i in range(*ds.episode_bounds(e))]


def test_append_keeps_lerobot_style_feature_dicts(tmp_path: Path) -> None:
    """lerobot datasets may name dims as {"motors": [...]}; append with features=None keeps it."""
    root = tmp_path / "ds"
    write_dataset(root, [({"q": np.zeros((4, 2))}, "walk")], fps=10,
                  features={"q": Feature("float32", (2,))})
    info = json.loads((root / "meta/info.json").read_text())
    info["features"]["q"]["names"] = {"motors": ["hip", "knee"]}
    (root / "meta/info.json").write_text(json.dumps(info))
    assert Dataset.open(root).to_numpy("q.knee").shape == (4,)
    ds = write_dataset(root, [({"q": np.ones((3, 2))}, "walk")], fps=10, features=None,
                       mode="append")
    assert ds.features["q"]["names"] == {"motors": ["hip", "knee"]}
    assert ds.to_numpy("q.knee").tolist() == [0.0] * 4 + [1.0] * 3
