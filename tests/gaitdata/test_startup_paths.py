"""Start-up paths of issue 31: what `gait info`, `gait inspect` and `gait bo suggest` import, and
that the faster paths compute what the slow ones did.

- `gait info` counts gait cycles on :func:`gaitdata.gait.dataset.segment_rows` (no pandas): the
  same count, episodes, duration mean / std and stance as the old summary of the pandas table of
  :func:`gaitdata.gait.segment`, on datasets that exercise both sides, standing cycles left out,
  logged events and no event source;
- the registry reads ``entry_points.txt`` itself: the same entries as ``importlib.metadata``,
  with distributions shadowed on ``sys.path`` and a zip on the path;
- the ROS 1 index path names topics as rosbags does;
- `gait info` and `gait inspect` import no ``numpy.ma`` (``np.unique``, ``np.percentile``,
  ``np.median`` and ``np.nanmedian`` do): the replacements in ``gaitdata.gait._orderstats`` and
  the ROS decoder compute the same numbers bit for bit; ``gaitdata.gait`` imports its modules on
  first use (the same names, the same objects); neither command imports ``shutil`` (the CLI's
  help formatter finds the terminal width itself: the same help texts as argparse's), `gait
  inspect` of a ROS 1 bag no ``sqlite3`` or ``tempfile``;
- the ROS inspection walks message definitions without generating rosbags' (de)serialisers:
  :func:`~gaitdata.sources.ros._layout.msg_fields` equals ``get_msgdef(...).fields``.

Imports are checked in fresh interpreters through ``sys.modules``; no timings (those are in
bench/bench_startup.py).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.typing import NDArray

from gaitdata.commands.info import cycles_summary
from gaitdata.gait import segment
from gaitdata.gait.dataset import segment_rows
from gaitdata.lerobot import Dataset, Feature, write_dataset, write_example_dataset
from gaitdata.sources.ros._ros1 import normalize_topic

SLOW = ("pandas", "matplotlib", "scipy", "torch", "sklearn")


def _loaded(code: str, names: tuple[str, ...]) -> list[str]:
    probe = ("import sys, json, contextlib, io\n"
             "with contextlib.redirect_stdout(io.StringIO()):\n"
             + "".join(f"    {line}\n" for line in code.splitlines())
             + f"print(json.dumps(sorted(m for m in {names!r} if m in sys.modules)))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         check=True)
    loaded: list[str] = json.loads(out.stdout.strip().splitlines()[-1])
    return loaded


def test_gait_info_with_cycles_imports_no_pandas(tmp_path: Path) -> None:
    roots = [write_example_dataset(tmp_path / "ex").root, _two_sided(tmp_path / "two"),
             _logged(tmp_path / "sparse", sparse=True), _logged_both_sides(tmp_path / "both")]
    code = "from gaitdata.cli import main\n" + "".join(
        f"assert main(['info', {str(r)!r}]) == 0\n" for r in roots)
    lazy = ("gaitdata.gait.bands", "gaitdata.gait.spatiotemporal", "gaitdata.gait.phase",
            "gaitdata.lerobot.parts", "gaitdata.lerobot.card")
    assert _loaded(code, (*SLOW, "numpy.ma", "shutil", *lazy)) == []


def test_gait_inspect_of_a_ros1_bag_imports_no_ros2_reader(bags_dir: Path) -> None:
    bag = bags_dir / "segbot_arm__grab_2015.bag"
    code = f"from gaitdata.cli import main\nassert main(['inspect', {str(bag)!r}]) == 0"
    heavy = (*SLOW, "rosbags.rosbag2", "ruamel.yaml", "gaitdata.sources.ros._sqlite",
             "gaitdata.sources.ros._mcap", "mcap", "numpy.ma", "sqlite3", "tempfile", "shutil")
    assert _loaded(code, heavy) == []


def test_gait_bo_suggest_imports_no_fitting_library(tmp_path: Path) -> None:
    session = str(tmp_path / "bo")
    setup = (f"from gaitdata.cli import main\n"
             f"assert main(['bo', 'init', {session!r}, '--bounds', '0.1', '1.0']) == 0\n"
             f"for x, y in ((0.2, 0.1), (0.9, 0.2)):\n"
             f"    assert main(['bo', 'observe', {session!r}, '--x', str(x), '--y', str(y)]) == 0")
    subprocess.run([sys.executable, "-c", setup], check=True, capture_output=True)
    code = f"from gaitdata.cli import main\nassert main(['bo', 'suggest', {session!r}]) == 0"
    assert _loaded(code, SLOW) == []


# ---- gait info's cycle count: the pandas table of segment() is the reference ----------------

def _old_summary(ds: Any) -> dict[str, Any]:
    """What `gait info` computed before issue 31 (on the pandas table of segment)."""
    from gaitdata.errors import GaitDataError

    try:
        cyc = segment(ds)
    except (GaitDataError, KeyError, ValueError) as err:
        why = err.problems[0] if isinstance(err, GaitDataError) else str(err)
        return {"count": 0, "note": f"{why} (see `gait cycles --help` to name the signals)"}
    if len(cyc) == 0:
        return {"count": 0, "note": "no complete gait cycle found; try `gait cycles --contact F`"}
    dur = cyc["duration_s"].to_numpy(dtype=float)
    return {
        "count": len(cyc),
        "episodes": int(cyc["episode"].nunique()),
        "duration_s": {"mean": float(dur.mean()), "std": float(dur.std())},
        "stance_fraction_mean": float(cyc["stance_fraction"].to_numpy(dtype=float).mean()),
    }


def _load(t: NDArray[np.float64], period_s: float, shift_s: float,
          stand: tuple[float, float] | None) -> NDArray[np.float64]:
    """A foot's vertical load (N): 700 N in the first 60 % of each stride, ~0 in swing; standing
    (700 N throughout) between ``stand`` = (from, to) s."""
    phase = ((t - shift_s) / period_s) % 1.0
    f = np.where(phase < 0.6, 700.0, 5.0) + 3.0 * np.sin(7.0 * t)
    if stand is not None:
        f[(t >= stand[0]) & (t < stand[1])] = 700.0
    return np.asarray(f, dtype=np.float64)


def _two_sided(root: Path) -> Path:
    fps = 100
    episodes = []
    for k, (period, stand) in enumerate(((1.05, None), (1.1, (3.0, 7.0)), (0.98, None))):
        t = np.arange(int(12 * fps)) / fps
        knee_l = 0.6 * np.clip(np.sin(2 * np.pi * t / period), 0, None)
        knee_r = 0.6 * np.clip(np.sin(2 * np.pi * (t - period / 2) / period), 0, None)
        state = np.column_stack([
            _load(t, period, 0.1 * k, stand), _load(t, period, 0.1 * k + period / 2, stand),
            knee_l, knee_r,
        ]).astype(np.float32)
        episodes.append(({"observation.state": state}, "walk", {"mass_kg": 71.0}))
    names = ["load_left_n", "load_right_n", "knee_left_angle_rad", "knee_right_angle_rad"]
    write_dataset(root, episodes, fps=fps,
                  features={"observation.state": Feature("float32", (4,), names)})
    return root


def _logged(root: Path, sparse: bool) -> Path:
    fps = 100
    episodes = []
    for k in range(2):
        t = np.arange(10 * fps) / fps
        hs = np.arange(0.3 + 0.05 * k, 9.5, 1.02)
        if sparse and k == 1:
            hs = hs[::3]
        events = {"heel_strike": [float(x) for x in hs], "toe_off": [float(x + 0.62) for x in hs]}
        load = _load(t, 1.02, 0.3 + 0.05 * k, None).astype(np.float32)[:, None]
        episodes.append(({"observation.load": load}, "walk", {"events": events}))
    write_dataset(root, episodes, fps=fps,
                  features={"observation.load": Feature("float32", (1,), ["grf_z_n"])})
    return root


def _logged_both_sides(root: Path) -> Path:
    fps = 100
    episodes = []
    for k in range(2):
        t = np.arange(10 * fps) / fps
        events: dict[str, list[float]] = {}
        for side, shift in (("left", 0.2), ("right", 0.71)):
            hs = np.arange(shift + 0.03 * k, 9.5, 1.02)
            events[f"heel_strike_{side}"] = [float(x) for x in hs]
            events[f"toe_off_{side}"] = [float(x + 0.61) for x in hs]
        knee = np.column_stack([0.5 * np.clip(np.sin(2 * np.pi * (t - s) / 1.02), 0, None)
                                for s in (0.2, 0.71)]).astype(np.float32)
        episodes.append(({"observation.state": knee}, "walk", {"events": events}))
    names = ["knee_left_angle_rad", "knee_right_angle_rad"]
    write_dataset(root, episodes, fps=fps,
                  features={"observation.state": Feature("float32", (2,), names)})
    return root


def _no_events(root: Path) -> Path:
    xy = np.column_stack([np.linspace(0, 1, 50), np.zeros(50)]).astype(np.float32)
    write_dataset(root, [({"observation.state": xy}, "drive")], fps=10,
                  features={"observation.state": Feature("float32", (2,), ["x", "y"])})
    return root


def test_info_cycle_summary_equals_the_pandas_table(tmp_path: Path) -> None:
    datasets = {
        "example": write_example_dataset(tmp_path / "ex").root,
        "standing": _two_sided(tmp_path / "two"),
        "logged, both sides": _logged_both_sides(tmp_path / "both"),
        "logged events": _logged(tmp_path / "logged", sparse=False),
        "sparse logged events": _logged(tmp_path / "sparse", sparse=True),
        "no event source": _no_events(tmp_path / "xy"),
    }
    counts = {}
    for label, root in datasets.items():
        ds = Dataset.open(root)
        new, old = cycles_summary(ds), _old_summary(ds)
        assert json.dumps(new) == json.dumps(old), label  # the same floats, bit for bit
        counts[label] = new["count"]
    # the datasets exercise what they are named for
    assert counts["standing"] > 0 and counts["logged events"] > 0
    assert counts["no event source"] == 0
    standing = segment(Dataset.open(datasets["standing"]))
    assert any("standing" in n for n in standing.attrs["event_notes"])
    assert set(segment(Dataset.open(datasets["logged, both sides"]))["side"]) == {"left", "right"}
    sparse = segment(Dataset.open(datasets["sparse logged events"]))
    assert sparse.attrs["event_source"] == "contact+logged" and len(sparse)


def test_segment_rows_are_the_rows_of_the_segment_table(tmp_path: Path) -> None:
    import pandas as pd

    ds = Dataset.open(_two_sided(tmp_path / "two"))
    table = segment(ds)
    rows = pd.DataFrame(segment_rows(ds))
    assert len(rows) == len(table) > 0
    for col in rows.columns:  # every cycle-table column, values and NaNs where they were
        pd.testing.assert_series_equal(rows[col], table[col], check_dtype=False, rtol=0, atol=0)


# ---- the registry reads entry_points.txt as importlib.metadata does -------------------------

_TOY = """\
# a comment
[console_scripts]
toy = toy.cli:main

