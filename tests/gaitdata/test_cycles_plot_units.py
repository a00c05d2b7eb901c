"""`gait cycles --plot` labels the plotted feature with the unit the dataset records."""

from __future__ import annotations

from pathlib import Path

import gaitdata
from gaitdata.commands.cycles import _unit_of
from gaitdata.lerobot import write_example_dataset


def test_unit_of_dimension_and_whole_feature(tmp_path: Path) -> None:
    write_example_dataset(tmp_path / "ex")
    ds = gaitdata.Dataset.open(tmp_path / "ex")
    assert _unit_of(ds, "observation.state.knee_angle_rad") == "rad"
    assert _unit_of(ds, "observation.state.load_z_n") == "N"
    assert _unit_of(ds, "observation.state") is None  # mixed units: no single label
    assert _unit_of(ds, "observation.in_stance") == "1"
    assert _unit_of(ds, "timestamp") is None
