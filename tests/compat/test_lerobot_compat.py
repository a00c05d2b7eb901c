"""Real lerobot releases load what gaitdata writes (and gaitdata reads what lerobot writes).

Every check runs once per lerobot environment (``lerobot_compat.ENVS``): 0.4.4 (Python 3.11,
<repo>/.cache/lerobot-env) and the current release, 0.6.x (Python >= 3.12,
<repo>/.cache/lerobot-latest-env). Each is built once by tests/compat/make_lerobot_env.sh from
its lock (minutes on the first run). The datasets (gaitdata-written ones with every dtype and
several data files, an appended one, the example, a real C3D trial, a simulated knee-prosthesis
session ingested as ``gait demo knee-fsm`` does, the outputs of every ``gait edit`` subcommand, and
datasets lerobot itself wrote) are built once and loaded by both: every frame, with
``delta_timestamps`` windows against ``GaitDataset``'s items, episode subsets, stats, the card.
Never skipped: on a machine without Python >= 3.12 the newest-lerobot half is not collected and
``test_newest_lerobot_is_checked_or_says_why`` prints (and warns) what to install.
"""

from __future__ import annotations

import copy
import itertools
import shutil
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from lerobot_compat import AVAILABLE_ENVS, ENVS, LerobotEnv, compare, run_lerobot
from newest_python import candidates, find_python312, missing_message, version_of
from torch_loader_compat import compare_items

from gaitdata.lerobot import (
    DEFAULT_FEATURES,
    Dataset,
    DatasetWriter,
    Feature,
    delete_episodes,
    merge_datasets,
    rename_task,
    select_features,
    split_dataset,
    write_example_dataset,
)
from gaitdata.torch import GaitDataset

ALL_DTYPES = {
    "observation.state": Feature("float32", (3,), names=["knee_angle_rad", "knee_vel_rad_s",
                                                         "load_z_n"],
                                 extra={"unit": ["rad", "rad/s", "N"]}),
    "observation.phase_frac": Feature("float32", (1,), names=["phase_frac"]),
    "action": Feature("float64", (1,), names=["torque_nm"], extra={"unit": ["N*m"]}),
    "action.impedance": Feature("float64", (3,), names=["k", "b", "theta_e"]),
    "fsm_state": Feature("int64", (1,)),
    "counters": Feature("int64", (2,), names=["stride", "sample"]),
    "in_stance": Feature("bool", (1,)),
    "contact": Feature("bool", (2,), names=["heel", "toe"]),
}


