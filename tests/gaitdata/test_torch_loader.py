"""gaitdata.torch.GaitDataset: windows, pad flags, batches, sampler, errors, behaviour cloning.

Known answers: a window on the ``index`` column holds ``clamp(i + d, from, to - 1)`` and its pad
flag is ``i + d`` outside ``[from, to)``, computed here from the episode lengths alone. Item
equality with the real lerobot is tests/compat/test_torch_loader_compat.py.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from gaitdata.errors import ConfigError, GaitDataError
from gaitdata.frames import select
from gaitdata.lerobot import Dataset, DatasetWriter, Feature, write_example_dataset
from gaitdata.torch import BatchSampler, GaitDataset

torch.set_num_threads(1)


def _write(root: Path, lengths: list[int], fps: int = 10) -> None:
    feats = {"observation.state": Feature("float64", (2,), names=["a", "b"]),
             "action": Feature("float32", (1,))}
    with DatasetWriter(root, fps=fps, features=feats) as w:
        start = 0
        for ep, n in enumerate(lengths):
            g = np.arange(start, start + n, dtype=np.float64)
            w.add_episode({"observation.state": np.stack([g, -g], axis=1),
                           "action": (g * 0.5).astype(np.float32)}, task=f"task {ep % 2}")
            start += n


@settings(max_examples=15, deadline=None)
@given(lengths=st.lists(st.integers(1, 9), min_size=1, max_size=4),
       steps=st.lists(st.integers(-5, 5), min_size=1, max_size=6, unique=True),
       data=st.data())
def test_window_known_answer(tmp_path_factory: pytest.TempPathFactory, lengths: list[int],
                             steps: list[int], data: st.DataObject) -> None:
    root = tmp_path_factory.mktemp("w") / "ds"
    _write(root, lengths)
    ds = GaitDataset(root, delta_timestamps={"index": [s / 10 for s in steps],
                                             "observation.state": [s / 10 for s in steps]})
    starts = np.cumsum([0, *lengths])
    i = data.draw(st.integers(0, len(ds) - 1))
    ep = int(np.searchsorted(starts, i, side="right") - 1)
    lo, hi = int(starts[ep]), int(starts[ep + 1])
    want = [min(max(i + s, lo), hi - 1) for s in steps]
    item = ds[i]
    assert item["index"].tolist() == want
    assert item["index_is_pad"].tolist() == [not lo <= i + s < hi for s in steps]
    assert item["observation.state"].tolist() == [[float(w), -float(w)] for w in want]
    assert item["observation.state"].dtype == torch.float32
    assert item["episode_index"].shape == () and int(item["episode_index"]) == ep
    assert item["frame_index"].item() == i - lo
    assert item["task"] == f"task {ep % 2}"
    # a batch equals the default collation of its items
    rows = np.asarray(data.draw(st.lists(st.integers(0, len(ds) - 1), min_size=1, max_size=5)))
    batch = ds[rows]
    items = torch.utils.data.default_collate([ds[int(r)] for r in rows])
    assert list(batch) == list(items)
    for k, v in items.items():
        if k == "task":
            assert batch[k] == list(v)
        else:
            assert batch[k].dtype == v.dtype and torch.equal(batch[k], v)


def test_sampler_and_dataloader(tmp_path: Path) -> None:
    root = tmp_path / "ds"
    write_example_dataset(root)
    ds = GaitDataset(root, features=["action"], delta_timestamps={"action": [0.0, 0.01]})
    assert set(ds.keys) == {"action", "timestamp", "frame_index", "episode_index", "index",
                            "task_index"}
    sampler = BatchSampler(len(ds), 256, seed=3)
    loader = torch.utils.data.DataLoader(ds, sampler=sampler, batch_size=None)
    seen = torch.cat([b["index"] for b in loader])
    assert len(loader) == -(-len(ds) // 256) and sorted(seen.tolist()) == list(range(len(ds)))
    again = torch.cat([b["index"] for b in ds.batches(256, seed=3)])
    first = torch.cat([b["index"] for b in GaitDataset(root).batches(256, seed=3)])
    assert torch.equal(again, first) and not torch.equal(first, torch.arange(len(ds)))
    assert [len(b) for b in BatchSampler(10, 4, shuffle=False, drop_last=True)] == [4, 4]
    assert ds[-1]["index"].item() == len(ds) - 1
    with pytest.raises(IndexError):
        ds[len(ds)]


def test_bad_arguments(tmp_path: Path) -> None:
    root = tmp_path / "ds"
    write_example_dataset(root)
    with pytest.raises(ConfigError, match="multiples of 1/fps"):
        GaitDataset(root, delta_timestamps={"action": [0.015]})
    with pytest.raises(ConfigError, match="no feature 'nope'"):
        GaitDataset(root, features=["nope"])
    with pytest.raises(ConfigError, match="not among the loaded"):
        GaitDataset(root, features=["action"], delta_timestamps={"observation.state": [0.0]})
    with pytest.raises(GaitDataError):
        BatchSampler(10, 0)


def test_behaviour_cloning_trains_from_it(tmp_path: Path) -> None:
    from learners.bc import BehaviourCloning

    root = tmp_path / "ds"
    write_example_dataset(root)
    ds = GaitDataset(root, features=["observation.state", "action"])
    fr = ds.frames(x=["observation.state"], y=["action"])
    ref = select(Dataset.open(root), x=["observation.state"], y=["action"])
    assert np.array_equal(fr.X, ref.X) and np.array_equal(fr.Y, ref.Y)
    assert fr.x_names == ref.x_names and np.array_equal(fr.episode, ref.episode)
    cfg = {"hidden_sizes": (8,), "epochs": 2, "batch_size": 128, "seed": 1}
    a = BehaviourCloning(**cfg).fit(fr)  # type: ignore[arg-type]
    b = BehaviourCloning(**cfg).fit(ref)  # type: ignore[arg-type]
    for k, v in a.weights_.items():
        assert np.array_equal(v, b.weights_[k])
    assert a.history_[-1, 0] < a.history_[0, 0]
