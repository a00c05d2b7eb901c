"""A ``kill -9`` during an ingest / append (of a real ROS 2 MCAP bag written with rosbags): the
existing dataset stays intact, and the next write to that path removes the staging folder the
killed process left behind, and says so."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
from realfiles import std, write_ros2_mcap, write_toml

from gaitdata.lerobot import Dataset

T0 = 1_700_000_000_000_000_000
REPO = Path(__file__).resolve().parents[2]

KILLED_APPEND = """
import os, signal, sys
from gaitdata.lerobot import writer
add = writer.DatasetWriter.add_episode
def add_then_die(self, *a, **k):
    add(self, *a, **k)
    os.kill(os.getpid(), signal.SIGKILL)   # kill -9 in the middle of the write
writer.DatasetWriter.add_episode = add_then_die
from gaitdata.cli import main
main(sys.argv[1:])
"""


def _bag(tmp: Path, name: str, offset: float) -> Path:
    f64 = std.types["std_msgs/msg/Float64"]
    msgs = [(T0 + i * 10_000_000, f64(data=offset + i)) for i in range(300)]
    return write_ros2_mcap(tmp / name, {"/x": ("std_msgs/msg/Float64", msgs)})


def test_kill_9_litter_is_removed_by_the_next_write(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    m = write_toml(tmp_path / "m.toml", 'fps = 100\n[features."observation.state"]\n'
                   'x = { topic = "/x", field = "data" }\n')
    ds = tmp_path / "ds"
    assert run_gait("ingest", _bag(tmp_path, "a", 0.0), "--mapping", m, "--out", ds)[0] == 0
    before = sorted(p.relative_to(ds) for p in ds.rglob("*"))
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    for k in range(2):  # two crashes: the second write removes the first one's folder
        proc = subprocess.run(
            [sys.executable, "-c", KILLED_APPEND, "ingest", str(_bag(tmp_path, f"b{k}", 1e3)),
             "--mapping", str(m), "--out", str(ds), "--append", "--no-progress"],
            env=env, capture_output=True, timeout=120, check=False,
        )
        assert proc.returncode == -9, proc.stderr
    litter = sorted(p.name for p in tmp_path.iterdir() if ".ds.gaitdata-tmp-" in p.name)
    assert len(litter) == 1  # litter no longer piles up, one per crash
    # the existing dataset is intact
    assert sorted(p.relative_to(ds) for p in ds.rglob("*")) == before
    np.testing.assert_array_equal(
        np.asarray(Dataset.open(ds).to_numpy("observation.state")).reshape(-1), np.arange(300.0)
    )
    # the next write to that path removes them and says so
    status, out, err = run_gait("ingest", _bag(tmp_path, "c", 2e3), "--mapping", m, "--out", ds,
                                "--append", "--json")
    assert status == 0, err
    said = [w for w in json.loads(out)["warnings"] if "removed the stale temporary folder" in w]
    assert sorted(w.split("folder ")[1].split(" ")[0] for w in said) == litter
    assert all("which is gone" in w and " MB" in w for w in said)
    assert not [p for p in tmp_path.iterdir() if ".gaitdata-tmp-" in p.name]
    assert Dataset.open(ds).num_episodes == 2