def _episode(rng: np.random.Generator, n: int) -> dict[str, Any]:
    return {
        "observation.state": rng.normal(size=(n, 3)).astype(np.float32),
        "observation.phase_frac": np.linspace(0, 1, n, dtype=np.float32),
        "action": rng.normal(size=n) * 30.0,
        "action.impedance": rng.normal(size=(n, 3)),
        "fsm_state": rng.integers(0, 4, size=n),
        "counters": np.stack([np.arange(n) // 50, np.arange(n)], axis=1),
        "in_stance": rng.random(n) < 0.6,
        "contact": rng.random((n, 2)) < 0.5,
    }


C3D = "gaitalytics_treadmill_events.c3d"
C3D_ANGLES = ("LKneeAngles", "RKneeAngles", "LHipAngles", "RHipAngles", "LAnkleAngles",
              "RAnkleAngles")


def write_c3d_strides(path: Path, root: Path) -> dict[str, Any]:
    """A real Vicon trial as a dataset: one episode per left stride (foot strike to foot strike).

    observation.state = sagittal hip/knee/ankle angles of both legs, converted deg -> rad.
    """
    import hashlib

    import ezc3d

    c = ezc3d.c3d(str(path))
    params = c["parameters"]
    labels = list(params["POINT"]["LABELS"]["value"])
    rate = float(c["header"]["points"]["frame_rate"])
    first = int(c["header"]["points"]["first_frame"])
    pts = c["data"]["points"]
    state = np.stack([pts[0, labels.index(lab), :] for lab in C3D_ANGLES], axis=1)
    state_rad = np.deg2rad(state)
    ev = params["EVENT"]
    times = np.asarray(ev["TIMES"]["value"], dtype=np.float64)[1]
    strikes = sorted(
        round(float(t) * rate) - first
        for t, lab, ctx in zip(times, ev["LABELS"]["value"], ev["CONTEXTS"]["value"], strict=True)
        if lab == "Foot Strike" and ctx == "Left"
    )
    strikes = [s for s in strikes if 0 <= s <= len(state_rad)]
    sha = hashlib.sha256(path.read_bytes()).hexdigest()
    features = {"observation.state": Feature(
        "float32", (6,),
        names=[lab.replace("Angles", "_flexion_rad").lower() for lab in C3D_ANGLES],
        extra={"unit": ["rad"] * 6})}
    with DatasetWriter(root, fps=int(rate), features=features, robot_type="human_gait_lab",
                       gaitdata_meta={"sources": [{"path": C3D, "sha256": sha}]}) as w:
        for a, b in itertools.pairwise(strikes):
            w.add_episode({"observation.state": state_rad[a:b]}, task="treadmill walking",
                          metadata={"source": C3D, "frames": [a, b]})
    return {"strikes": strikes, "state_rad": state_rad}


def write_simulated_session(root: Path) -> Path:
    """One simulated knee-prosthesis session, recorded and ingested as ``gait demo knee-fsm`` does.

    ``gait simulate knee-fsm`` (its recorder writes a ROS 2 MCAP bag) then ``gait ingest`` with the
    recipe datasets/knee-fsm-sim/mapping.toml; 1 session x 1 update x 3 cycles.
    """
    from gaitdata.pipeline import ingest
    from replay.systems.knee_fsm.demo import recipe_path
    from replay.systems.knee_fsm.record import record_sessions

    written = record_sessions(root.parent / f"{root.name}-recording", sessions=1, fmt="mcap",
                              seed=0, updates=1, cycles_per_update=3, subjects=[0])
    bag = Path(written.path)
    sources = [bag] if bag.is_file() or (bag / "metadata.yaml").is_file() else sorted(
        p for p in bag.iterdir() if p.suffix == ".mcap" or (p / "metadata.yaml").is_file())
    ingest(sources, mapping=recipe_path(), out=root, progress=False)
    return root


def window_of(ds: Dataset) -> tuple[dict[str, list[float]], list[int]]:
    """``delta_timestamps`` over a dataset's own features, and the items to compare.

    A past window on the first feature, a future one on the last (both leave the episode at its
    ends, so padding is exercised), one on ``timestamp``; items: the first two and last two frames
    of every episode (at most 12 episodes) and a seeded sample of 8 more.
    """
    names = [n for n in ds.features if n not in DEFAULT_FEATURES]
    f = ds.fps
    delta = {names[0]: [-3 / f, -1 / f, 0.0], "timestamp": [-1 / f, 0.0]}
    if len(names) > 1:
        delta[names[-1]] = [0.0, 1 / f, 2 / f, 5 / f]
    picked: set[int] = set()
    for e in range(min(ds.num_episodes, 12)):
        a, b = ds.episode_bounds(e)
        picked |= {i for i in (a, a + 1, b - 2, b - 1) if a <= i < b}
    rng = np.random.default_rng(0)
    picked |= set(rng.choice(ds.num_frames, size=min(8, ds.num_frames), replace=False).tolist())
    return delta, sorted(picked)


@pytest.fixture(scope="module")
def compat_roots(tmp_path_factory: pytest.TempPathFactory, gait_data_dir: Path
                 ) -> dict[str, Any]:
    """The gaitdata-written datasets every lerobot environment loads (built once)."""
    base = tmp_path_factory.mktemp("compat")
    rng = np.random.default_rng(42)
    roots: dict[str, Path] = {}

    roots["all_dtypes"] = base / "all_dtypes"
    tasks = ["level walking", "stairs ascent", "level walking", "ramp descent", "stairs ascent"]
    with DatasetWriter(roots["all_dtypes"], fps=200, features=ALL_DTYPES,
                       data_file_size_mb=0.01) as w:
        for n, task in zip((300, 120, 1, 250, 90), tasks, strict=True):
            w.add_episode(_episode(rng, n), task=task)

    roots["appended"] = base / "appended"
    with DatasetWriter(roots["appended"], fps=100, features=ALL_DTYPES) as w:
        w.add_episode(_episode(rng, 80), task="walk")
        w.add_episode(_episode(rng, 60), task="run")
    with DatasetWriter(roots["appended"], fps=100, features=ALL_DTYPES, mode="append") as w:
        w.add_episode(_episode(rng, 70), task="stairs")
        w.add_episode(_episode(rng, 50), task="walk")

    roots["example"] = base / "example"
    write_example_dataset(roots["example"])

    roots["c3d_real"] = base / "c3d_real"
    c3d = write_c3d_strides(gait_data_dir / C3D, roots["c3d_real"])

    roots["simulated"] = write_simulated_session(base / "simulated")

    # the outputs of gait edit (issue 30): each must load with zero mismatches too
    roots["edit_merge"] = merge_datasets([roots["appended"], roots["appended"]],
                                         base / "edit_merge").root
    split = split_dataset(roots["all_dtypes"], base / "edit_split", fraction=0.6, seed=0)
    roots["edit_split_train"] = split["train"].root
    roots["edit_split_test"] = split["test"].root
    roots["edit_delete"] = delete_episodes(roots["c3d_real"], [0, 4, 9], base / "edit_delete").root
    roots["edit_select"] = select_features(roots["all_dtypes"], base / "edit_select",
                                           drop=["contact", "counters"]).root
    roots["edit_rename"] = rename_task(roots["all_dtypes"], "level walking", "stairs ascent",
                                       base / "edit_rename").root
    return {"base": base, "roots": roots, "c3d": c3d}


@pytest.fixture(scope="module", params=AVAILABLE_ENVS)
def lerobot_results(request: pytest.FixtureRequest, compat_roots: dict[str, Any]
                    ) -> dict[str, Any]:
    """What one real lerobot release sees of every dataset (one child process per phase)."""
    env: LerobotEnv = ENVS[request.param]
    base = compat_roots["base"] / f"lerobot-{env.name}"
    base.mkdir()
    roots: dict[str, Path] = dict(compat_roots["roots"])
    ref_root = base / "lerobot_written"
    ref_spec: dict[str, Any] = {
        "fps": 50,
        "features": {"observation.state": {"dtype": "float32", "shape": [2], "names": ["a", "b"]},
                     "counters": {"dtype": "int64", "shape": [2], "names": None}},
        "episodes": [
            {"task": ["walk"] * 6, "data": {"observation.state": [[i, -i] for i in range(6)],
                                            "counters": [[i, 2 * i] for i in range(6)]}},
            {"task": ["stairs"] * 4, "data": {"observation.state": [[0.5, i] for i in range(4)],
                                              "counters": [[7, i] for i in range(4)]}},
        ],
    }
    windows = {k: window_of(Dataset.open(p)) for k, p in roots.items()}
    reqs: list[dict[str, Any]] = [
        {"root": str(p), "repo_id": f"gaitdata/{k}",
         "subset": list(dict.fromkeys([Dataset.open(p).num_episodes - 1, 0])),
         "window": {"delta_timestamps": windows[k][0], "indices": windows[k][1]}}
        for k, p in roots.items()
    ]
    reqs.append({"root": str(ref_root), "write": ref_spec})
    follow_names = ["lerobot_appended", "edit_of_lerobot"]

    def after(first: list[dict[str, Any]]) -> list[dict[str, Any]]:
        """gaitdata appends to the dataset lerobot wrote, and merges the two (gait edit); the same
        lerobot child then loads both."""
        if not first[-1].get("written"):
            return []
        roots["lerobot_appended"] = base / "lerobot_appended"
        shutil.copytree(ref_root, roots["lerobot_appended"])
        with DatasetWriter(roots["lerobot_appended"], fps=50, features=None, mode="append") as w:
            w.add_episode({"observation.state": np.full((3, 2), 0.25, np.float32),
                           "counters": np.array([[1, 2], [3, 4], [5, 6]])}, task="ramp")
        roots["edit_of_lerobot"] = merge_datasets([ref_root, roots["lerobot_appended"]],
                                                  base / "edit_of_lerobot").root
        for k in follow_names:
            windows[k] = window_of(Dataset.open(roots[k]))
        return [{"root": str(roots[k]), "repo_id": f"gaitdata/{k}", "subset": subset,
                 "window": {"delta_timestamps": windows[k][0], "indices": windows[k][1]}}
                for k, subset in zip(follow_names, ([2], [4, 0]), strict=True)]

    names = [*roots, "lerobot_written"]
    seen = run_lerobot(reqs, env, then=after)
    results = dict(zip(names + follow_names[:len(seen) - len(names)], seen, strict=True))
    return {"env": env, "roots": roots, "results": results, "ref_spec": ref_spec,
            "c3d": compat_roots["c3d"], "windows": windows}


def test_newest_lerobot_is_checked_or_says_why() -> None:
    """The current lerobot (>= 0.5) is checked wherever a Python >= 3.12 exists; else one line says
    so (printed, and as a warning in the summary of the run) with what to install."""
    env = ENVS["latest"]
    python = find_python312()
    if python is not None:
        v = version_of(python)
        assert v is not None and v >= (3, 12)
        assert "latest" in AVAILABLE_ENVS and env.python == python
        print(f"newest lerobot checked: lerobot {env.locked_version() or '(unlocked)'} "
              f"on Python {v[0]}.{v[1]} ({python})")
        return
    line = missing_message()
    print(line)
    warnings.warn(line, stacklevel=1)
    assert "latest" not in AVAILABLE_ENVS and not env.available
    for c in candidates():  # nothing that was looked at runs as >= 3.12
        v = version_of(c)
        assert v is None or v < (3, 12), c


def test_multiple_data_files_were_forced(compat_roots: dict[str, Any]) -> None:
    root = compat_roots["roots"]["all_dtypes"]
    files = sorted((root / "data").glob("*/*.parquet"))
    assert len(files) >= 2
    ds = Dataset.open(root)
    assert ds.episodes["data/file_index"].nunique() >= 2 and len(ds.tasks) == 3


EDIT_OUTPUTS = ["edit_merge", "edit_split_train", "edit_split_test", "edit_delete", "edit_select",
                "edit_rename", "edit_of_lerobot"]


LOADED = ["all_dtypes", "appended", "example", "c3d_real", "simulated", "lerobot_appended",
          *EDIT_OUTPUTS]


@pytest.mark.parametrize("name", LOADED)
def test_real_lerobot_loads_ours_with_zero_mismatches(lerobot_results: dict[str, Any],
                                                      name: str) -> None:
    root = lerobot_results["roots"][name]
    seen = lerobot_results["results"][name]
    assert "error" not in seen, seen.get("traceback")
    mismatches = compare(root, seen)
    assert mismatches == []
    assert_lerobot_version(lerobot_results["env"], seen["versions"]["lerobot"])
    ds = Dataset.open(root)
    assert seen["len"] == ds.num_frames > 0
    assert len(seen["task"]) == ds.num_frames
    assert set(seen["columns"]) == set(ds.features)
    assert seen["subset"]["len"] == sum(
        ds.episode_bounds(e)[1] - ds.episode_bounds(e)[0] for e in seen["subset"]["episodes"])


def assert_lerobot_version(env: LerobotEnv, got: str) -> None:
    """The child ran the release the env's lock pins (unlocked: 0.4.x resp. >= 0.5)."""
    want = env.locked_version()
    if want is not None:
        assert got == want, (env.name, got)
    else:
        major_minor = tuple(int(x) for x in got.split(".")[:2])
        assert (major_minor >= (0, 5)) == env.needs_py312, (env.name, got)


@pytest.mark.parametrize("name", LOADED)
def test_delta_timestamps_items_equal_gaitdataset(lerobot_results: dict[str, Any],
                                                  name: str) -> None:
    """``LeRobotDataset(root, delta_timestamps=…)`` items equal ``GaitDataset``'s exactly (keys in
    order, dtype, shape, values, ``*_is_pad``, task) at every episode edge and a seeded sample."""
    root = lerobot_results["roots"][name]
    seen = lerobot_results["results"][name]
    assert "error" not in seen, seen.get("traceback")
    delta, indices = lerobot_results["windows"][name]
    ours = GaitDataset(root, delta_timestamps=delta)
    assert compare_items(ours, seen["window"], indices) == []
    pads = [k for it in seen["window"]["items"] for k, v in it.items()
            if k.endswith("_is_pad") and any(v["value"])]
    assert pads  # the windows left an episode somewhere: padding was compared too
    assert len(seen["window"]["items"]) == len(indices) > 0


def test_compare_detects_mismatches(lerobot_results: dict[str, Any]) -> None:
    """The comparison is not vacuous: a changed value, task, bound or stat is reported."""
    root = lerobot_results["roots"]["all_dtypes"]
    seen = copy.deepcopy(lerobot_results["results"]["all_dtypes"])
    seen["columns"]["observation.state"][17][1] += 1e-3
    seen["columns"]["contact"][3][0] = not seen["columns"]["contact"][3][0]
    seen["task"][5] = "something else"
    seen["episodes"]["to"][0] += 1
    seen["stats"]["action"]["q50"][0] += 1.0
    seen["len"] += 1
    seen["window"]["items"][1]["timestamp_is_pad"]["value"][0] ^= True
    text = "\n".join(compare(root, seen))
    delta, indices = lerobot_results["windows"]["all_dtypes"]
    window_text = "\n".join(compare_items(GaitDataset(root, delta_timestamps=delta),
                                           seen["window"], indices))
    assert f"item {indices[1]} timestamp_is_pad value" in window_text, window_text
    for needle in ("feature 'observation.state': 1 frames differ (first at 17",
                   "feature 'contact': 1 frames differ (first at 3", "item['task'] differs",
                   "episode boundaries differ", "stats action.q50", "len(dataset)"):
        assert needle in text, text


def test_gaitdata_reads_a_lerobot_written_dataset(lerobot_results: dict[str, Any]) -> None:
    seen = lerobot_results["results"]["lerobot_written"]
    assert seen.get("written"), seen.get("traceback")
    ds = Dataset.open(seen["root"])
    spec = lerobot_results["ref_spec"]
    assert ds.num_episodes == 2 and ds.num_frames == 10 and ds.tasks == ["walk", "stairs"]
    want = np.concatenate([np.asarray(e["data"]["observation.state"], np.float32)
                           for e in spec["episodes"]])
    np.testing.assert_array_equal(ds.to_numpy("observation.state"), want)
    np.testing.assert_array_equal(ds.to_numpy("observation.state.b", episodes=1),
                                  np.arange(4, dtype=np.float32))
    assert ds.to_numpy("counters", episodes=[1])[:, 0].tolist() == [7] * 4
    assert ds.stats["counters"]["max"].tolist() == [7, 10]


def test_real_c3d_trial_round_trip(lerobot_results: dict[str, Any]) -> None:
    """Known answer on a real recording: 11 left foot strikes -> 10 strides, C3D values kept."""
    c3d = lerobot_results["c3d"]
    ds = Dataset.open(lerobot_results["roots"]["c3d_real"])
    strikes = c3d["strikes"]
    assert len(strikes) == 11 and ds.num_episodes == 10 and ds.fps == 100
    assert [ds.episode_bounds(e)[1] - ds.episode_bounds(e)[0] for e in range(10)] == list(
        np.diff(strikes))
    np.testing.assert_array_equal(
        ds.to_numpy("observation.state"),
        c3d["state_rad"][strikes[0]:strikes[-1]].astype(np.float32))
    knee = ds.to_numpy("observation.state.lknee_flexion_rad")
    assert 0.9 < knee.max() < 1.3  # ~55-70 deg peak swing flexion
    assert ds.episode_metadata(3)["frames"] == [strikes[3], strikes[4]]
    assert len(ds.meta["sources"][0]["sha256"]) == 64
    seen = lerobot_results["results"]["c3d_real"]
    assert seen["episodes"]["length"] == list(np.diff(strikes))


def test_append_to_a_lerobot_written_dataset(lerobot_results: dict[str, Any]) -> None:
    ds = Dataset.open(lerobot_results["roots"]["lerobot_appended"])
    assert ds.num_episodes == 3 and ds.tasks == ["walk", "stairs", "ramp"]
    assert ds.episodes["data/file_index"].tolist() == [0, 0, 1]
    assert ds.to_numpy("counters", episodes=2).tolist() == [[1, 2], [3, 4], [5, 6]]
    assert lerobot_results["results"]["lerobot_appended"]["task"][-1] == "ramp"


@pytest.mark.parametrize("name", ["all_dtypes", "c3d_real", "simulated", *EDIT_OUTPUTS])
def test_dataset_card_front_matter_as_the_hub_reads_it(lerobot_results: dict[str, Any],
                                                       name: str) -> None:
    """huggingface_hub's DatasetCard (in the lerobot environment) parses our README.md."""
    card = lerobot_results["results"][name]["card"]
    assert card["license"] == "unknown" and card["task_categories"] == ["robotics"]
    assert card["tags"][:2] == ["LeRobot", "gaitdata"]
    assert card["configs"] == [{"config_name": "default", "data_files": "data/*/*.parquet"}]
    root = lerobot_results["roots"][name]
    assert sorted(root.glob(card["configs"][0]["data_files"]))  # the glob finds the data files


def test_edit_outputs_have_the_known_counts(lerobot_results: dict[str, Any]) -> None:
    roots, results = lerobot_results["roots"], lerobot_results["results"]
    app = Dataset.open(roots["appended"])
    assert results["edit_merge"]["num_episodes"] == 2 * app.num_episodes
    assert results["edit_merge"]["len"] == 2 * app.num_frames
    assert results["edit_merge"]["episodes"]["tasks"] == 2 * [[t] for t in
                                                               ["walk", "run", "stairs", "walk"]]
    n_split = results["edit_split_train"]["len"] + results["edit_split_test"]["len"]
    assert n_split == Dataset.open(roots["all_dtypes"]).num_frames
    lengths = results["c3d_real"]["episodes"]["length"]
    assert results["edit_delete"]["episodes"]["length"] == [
        n for i, n in enumerate(lengths) if i not in (0, 4, 9)]
    assert set(results["edit_select"]["features"]) == set(
        Dataset.open(roots["all_dtypes"]).features) - {"contact", "counters"}
    assert set(results["edit_rename"]["task"]) == {"stairs ascent", "ramp descent"}
    assert results["edit_of_lerobot"]["episodes"]["length"] == [6, 4, 6, 4, 3]
    assert results["edit_of_lerobot"]["episodes"]["tasks"] == [["walk"], ["stairs"], ["walk"],
                                                               ["stairs"], ["ramp"]]


@pytest.mark.parametrize("env_name", AVAILABLE_ENVS)
def test_environment_is_exactly_its_lock(env_name: str) -> None:
    """Reproducible: every distribution in the built env has the locked version, nothing else is
    installed (unlocked, as in `make test-latest`: lerobot is the series the env is for)."""
    import importlib.util

    from lerobot_compat import ensure_lerobot_env

    env = ENVS[env_name]
    python = ensure_lerobot_env(env)
    spec = importlib.util.spec_from_file_location(
        "lock_tool", Path(__file__).resolve().parents[2] / "requirements" / "lock.py")
    assert spec is not None and spec.loader is not None
    lock_tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(lock_tool)
    have = lock_tool.installed(str(python))
    have.pop("gaitdata", None)  # the checkout's own metadata, seen from the cwd (as lock.py check)
    if env.lock:
        assert lock_tool.diff(lock_tool.parse(Path(env.lock)), have) == []
        assert have["lerobot"] == env.locked_version()
    assert_lerobot_version(env, have["lerobot"])
