"""The dataset card (issue 30 item 4): every dataset written has a README.md with the hub's YAML
front matter (licence, LeRobot + gaitdata tags, configs -> the parquet files), its features with
units, episodes, tasks and sources with their licences as recorded in the mapping.

Known answers: the real gaitmap IMU recording (MIT, per shared/data/PROVENANCE.md) ingested with
a mapping that records its licence; the sha256 is computed here with hashlib; counts come from
what the test wrote."""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from gaitdata import ingest
from gaitdata.errors import MappingError
from gaitdata.lerobot import DatasetWriter, Feature, merge_datasets, write_dataset
from gaitdata.mapping import Mapping

FEATURES = {"observation.state": Feature("float32", (2,), names=["knee_angle_rad", "load_z_n"],
                                         extra={"unit": ["rad", "N"]})}


def _card(root: Path) -> tuple[dict[str, Any], str]:
    text = (root / "README.md").read_text(encoding="utf-8")
    assert text.startswith("---\n")
    head, body = text[4:].split("\n---\n", 1)
    return yaml.safe_load(head), body


def _rows(body: str, section: str) -> list[list[str]]:
    part = body.split(f"## {section}\n", 1)[1].split("\n## ", 1)[0]
    lines = [ln for ln in part.splitlines() if ln.startswith("|")][2:]  # header, rule
    return [[c.strip() for c in ln.strip("|").split(" | ")] for ln in lines]


def test_card_of_a_written_dataset(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    lengths, tasks = [30, 7, 12], ["walk", "stairs", "walk"]
    write_dataset(tmp_path / "ds", [({"observation.state": rng.normal(size=(n, 2))}, t)
                                    for n, t in zip(lengths, tasks, strict=True)],
                  fps=50, features=FEATURES, robot_type="knee_prosthesis")
    front, body = _card(tmp_path / "ds")
    assert front == {
        "license": "unknown",
        "task_categories": ["robotics"],
        "tags": ["LeRobot", "gaitdata", "knee_prosthesis"],
        "configs": [{"config_name": "default", "data_files": "data/*/*.parquet"}],
    }
    assert sorted((tmp_path / "ds").glob(front["configs"][0]["data_files"]))
    assert "| observation.state | float32 | [2] | knee_angle_rad (rad), load_z_n (N) |" in body
    assert "| timestamp | float32 | [1] | timestamp (s) |" in body
    assert _rows(body, "Episodes") == [["0", "walk", "30", "0.60"], ["1", "stairs", "7", "0.14"],
                                       ["2", "walk", "12", "0.24"]]
    assert _rows(body, "Tasks") == [["0", "walk", "2"], ["1", "stairs", "1"]]
    assert "**Episodes:** 3   **Frames:** 49   **fps:** 50" in body


def test_append_rewrites_the_card(tmp_path: Path) -> None:
    data = {"observation.state": np.zeros((4, 2))}
    write_dataset(tmp_path / "ds", [(data, "walk")], fps=50, features=FEATURES)
    with DatasetWriter(tmp_path / "ds", fps=50, features=None, mode="append") as w:
        w.add_episode(data, task="ramp")
    _, body = _card(tmp_path / "ds")
    assert _rows(body, "Tasks") == [["0", "walk", "1"], ["1", "ramp", "1"]]
    assert len(_rows(body, "Episodes")) == 2


MAPPING = """
fps = 100
task = "overground walking"
license = "mit"
source_license = "MIT (mad-lab-fau/gaitmap example data)"

[time]
topic = ""
rate_hz = 204.8

[features."observation.imu_left"]
acc_x = { topic = "", field = "left_sensor.acc_x", unit = "m/s^2" }
gyr_z = { topic = "", field = "left_sensor.gyr_z", unit = "deg/s" }
"""


def test_ingest_card_names_the_source_and_its_licence(tmp_path: Path, gait_data_dir: Path
                                                      ) -> None:
    src = gait_data_dir / "gaitmap_imu_sample.csv"
    (tmp_path / "m.toml").write_text(MAPPING)
    ds = ingest([src], mapping=tmp_path / "m.toml", out=tmp_path / "ds", progress=False)
    front, body = _card(tmp_path / "ds")
    assert front["license"] == "mit" and front["tags"][:2] == ["LeRobot", "gaitdata"]
    ((path, sha, lic),) = _rows(body, "Sources")
    assert Path(path).name == src.name
    assert sha == hashlib.sha256(src.read_bytes()).hexdigest()
    assert lic == "MIT (mad-lab-fau/gaitmap example data)"
    assert "acc_x (m/s^2), gyr_z (deg/s)" in body
    assert _rows(body, "Episodes")[0][:3] == ["0", "overground walking", str(ds.num_frames)]
    # the licences survive an edit (a merge keeps every source's provenance)
    merged = merge_datasets([ds.root, ds.root], tmp_path / "m")
    front2, body2 = _card(merged.root)
    assert front2["license"] == "mit" and len(_rows(body2, "Sources")) == 1
    assert "`gait edit merge`" in body2 and body2.count("- input ") == 2


def test_mapping_licence_keys_are_checked(tmp_path: Path) -> None:
    base = {"fps": 100, "features": {"a": {"x": {"topic": "/t", "field": "f"}}}}
    m = Mapping.from_dict({**base, "license": "cc-by-4.0", "source_license": "CC BY 4.0"})
    assert m.license == "cc-by-4.0" and Mapping.from_dict(m.to_dict()) == m
    with pytest.raises(MappingError, match=r"license"):
        Mapping.from_dict({**base, "license": 3})
