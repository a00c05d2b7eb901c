"""Logged events on real-format files: a prosthesis controller (ROS 2 MCAP bag written with
rosbags) that flags heel strike on only some strides; the Vicon C3D trial whose events are
side-specific (``heel_strike_left`` / ``_right``, as the C3D recipe writes them)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
from realfiles import std, write_ros2_mcap, write_toml

from replay.systems.knee_fsm.synthetic import synthetic_knee_session

T0 = 1_700_000_000_000_000_000
REPO = Path(__file__).resolve().parents[2]


def _bag(tmp: Path) -> tuple[Path, object]:
    s = synthetic_knee_session(12, seed=5)
    n = s.knee_rad.size
    t = T0 + np.arange(n, dtype=np.int64) * 10_000_000
    flag = np.zeros(n, dtype=bool)
    for k, f in enumerate(s.hs_frames):
        if k % 3 == 0:  # the controller flagged only every third heel strike
            flag[f] = True
    f64, b = std.types["std_msgs/msg/Float64"], std.types["std_msgs/msg/Bool"]

    def series(values: np.ndarray, make) -> list:  # type: ignore[no-untyped-def, type-arg]
        return [(int(a), make(v)) for a, v in zip(t, values, strict=True)]

    bag = write_ros2_mcap(tmp / "log", {
        "/knee": ("std_msgs/msg/Float64", series(s.knee_rad, lambda v: f64(data=float(v)))),
        "/load": ("std_msgs/msg/Float64", series(s.load_n, lambda v: f64(data=float(v)))),
        "/hs": ("std_msgs/msg/Bool", series(flag, lambda v: b(data=bool(v)))),
    })
    return bag, s


def _mapping(tmp: Path, *, load: bool) -> Path:
    extra = 'load_z = { topic = "/load", field = "data", unit = "N" }\n' if load else ""
    return write_toml(tmp / "m.toml", f"""
fps = 100
[features."observation.state"]
knee_angle = {{ topic = "/knee", field = "data", unit = "rad" }}
{extra}[events]
heel_strike = {{ topic = "/hs", field = "data", kind = "flag" }}
""")


def test_sparse_logged_events_give_way_to_the_contact_signal(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    bag, s = _bag(tmp_path)
    assert run_gait("ingest", bag, "--mapping", _mapping(tmp_path, load=True),
                    "--out", tmp_path / "ds")[0] == 0
    status, out, err = run_gait("cycles", tmp_path / "ds", "--json")
    assert status == 0, err
    doc = json.loads(out)
    assert set(doc) >= {"dataset", "fps", "event_source", "n_cycles", "episodes", "plot"}
    assert doc["event_source"] == "contact"
    assert doc["n_cycles"] == len(s.hs_frames) - 1  # every stride, not a few 3-stride "cycles"
    durations = [c["duration_s"] for c in doc["episodes"][0]["cycles"]]
    assert max(durations) < 1.25
    assert "logged 'heel_strike' events look sparse" in err and "contact signal" in err
    # asked for by name, they are refused with the reason (not used as they are)
    status, out, err = run_gait("cycles", tmp_path / "ds", "--events", "heel_strike")
    assert status == 2 and out == ""
    assert "look sparse" in err and "--contact observation.state.load_z" in err


def test_sparse_logged_events_without_contact_are_refused(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    bag, _ = _bag(tmp_path)
    assert run_gait("ingest", bag, "--mapping", _mapping(tmp_path, load=False),
                    "--out", tmp_path / "ds")[0] == 0
    status, out, err = run_gait("cycles", tmp_path / "ds", "--json")
    assert status == 2 and out == ""
    line, = err.strip().splitlines()
    assert "the median cycle lasts" in line and "map a contact signal" in line


def test_side_specific_c3d_events_found_by_plain_cycles(  # type: ignore[no-untyped-def]
    tmp_path: Path, run_gait, gait_data_dir: Path
) -> None:
    c3d = shutil.copy(gait_data_dir / "gaitalytics_treadmill_events.c3d", tmp_path / "t.c3d")
    recipe = REPO / "datasets" / "gaitalytics-treadmill-c3d" / "mapping.toml"
    assert run_gait("ingest", c3d, "--mapping", recipe, "--out", tmp_path / "ds")[0] == 0
    status, out, err = run_gait("cycles", tmp_path / "ds", "--json")
    assert status == 0, err
    doc = json.loads(out)
    assert doc["event_source"] == "logged"
    # 11 left and 11 right foot strikes: 10 cycles between them on each side
    assert doc["n_cycles"] == 20
    assert sorted(c["side"] for c in doc["episodes"][0]["cycles"]) == ["left"] * 10 + ["right"] * 10
    assert all(np.isfinite(c["toe_off_s"]) for c in doc["episodes"][0]["cycles"])


def test_sparse_events_reason_known_answers() -> None:
    from gaitdata.gait.dataset import sparse_events_reason

    every = np.arange(12) * 1.05
    assert sparse_events_reason(every, every + 0.01) is None
    some = every[[0, 1, 4, 5, 6, 10, 11]]  # cycles of 1, 3 and 4 strides
    assert "spread from 1.05 to 4.2 s (4.0×" in str(sparse_events_reason(some, None))
    assert "7 logged heel strikes but 12 strides" in str(sparse_events_reason(some, every))
    # an irregular contact signal is no evidence against the logged events
    noisy = np.sort(np.r_[every, every[:6] + 0.2])
    assert sparse_events_reason(every, noisy) is None
