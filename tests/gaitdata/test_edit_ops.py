"""``gait edit`` (issue 30 item 1): merge, split, delete, select, rename-task.

Known answers: every output equals a dataset written from scratch with ``write_dataset`` from the
same episodes (frames, indices, tasks, stats.json and the per-episode stats), frame and episode
counts are computed here from the episodes the test builds, and the fraction split is the
permutation of ``numpy.random.default_rng(seed)`` drawn here.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gaitdata.errors import ConfigError
from gaitdata.lerobot import (
    Dataset,
    Feature,
    delete_episodes,
    merge_datasets,
    parse_predicate,
    rename_task,
    select_features,
    split_dataset,
    write_dataset,
)

FEATURES = {
    "observation.state": Feature("float32", (2,), names=["knee_angle_rad", "load_z_n"],
                                 extra={"unit": ["rad", "N"]}),
    "action": Feature("float64", (1,), names=["torque_nm"], extra={"unit": ["N*m"]}),
    "phase": Feature("int64", (1,)),
    "contact": Feature("bool", (2,), names=["heel", "toe"]),
}


def _episode(rng: np.random.Generator, n: int) -> dict[str, Any]:
    return {
        "observation.state": rng.normal(size=(n, 2)).astype(np.float32),
        "action": rng.normal(size=n) * 20.0,
        "phase": rng.integers(0, 4, size=n),
        "contact": rng.random((n, 2)) < 0.5,
    }


def _make(rng: np.random.Generator, lengths: list[int], tasks: list[str], subject: str
          ) -> list[tuple[dict[str, Any], str, dict[str, Any]]]:
    return [(_episode(rng, n), t, {"subject": subject, "trial": i})
            for i, (n, t) in enumerate(zip(lengths, tasks, strict=True))]


@pytest.fixture(scope="module")
def two(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    base = tmp_path_factory.mktemp("edit")
    rng = np.random.default_rng(7)
    eps_a = _make(rng, [40, 25, 60], ["walk", "stairs", "walk"], "S1")
    eps_b = _make(rng, [33, 1, 50, 12], ["ramp", "walk", "ramp", "stairs"], "S2")
    a = write_dataset(base / "a", eps_a, fps=100, features=FEATURES,
                      gaitdata_meta={"sources": [{"path": "a.mcap", "sha256": "a" * 64}]})
    b = write_dataset(base / "b", eps_b, fps=100, features=FEATURES,
                      gaitdata_meta={"sources": [{"path": "b.mcap", "sha256": "b" * 64}]})
    return {"base": base, "a": a, "b": b, "eps_a": eps_a, "eps_b": eps_b}


def _same_as_scratch(ds: Dataset, episodes: list[tuple[dict[str, Any], str, Any]],
                     scratch: Path, features: dict[str, Feature] = FEATURES) -> None:
    """``ds`` equals a dataset written from scratch from ``episodes`` (frames, tasks, stats)."""
    ref = write_dataset(scratch, [(e[0], e[1]) for e in episodes], fps=100, features=features)
    assert ds.num_episodes == ref.num_episodes == len(episodes)
    assert ds.num_frames == ref.num_frames == sum(len(e[0]["action"]) for e in episodes)
    assert ds.tasks == ref.tasks
    for name in ds.features:
        np.testing.assert_array_equal(ds.to_numpy(name), ref.to_numpy(name))
    assert json.loads((ds.root / "meta/stats.json").read_text()) == json.loads(
        (ref.root / "meta/stats.json").read_text())
    stat_cols = [c for c in ref.episodes.columns if c.startswith(("stats/", "dataset_", "length",
                                                                   "tasks", "episode_index"))]
    for c in stat_cols:
        assert [np.asarray(v).tolist() for v in ds.episodes[c]] == [
            np.asarray(v).tolist() for v in ref.episodes[c]], c


def test_merge_renumbers_and_recomputes(two: dict[str, Any], tmp_path: Path) -> None:
    out = merge_datasets([two["a"].root, two["b"].root], tmp_path / "m")
    union = two["eps_a"] + two["eps_b"]
    _same_as_scratch(out, union, tmp_path / "scratch")
    assert out.num_episodes == 7 and out.num_frames == 40 + 25 + 60 + 33 + 1 + 50 + 12
    assert out.tasks == ["walk", "stairs", "ramp"]  # first use across a then b
    assert out.to_numpy("episode_index").tolist() == [
        e for e, n in enumerate([40, 25, 60, 33, 1, 50, 12]) for _ in range(n)]
    assert out.to_numpy("index").tolist() == list(range(out.num_frames))
    # every source's provenance kept; episode metadata carried with its origin
    assert [s["path"] for s in out.meta["sources"]] == ["a.mcap", "b.mcap"]
    assert [p["path"] for p in out.meta["edited_from"]] == [str(two["a"].root),
                                                            str(two["b"].root)]
    assert out.meta["edit"]["op"] == "merge"
    assert out.episode_metadata(4) == {"subject": "S2", "trial": 1,
                                       "origin": {"input": 1, "episode": 1}}


def test_merge_refuses_other_features_or_fps_writing_nothing(two: dict[str, Any],
                                                            tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    c = write_dataset(tmp_path / "c", [(_episode(rng, 5), "walk")], fps=50, features=FEATURES)
    small = {k: v for k, v in FEATURES.items() if k != "contact"}
    d = write_dataset(tmp_path / "d", [({k: v for k, v in _episode(rng, 5).items()
                                         if k != "contact"}, "walk")], fps=100, features=small)
    with pytest.raises(ConfigError) as err:
        merge_datasets([two["a"].root, c.root, d.root], tmp_path / "m")
    text = str(err.value)
    assert "fps 50 differs" in text and "feature 'contact'" in text
    assert not (tmp_path / "m").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c", "d"]


def test_delete_episodes(two: dict[str, Any], tmp_path: Path) -> None:
    out = delete_episodes(two["b"].root, [0, 2], tmp_path / "d")
    _same_as_scratch(out, [two["eps_b"][1], two["eps_b"][3]], tmp_path / "scratch")
    assert out.tasks == ["walk", "stairs"] and out.meta["edit"]["episodes"] == [0, 2]
    with pytest.raises(ConfigError, match=r"episodes 9 do not exist"):
        delete_episodes(two["b"].root, [9], tmp_path / "bad")
    with pytest.raises(ConfigError, match=r"no episode"):
        delete_episodes(two["b"].root, [0, 1, 2, 3], tmp_path / "bad")
    assert not (tmp_path / "bad").exists()


def test_select_keeps_and_drops_features(two: dict[str, Any], tmp_path: Path) -> None:
    keep = ["action", "contact"]
    out = select_features(two["a"].root, tmp_path / "k", keep=keep)
    sub = {k: FEATURES[k] for k in keep}
    _same_as_scratch(out, [({k: e[0][k] for k in keep}, e[1], None) for e in two["eps_a"]],
                     tmp_path / "scratch", features=sub)
    dropped = select_features(two["a"].root, tmp_path / "d", drop=["observation.state"])
    assert list(dropped.features)[:3] == ["action", "phase", "contact"]
    assert dropped.features["action"]["unit"] == ["N*m"]  # units kept
    with pytest.raises(ConfigError, match=r"no features \['timestamp'\].*always kept"):
        select_features(two["a"].root, tmp_path / "x", drop=["timestamp"])


def test_rename_task_merges_into_an_existing_one(two: dict[str, Any], tmp_path: Path) -> None:
    out = rename_task(two["b"].root, "ramp", "stairs", tmp_path / "r")
    renamed = [(e[0], "stairs" if e[1] == "ramp" else e[1], None) for e in two["eps_b"]]
    _same_as_scratch(out, renamed, tmp_path / "scratch")
    assert out.tasks == ["stairs", "walk"]
    assert out.to_numpy("task_index", episodes=1).tolist() == [1]
    with pytest.raises(ConfigError, match=r"no task 'run'"):
        rename_task(two["b"].root, "run", "x", tmp_path / "x")


def test_split_by_fraction_is_the_seeded_permutation(two: dict[str, Any], tmp_path: Path
                                                     ) -> None:
    m = merge_datasets([two["a"].root, two["b"].root], tmp_path / "m")
    parts = split_dataset(m.root, tmp_path / "s", fraction=0.6, seed=3)
    train = sorted(np.random.default_rng(3).permutation(7)[:4].tolist())  # round(0.6 * 7) = 4
    test = [e for e in range(7) if e not in train]
    union = two["eps_a"] + two["eps_b"]
    _same_as_scratch(parts["train"], [union[e] for e in train], tmp_path / "s1")
    _same_as_scratch(parts["test"], [union[e] for e in test], tmp_path / "s2")
    assert [parts["train"].episode_metadata(i)["origin"]["episode"] for i in range(4)] == train
    assert sorted(p.name for p in (tmp_path / "s").iterdir()) == ["test", "train"]
    with pytest.raises(ConfigError, match=r"int seed"):
        split_dataset(m.root, tmp_path / "x", fraction=0.5)


def test_split_by_episodes_task_and_predicate(two: dict[str, Any], tmp_path: Path) -> None:
    b, eps = two["b"], two["eps_b"]
    parts = split_dataset(b.root, tmp_path / "e", episodes=[3, 1])
    assert parts["selected"].num_frames == 1 + 12 and parts["rest"].num_frames == 33 + 50
    by_task = split_dataset(b.root, tmp_path / "t", by_task=True)
    assert {k: v.tasks for k, v in by_task.items()} == {
        "task-0": ["ramp"], "task-1": ["walk"], "task-2": ["stairs"]}
    _same_as_scratch(by_task["task-0"], [eps[0], eps[2]], tmp_path / "s0")
    pred = split_dataset(b.root, tmp_path / "p", where="length>=33")
    assert pred["match"].num_frames == 33 + 50 and pred["rest"].num_episodes == 2
    subj = split_dataset(b.root, tmp_path / "q", where="trial!=0")
    assert subj["match"].num_episodes == 3
    with pytest.raises(ConfigError, match=r"would have no episode"):
        split_dataset(b.root, tmp_path / "z", where="subject=S9")
    assert not (tmp_path / "z").exists()
    # no staging folder left behind
    assert sorted(p.name for p in tmp_path.iterdir()) == ["e", "p", "q", "s0", "t"]


@settings(max_examples=40, deadline=None)
@given(st.sampled_from(["=", "!=", "<", "<=", ">", ">="]), st.integers(-3, 3),
       st.integers(-3, 3))
def test_predicate_matches_python_comparison(op: str, have: int, want: int) -> None:
    import operator

    ops = {"=": operator.eq, "!=": operator.ne, "<": operator.lt, "<=": operator.le,
           ">": operator.gt, ">=": operator.ge}
    assert parse_predicate(f"k{op}{want}")({"k": have}) == ops[op](have, want)
    assert parse_predicate(f"k{op}{want}")({}) is False  # a missing key never matches


def test_cli_edit_exit_codes_and_nothing_written(two: dict[str, Any], tmp_path: Path,
                                                 run_gait: Any) -> None:
    a, b = str(two["a"].root), str(two["b"].root)
    status, out, err = run_gait("edit", "merge", a, b, "--out", tmp_path / "m", "--json")
    assert status == 0, err
    assert json.loads(out)["outputs"]["merged"]["episodes"] == 7
    for args in (["delete", a, "--episodes", "0-5"], ["split", a, "--where", "nonsense"],
                 ["select", a, "--keep", "nope"], ["rename-task", a, "nope", "x"],
                 ["merge", a, str(tmp_path / "missing")]):
        status, _, err = run_gait("edit", *args, "--out", tmp_path / "bad")
        assert status == 2, (args, err)
        assert err.strip() and "Traceback" not in err
    status, _, err = run_gait("edit", "split", a, "--by-task", "--out", tmp_path / "m")
    assert status == 2 and "already exists" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m"]
