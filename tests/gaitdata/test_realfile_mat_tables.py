"""MATLAB ``table`` / ``timetable`` objects (MCOS), as modern MATLAB saves them, in v7 and v7.3
files. MATLAB is not available here and no reader package ships such a test file, so the files
are written with mat-io's own writer (``matio.save_to_mat``: the MCOS subsystem, as MATLAB
writes it); scipy alone reads them as a struct ``None`` with a uint32 ``arr`` (garbage values).
A table is a topic, its columns are fields; ``[time] field`` names the time column."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from realfiles import write_toml

from gaitdata.lerobot import Dataset

RATE = 250.0
N = 750


def _mat(tmp: Path, version: str) -> Path:
    with warnings.catch_warnings():  # mat-io sets a deprecated pandas option on import
        warnings.simplefilter("ignore")
        from matio import save_to_mat

    t = np.arange(N) / RATE
    table = pd.DataFrame({
        "time": t,
        "knee_rad": 0.6 * np.sin(2 * np.pi * 0.9 * t),
        "fsm": (np.arange(N) // 50 % 4).astype(np.int32),
        "phase": pd.Categorical(np.where(np.arange(N) % 100 < 60, "stance", "swing")),
    })
    timetable = pd.DataFrame({"load_n": 700.0 * np.cos(t)},
                             index=pd.Index(pd.to_timedelta(np.arange(N) * 4, unit="ms"),
                                            name="Time"))
    path = tmp / f"session_{version}.mat"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        save_to_mat(path, {"T": table, "TT": timetable}, version=version)
    return path


@pytest.mark.parametrize("version", ["v7", "v7.3"])
def test_table_columns_are_fields(tmp_path: Path, run_gait, version: str) -> None:  # type: ignore[no-untyped-def]
    mat = _mat(tmp_path, version)
    status, out, err = run_gait("inspect", mat, "--json")
    assert status == 0, err
    streams = {s["name"]: s for s in json.loads(out)["streams"]}
    assert "None" not in streams  # no opaque struct, no 'arr' of uint32
    assert streams["T"]["type"].startswith("MATLAB table")
    assert streams["TT"]["type"].startswith("MATLAB timetable")
    assert {"time", "knee_rad", "fsm"} <= set(streams["T"]["fields"])
    assert streams["TT"]["fields"] == ["Time", "load_n"]
    m = write_toml(tmp_path / "m.toml", """
fps = 100
[time]
topic = "T"
field = "time"
[time.per_topic]
TT = "Time"
[features."observation.state"]
knee_angle = { topic = "T", field = "knee_rad", unit = "rad" }
load = { topic = "TT", field = "load_n", unit = "N" }
[features."observation.fsm"]
state = { topic = "T", field = "fsm", dtype = "int64" }
""")
    status, out, err = run_gait("ingest", mat, "--mapping", m, "--out", tmp_path / "ds")
    assert status == 0, err
    ds = Dataset.open(tmp_path / "ds")
    x = np.asarray(ds.to_numpy("observation.state"), dtype=np.float64)
    t = np.arange(x.shape[0]) / 100.0
    np.testing.assert_allclose(x[:, 0], 0.6 * np.sin(2 * np.pi * 0.9 * t), atol=2e-3)
    np.testing.assert_allclose(x[:, 1], 700.0 * np.cos(t), rtol=1e-4, atol=0.05)
    fsm = np.asarray(ds.to_numpy("observation.fsm")).reshape(-1)
    np.testing.assert_array_equal(fsm, (np.arange(fsm.size) * 250 // 100 // 50) % 4)
    assert x.shape[0] == 300  # 3 s at 100 fps: the time column is seconds, not 3.7e9


def test_unmappable_column_says_what_it_is(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    mat = _mat(tmp_path, "v7")
    m = write_toml(tmp_path / "m.toml", """
fps = 100
[time]
topic = "T"
field = "time"
[features."observation.state"]
phase = { topic = "T", field = "phase" }
""")
    status, _, err = run_gait("ingest", mat, "--mapping", m, "--out", tmp_path / "ds")
    assert status == 2 and not (tmp_path / "ds").exists()
    line, = err.strip().splitlines()
    assert "T.phase" in line and "categorical" in line and "not a time series" in line
