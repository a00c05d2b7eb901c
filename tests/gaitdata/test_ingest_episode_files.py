"""One episode from several files of one trial (issue 25, item 6): the real gaitmap recording —
two foot IMUs in one CSV, the motion-capture initial / terminal contacts of both feet in another
(one stream with a ``foot`` label, times in IMU samples at 204.8 Hz) — becomes one episode with
per-side contact events. Known answers: the contact sample numbers read from the CSV here with
the ``csv`` module, divided by the rate."""

from __future__ import annotations

import csv
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from gaitdata.errors import MappingError
from gaitdata.lerobot import Dataset
from gaitdata.mapping import Mapping

RATE_HZ = 204.8
MAPPING = """
fps = 200
[time]
topic = ""
rate_hz = 204.8
[features."observation.imu_left"]
gyr_y = { topic = "", field = "left_sensor.gyr_y", scale = 0.017453292519943295, unit = "rad/s" }
[episode]
files = { strides = "gaitmap_stride_events_sample.csv" }
[events.ic]   # initial contacts of both feet, one stream with the foot beside it
topic = "@strides:"
field = "ic"
rate_hz = 204.8
split_by = "foot"
labels = { left = "initial_contact_left", right = "initial_contact_right" }
[events.tc]
topic = "@strides:"
field = "tc"
rate_hz = 204.8
split_by = "foot"
labels = { left = "terminal_contact_left", right = "terminal_contact_right" }
"""


def _contacts(path: Path, column: str, foot: str) -> list[float]:
    with path.open(newline="") as fh:
        return sorted(float(r[column]) / RATE_HZ for r in csv.DictReader(fh) if r["foot"] == foot)


def test_imu_and_contact_files_become_one_episode(
    gait_data_dir: Path, tmp_path: Path, run_gait: Any
) -> None:
    m = tmp_path / "m.toml"
    m.write_text(MAPPING)
    out = tmp_path / "ds"
    code, stdout, err = run_gait("ingest", gait_data_dir / "gaitmap_imu_sample.csv", "--mapping",
                                 m, "--out", out, "--no-progress")
    assert code == 0, err
    ds = Dataset.open(out)
    assert ds.num_episodes == 1 and "1 file(s)" in stdout
    meta = ds.episode_metadata(0)
    strides = gait_data_dir / "gaitmap_stride_events_sample.csv"
    assert meta["files"]["strides"]["path"] == str(strides)
    import hashlib

    assert meta["files"]["strides"]["sha256"] == hashlib.sha256(strides.read_bytes()).hexdigest()
    assert f"gaitmap_imu_sample.csv + strides: {strides} [csv]" in stdout
    ev = meta["events"]
    for side in ("left", "right"):
        np.testing.assert_allclose(ev[f"initial_contact_{side}"],
                                   _contacts(strides, "ic", side), atol=1e-9)
        np.testing.assert_allclose(ev[f"terminal_contact_{side}"],
                                   _contacts(strides, "tc", side), atol=1e-9)
    assert len(ev["initial_contact_left"]) == 28 and len(ev["initial_contact_right"]) == 29
    # same-side contacts: stride times of walking (about 1 s), not alternating steps
    stride_s = np.diff(ev["initial_contact_left"])
    assert 0.9 < float(np.median(stride_s)) < 1.3


def test_inspect_shows_the_label_column_and_its_values(gait_data_dir: Path, run_gait: Any) -> None:
    code, out, err = run_gait("inspect", gait_data_dir / "gaitmap_stride_events_sample.csv")
    assert code == 0, err
    assert ("text columns (not features; labels for an event's split_by = \"<column>\"): "
            "foot (left, right)") in out


def test_a_missing_trial_file_is_named_with_its_key(
    gait_data_dir: Path, tmp_path: Path, run_gait: Any
) -> None:
    src = tmp_path / "gaitmap_imu_sample.csv"  # the IMU file alone, without its contacts
    shutil.copy(gait_data_dir / "gaitmap_imu_sample.csv", src)
    m = tmp_path / "m.toml"
    m.write_text(MAPPING)
    code, _, err = run_gait("ingest", src, "--mapping", m, "--out", tmp_path / "ds")
    assert code == 2
    (line,) = err.strip().splitlines()
    assert f"{tmp_path / 'gaitmap_stride_events_sample.csv'}: no such file, the [episode] " \
        f"files entry 'strides' of {src} (episode.files.strides)" in line


def test_stem_pattern_finds_each_sources_own_file(tmp_path: Path) -> None:
    m = Mapping.from_dict({
        "fps": 100, "features": {"x": {"a": {"topic": "@plates:", "field": "fz"}}},
        "episode": {"files": {"plates": "{stem}_forces.csv"}},
    })
    assert m.companion_paths(tmp_path / "trial03.c3d") == {
        "plates": tmp_path / "trial03_forces.csv"}
    assert Mapping.from_dict(m.to_dict()) == m


@pytest.mark.parametrize(("extra", "message"), [
    ('[features.y]\nb = { topic = "@plate:", field = "fz" }\n',
     'features.y.b.topic: "@plate:" names no [episode] files entry ("@<name>:<topic>"; files: '
     "plates)"),
    ('[episode]\nfiles = { plates = "{subject}.csv" }\n',
     'episode.files.plates: "{subject}.csv": the only placeholder is {stem}'),
])
def test_episode_keys_are_checked(extra: str, message: str) -> None:
    import tomllib

    base = 'fps = 100\n[features.x]\na = { topic = "@plates:", field = "fz" }\n'
    if "[episode]" not in extra:
        base += '[episode]\nfiles = { plates = "{stem}_f.csv" }\n'
    with pytest.raises(MappingError) as info:
        Mapping.from_dict(tomllib.loads(base + extra), source="m.toml")
    assert any(message in p for p in info.value.problems), info.value.problems
