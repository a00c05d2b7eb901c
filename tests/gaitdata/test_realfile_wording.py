"""What the toolkit says about real-format files (ROS 2 MCAP written with rosbags, MATLAB v5 with
scipy): options the command has, CLI words in CLI messages, salvage that lost nothing, a gap
interpolated across, the clock a MAT episode was read on."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import scipy.io
from realfiles import std, write_ros2_mcap, write_toml

from gaitdata.lerobot import Dataset

T0 = 1_700_000_000_000_000_000
MAPPING = 'fps = 100\n[features."observation.state"]\nx = { topic = "/x", field = "data" }\n'


def _mcap(tmp: Path, times_ns: np.ndarray) -> Path:
    f64 = std.types["std_msgs/msg/Float64"]
    bag = write_ros2_mcap(tmp / "bag", {"/x": ("std_msgs/msg/Float64", [
        (int(t), f64(data=float(i))) for i, t in enumerate(times_ns)])})
    return next(bag.glob("*.mcap"))


def test_truncated_mcap_messages(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    f = _mcap(tmp_path, T0 + np.arange(3000) * 10_000_000)
    data = f.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.999)])  # the summary section cut off
    status, _, err = run_gait("inspect", cut)
    assert status == 2
    assert "`gait ingest --salvage`" in err and "re-run with --salvage" not in err
    m = write_toml(tmp_path / "m.toml", MAPPING)
    status, out, err = run_gait("ingest", cut, "--mapping", m, "--out", tmp_path / "ds",
                                "--salvage", "--json")
    assert status == 0, err
    warn = [w for w in json.loads(out)["warnings"] if "salvaged" in w]
    assert warn == [f"{cut}: salvaged 3000 messages from 1 complete chunks; no message was "
                    "lost (only the summary section was cut off)"]
    # the CLI speaks of its own options, not of the Python API's arguments
    status, _, err = run_gait("ingest", cut, "--mapping", m, "--out", tmp_path / "ds",
                              "--salvage")
    assert status == 2 and "pass --append" in err and "append=True" not in err


def test_interpolated_gap_is_in_the_summary(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    t = T0 + np.arange(1000) * 10_000_000
    t[500:] += 400_000_000  # 0.41 s without a sample in the middle of the log
    f = _mcap(tmp_path, t)
    m = write_toml(tmp_path / "m.toml", MAPPING)
    status, out, err = run_gait("ingest", f, "--mapping", m, "--out", tmp_path / "ds")
    assert status == 0, err
    line = next(x for x in out.splitlines() if "interpolated across" in x)
    assert "1 gap(s)" in line and "the longest 0.410 s at t = 4.990 s" in line
    assert "episode_gap_s" in line


def test_mat_episode_clock_is_the_file_time_base(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    mat = tmp_path / "log.mat"
    scipy.io.savemat(mat, {"Log": {"t": np.arange(300.0).reshape(-1, 1) / 100,
                                   "x": np.ones((300, 1))}})
    m = write_toml(tmp_path / "m.toml", 'fps = 100\n[time]\ntopic = "Log"\nfield = "t"\n'
                   '[features."observation.state"]\nx = { topic = "Log", field = "x" }\n')
    assert run_gait("ingest", mat, "--mapping", m, "--out", tmp_path / "ds")[0] == 0
    assert Dataset.open(tmp_path / "ds").episode_metadata(0)["clock"] == "file"