[gaitdata.demos]
toy-walk = toy.demos:walk
 shadowed-name  =  toy.demos:first [extra]

[gaitdata.learners]
toy-bc = toy.learners:ToyBC
"""


def _dist(folder: Path, dirname: str, name: str, entry_points: str) -> None:
    info = folder / dirname
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n\nbody\n")
    (info / "entry_points.txt").write_text(entry_points)


def _registry_vs_metadata(pythonpath: list[Path]) -> tuple[Any, Any]:
    code = (
        "import json, importlib.metadata as md\n"
        "from gaitdata import registry\n"
        "ours = {k: [[n, e.target, e.distribution] for n, e in registry.entries(k).items()]\n"
        "        for k in registry.KINDS}\n"
        "eps = md.entry_points()\n"
        "ref = {}\n"
        "for k in registry.KINDS:\n"
        "    found = {}\n"
        "    for ep in eps.select(group='gaitdata.' + k):\n"
        "        if ep.name not in found:\n"
        "            found[ep.name] = [ep.name, ep.value.split('[')[0].strip(),\n"
        "                              ep.dist.metadata['Name']]\n"
        "    ref[k] = [found[n] for n in sorted(found)]\n"
        "print(json.dumps([ours, ref]))\n"
    )
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(str(p) for p in pythonpath))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr
    ours, ref = json.loads(out.stdout)
    return ours, ref


def test_registry_scan_equals_importlib_metadata(tmp_path: Path) -> None:
    first, second = tmp_path / "first", tmp_path / "second"
    _dist(first, "toy_gait-0.1.dist-info", "toy-gait", _TOY)
    _dist(first, "other_toy-1.0.dist-info", "Other.Toy",
          "[gaitdata.demos]\nshadowed-name = other.demos:second\n")
    _dist(first, "no_entry_points-2.0.dist-info", "no-entry-points", "")
    # the same distribution later on the path: shadowed, as importlib.metadata shadows it
    _dist(second, "Toy.Gait-0.2.dist-info", "Toy.Gait", "[gaitdata.demos]\nlater = toy2:x\n")
    ours, ref = _registry_vs_metadata([first, second])
    assert ours == ref
    demos = {n: (target, dist) for n, target, dist in ours["demos"]}
    assert demos["toy-walk"] == ("toy.demos:walk", "toy-gait") and "later" not in demos
    assert demos["shadowed-name"][0] in ("toy.demos:first", "other.demos:second")
    assert ["toy-bc", "toy.learners:ToyBC", "toy-gait"] in ours["learners"]
    # a zip on the path: read by importlib.metadata itself, the same entries
    with zipfile.ZipFile(tmp_path / "plugins.zip", "w") as z:
        z.writestr("zipped_toy-0.1.dist-info/METADATA", "Name: zipped-toy\n\n")
        z.writestr("zipped_toy-0.1.dist-info/entry_points.txt",
                   "[gaitdata.demos]\nzipped = zt:demo\n")
    ours, ref = _registry_vs_metadata([tmp_path / "plugins.zip", first])
    assert ours == ref and ["zipped", "zt:demo", "zipped-toy"] in ours["demos"]


@given(st.lists(st.sampled_from(["", "a", "b_c", "~x", " "]), max_size=5),
       st.booleans(), st.booleans())
def test_ros1_topic_names_as_rosbags_normalises_them(parts: list[str], lead: bool,
                                                     trail: bool) -> None:
    from rosbags.rosbag1.reader import normalize

    name = ("/" if lead else "") + "/".join(parts) + ("/" if trail else "")
    if name:
        assert normalize_topic(name) == normalize(name)


def test_vector_features_read_without_compute_equal_pyarrows_flatten(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    episodes = [({"observation.state": rng.normal(size=(n, 3)).astype(np.float32)}, "walk")
                for n in (37, 5, 61, 1)]
    for size in (1e-3, None):  # a file per episode; every episode in one file
        _check_vectors(tmp_path / f"vec-{size}", episodes, size)


def _check_vectors(root: Path, episodes: list[Any], size: float | None) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    options = {} if size is None else {"data_file_size_mb": size}
    write_dataset(root, episodes, fps=50, **options,
                  features={"observation.state": Feature("float32", (3,), ["a", "b", "c"])})
    ds = Dataset.open(root)
    files = sorted((root / "data").rglob("*.parquet"))
    table = pa.concat_tables([pq.read_table(f) for f in files])
    ep_index = table.column("episode_index").to_numpy()
    full = np.concatenate([c.flatten().to_numpy() for c in
                           table.column("observation.state").chunks]).reshape(-1, 3)
    for e in range(len(episodes)):
        ref = full[ep_index == e]
        assert np.array_equal(ds.to_numpy("observation.state", episodes=[e]), ref)
        assert np.array_equal(ds.to_numpy("observation.state.b", episodes=[e]), ref[:, 1])
        assert np.array_equal(ref, episodes[e][0]["observation.state"])


@given(st.lists(st.one_of(st.none(), st.lists(st.floats(width=32, allow_nan=False), min_size=2,
                                              max_size=2)),
                min_size=0, max_size=12),
       st.integers(0, 12), st.integers(0, 12))
def test_flat_values_of_a_sliced_fixed_size_list_equal_flatten(
    rows: list[list[float] | None], start: int, length: int
) -> None:
    import pyarrow as pa

    from gaitdata.lerobot.reader import _flat_values

    arr = pa.array(rows, type=pa.list_(pa.float32(), 2)).slice(start, length)
    assert _flat_values(arr).equals(arr.flatten())


# ---- no numpy.ma: the same order statistics, the same distinct values ------------------------

_REALS = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([0.0, -0.0]))


@given(st.lists(_REALS, min_size=1, max_size=40),
       st.sampled_from(["float64", "float32", "int64", "uint8"]),
       st.one_of(st.sampled_from([0, 1.0, 2.0, 50, 98.0, 99.0, 100]),
                 st.floats(0.0, 100.0)))
def test_percentile_is_numpys_bit_for_bit(values: list[float], dtype: str, q: float) -> None:
    import warnings

    from gaitdata.gait._orderstats import percentile

    if dtype in ("int64", "uint8"):
        a = np.array([int(abs(v)) % 250 if np.isfinite(v) else 7 for v in values], dtype=dtype)
    else:
        with np.errstate(over="ignore"):
            a = np.array(values).astype(dtype)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        ours, ref = percentile(a, q), np.percentile(a, q)
    assert type(ours) is type(ref)
    assert np.asarray(ours).tobytes() == np.asarray(ref).tobytes()


@given(st.lists(_REALS, min_size=1, max_size=40), st.booleans())
def test_median_is_numpys_bit_for_bit(values: list[float], f32: bool) -> None:
    import warnings

    from gaitdata.gait._orderstats import median, nanmedian

    with np.errstate(over="ignore"):
        a = np.array(values).astype(np.float32 if f32 else np.float64)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        assert np.asarray(median(a)).tobytes() == np.asarray(np.median(a)).tobytes()
        ours, ref = nanmedian(a), np.nanmedian(a)
    assert type(ours) is type(ref)
    kept = a[~np.isnan(a)]
    if kept.size and np.isfinite(kept).all() and ref != 0:  # a zero median: its sign may differ
        assert np.asarray(ours).tobytes() == np.asarray(ref).tobytes()
    else:
        assert ours == ref or (np.isnan(ours) and np.isnan(ref))


@given(st.lists(st.binary(min_size=3, max_size=3), max_size=30))
def test_distinct_byte_strings_and_ints_are_np_unique(items: list[bytes]) -> None:
    from gaitdata.sources.ros._vector import _distinct

    flat = np.frombuffer(b"".join(items), dtype="V3") if items else np.zeros(0, dtype="V3")
    assert [bytes(v) for v in _distinct(flat)] == [bytes(v) for v in np.unique(flat)]
    ints = np.array([len(set(b)) * b[0] if b else 0 for b in items], dtype=np.int64)
    assert _distinct(ints).tolist() == np.unique(ints).tolist()


def test_gait_package_names_are_its_modules_objects() -> None:
    import importlib

    import gaitdata.gait as gait

    for name in gait.__all__:
        module = importlib.import_module(gait._LAZY[name])
        assert getattr(gait, name) is getattr(module, name), name
    assert gait.events is importlib.import_module("gaitdata.gait.events")
    assert set(gait.__all__) <= set(dir(gait))


def test_msg_fields_equal_rosbags_msgdef_fields(bags_dir: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    from rosbags.typesys import Stores, get_typestore

    from gaitdata.sources.ros import RosReader, _types
    from gaitdata.sources.ros._layout import msg_fields

    monkeypatch.setattr(_types, "_STORES", {})  # a store of this process may have decoded

    humble = get_typestore(Stores.ROS2_HUMBLE)
    names = sorted(humble.fielddefs)
    assert len(names) > 100
    for name in names[::3]:  # every third of the standard types: ~1 s of code generation
        assert msg_fields(humble, name) == humble.get_msgdef(name).fields, name
    stores = []
    for bag in ("segbot_arm__grab_2015.bag", "rosbagjs__example.bag"):
        reader = RosReader(bags_dir / bag)
        try:
            reader.inspect()
            stores += [ts for ts, _ in reader._ctx.types.values()]
        finally:
            reader.close()
    assert len(stores) == 2
    for ts in stores:
        assert not ts.cache  # inspecting generated no (de)serialiser
        for name in sorted(ts.fielddefs):
            assert msg_fields(ts, name) == ts.get_msgdef(name).fields, name


def test_help_texts_are_argparses_at_every_width() -> None:
    # the CLI's formatter finds the terminal width without shutil: the same texts as argparse's
    code = (
        "import argparse, json\n"
        "from gaitdata import cli\n"
        "def texts():\n"
        "    p = cli.build_parser()\n"
        "    subs = p._subparsers._group_actions[0].choices.values()\n"
        "    return [p.format_help(), p.format_usage(), *(s.format_help() for s in subs)]\n"
        "ours = texts()\n"
        "cli._Formatter = argparse.HelpFormatter\n"
        "cli._RawDescription = argparse.RawDescriptionHelpFormatter\n"
        "print(json.dumps([ours, texts()]))\n"
    )
    for env in ({}, {"COLUMNS": "50", "LINES": "10"}, {"COLUMNS": "200"},
                {"COLUMNS": "x", "LINES": "5"}, {"COLUMNS": "-3"}):
        run_env = {k: v for k, v in os.environ.items() if k not in ("COLUMNS", "LINES")}
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             env={**run_env, **env}, check=True)
        ours, ref = json.loads(out.stdout)
        assert ours == ref and len(ours) > 10, env
