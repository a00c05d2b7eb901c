"""Shapes the mapping can now express, on real-format files: trajectory messages
(``trajectory_msgs/JointTrajectory``, moveit ``RobotTrajectory``) in ROS 1 and ROS 2 MCAP bags
written with rosbags, expanded into samples by ``time_from_start``; ``key`` over the parallel
``joint_names`` list; event times stored as a vector in a MATLAB file (scipy)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import scipy.io
from realfiles import std, std1, write_ros1, write_ros2_mcap, write_toml
from rosbags.typesys import get_types_from_msg

from gaitdata.lerobot import Dataset

T0 = 1_700_000_000_000_000_000
W = 2 * np.pi * 0.9
ROBOT_TRAJECTORY = """trajectory_msgs/JointTrajectory joint_trajectory
trajectory_msgs/MultiDOFJointTrajectory multi_dof_joint_trajectory"""
for _ts in (std, std1):
    _ts.register(get_types_from_msg(ROBOT_TRAJECTORY, "moveit_msgs/msg/RobotTrajectory"))


def knee(t: np.ndarray) -> np.ndarray:
    return np.asarray(0.6 * np.sin(W * t))


def ankle(t: np.ndarray) -> np.ndarray:
    return np.asarray(0.2 * np.cos(W * t))


def _trajectory(ts: Any, ros1: bool, k: int) -> Any:
    T = ts.types
    t_k = k * 0.5  # a 50-point plan every 0.5 s: a continuous 100 Hz signal
    names = ["knee", "ankle"] if k % 2 == 0 else ["ankle", "knee"]  # order changes: key finds it
    points = []
    for j in range(50):
        t = t_k + j * 0.01
        vals = {"knee": float(knee(np.array(t))), "ankle": float(ankle(np.array(t)))}
        points.append(T["trajectory_msgs/msg/JointTrajectoryPoint"](
            positions=np.array([vals[n] for n in names]), velocities=np.zeros(2),
            accelerations=np.zeros(0), effort=np.zeros(0),
            time_from_start=T["builtin_interfaces/msg/Duration"](sec=0, nanosec=j * 10_000_000),
        ))
    ns = T0 + k * 500_000_000
    stamp = T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)
    hdr = (T["std_msgs/msg/Header"](seq=k, stamp=stamp, frame_id="") if ros1
           else T["std_msgs/msg/Header"](stamp=stamp, frame_id=""))
    return T["trajectory_msgs/msg/JointTrajectory"](header=hdr, joint_names=names, points=points)


def _bag(tmp: Path, fmt: str, moveit: bool) -> Path:
    ros1 = fmt == "ros1"
    ts = std1 if ros1 else std
    T = ts.types
    msgs = []
    for k in range(12):
        jt = _trajectory(ts, ros1, k)
        if moveit:
            multi = T["trajectory_msgs/msg/MultiDOFJointTrajectory"](
                header=jt.header, joint_names=[], points=[])
            jt = T["moveit_msgs/msg/RobotTrajectory"](joint_trajectory=jt,
                                                      multi_dof_joint_trajectory=multi)
        msgs.append((T0 + k * 500_000_000 + 3_000_000, jt))  # logged 3 ms after the stamp
    mtype = "moveit_msgs/msg/RobotTrajectory" if moveit else "trajectory_msgs/msg/JointTrajectory"
    topics = {"/plan": (mtype, msgs)}
    if ros1:
        return write_ros1(tmp / f"plan-{moveit}.bag", topics)
    return write_ros2_mcap(tmp / f"plan-{moveit}", topics)


@pytest.mark.parametrize(("fmt", "moveit"), [("ros1", False), ("mcap", False), ("mcap", True),
                                             ("ros1", True)])
def test_trajectories_expand_by_time_from_start(tmp_path: Path, run_gait, fmt: str,
                                                moveit: bool) -> None:  # type: ignore[no-untyped-def]
    bag = _bag(tmp_path, fmt, moveit)
    pre = "joint_trajectory." if moveit else ""
    m = write_toml(tmp_path / "m.toml", f"""
fps = 100
[features."observation.state"]
knee = {{ topic = "/plan", field = "{pre}points[*].positions", key = "knee", unit = "rad" }}
ankle = {{ topic = "/plan", field = "{pre}points[*].positions", key = "ankle", unit = "rad" }}
""")
    status, _out, err = run_gait("ingest", bag, "--mapping", m, "--out", tmp_path / "ds")
    assert status == 0, err
    ds = Dataset.open(tmp_path / "ds")
    x = np.asarray(ds.to_numpy("observation.state"), dtype=np.float64)
    start_s = (ds.episode_metadata(0)["start_ns"] - T0) / 1e9
    assert start_s == pytest.approx(0.0, abs=1e-9)  # header stamp + time_from_start, not log time
    t = np.arange(x.shape[0]) / 100.0
    assert x.shape[0] == 600  # 12 plans of 50 points at 100 Hz
    np.testing.assert_allclose(x[:, 0], knee(t), atol=1e-6)
    np.testing.assert_allclose(x[:, 1], ankle(t), atol=1e-6)


def test_key_over_joint_names_and_bad_expansions(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    bag = _bag(tmp_path, "mcap", False)
    m = write_toml(tmp_path / "m.toml", """
fps = 2
clock = "log"
[features."observation.state"]
first_ankle = { topic = "/plan", field = "points[0].positions", key = "ankle", unit = "rad" }
""")
    status, _, err = run_gait("ingest", bag, "--mapping", m, "--out", tmp_path / "ds")
    assert status == 0, err
    x = np.asarray(Dataset.open(tmp_path / "ds").to_numpy("observation.state")).reshape(-1)
    np.testing.assert_allclose(x, ankle(np.arange(x.size) * 0.5), atol=1e-6)
    m = write_toml(tmp_path / "bad.toml", """
fps = 100
[features."observation.state"]
a = { topic = "/plan", field = "joint_names[*].x" }
b = { topic = "/plan", field = "points[*].positions", key = "hip" }
""")
    status, _, err = run_gait("ingest", bag, "--mapping", m, "--out", tmp_path / "bad")
    assert status == 2 and not (tmp_path / "bad").exists()
    assert "joint_names is not an array of messages" in err
    assert "key 'hip' is not in the message's joint_names list ['knee', 'ankle']" in err


def test_mat_event_times_vector(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    t = np.arange(1000) / 200.0
    hs = np.array([0.41, 1.52, 2.63, 3.70, np.nan])  # MATLAB pads with NaN
    mat = tmp_path / "log.mat"
    scipy.io.savemat(mat, {"Log": {"t": t.reshape(-1, 1), "x": np.sin(t).reshape(-1, 1),
                                   "HS_times": hs.reshape(1, -1)}})
    m = write_toml(tmp_path / "m.toml", """
fps = 100
[time]
topic = "Log"
field = "t"
[features."observation.state"]
x = { topic = "Log", field = "x" }
[events]
heel_strike = { topic = "Log", field = "HS_times", kind = "time" }
""")
    status, out, err = run_gait("ingest", mat, "--mapping", m, "--out", tmp_path / "ds")
    assert status == 0, err
    ds = Dataset.open(tmp_path / "ds")
    np.testing.assert_allclose(ds.episode_metadata(0)["events"]["heel_strike"],
                               [0.41, 1.52, 2.63, 3.70])
    flags = np.asarray(ds.to_numpy("events.heel_strike")).reshape(-1)
    assert list(np.flatnonzero(flags)) == [41, 152, 263, 370]
    status, out, _ = run_gait("cycles", tmp_path / "ds", "--events", "heel_strike", "--json")
    assert status == 0 and json.loads(out)["n_cycles"] == 3


@pytest.mark.parametrize(("fmt", "moveit"), [("ros1", False), ("mcap", True)])
def test_inspect_ranges_cover_every_point_and_list_the_joint_names(  # type: ignore[no-untyped-def]
    tmp_path: Path, run_gait, fmt: str, moveit: bool
) -> None:
    """50 points x 2 joints x 12 plans: min/max of positions over every point of every sampled
    plan, against the values written (the knee sine's extremes come late in a plan, well past
    the first elements); the joint names a key picks from are listed with their arrays."""
    bag = _bag(tmp_path, fmt, moveit)
    status, out, err = run_gait("inspect", bag, "--json")
    assert status == 0, err
    (s,) = json.loads(out)["streams"]
    pre = "joint_trajectory." if moveit else ""
    t = (np.arange(12)[:, None] * 0.5 + np.arange(50)[None, :] * 0.01).ravel()
    written = np.concatenate([knee(t), ankle(t)])
    lo, hi = s["ranges"][f"{pre}points[i].positions[i]"]
    assert lo == pytest.approx(written.min(), abs=1e-9)
    assert hi == pytest.approx(written.max(), abs=1e-9)
    assert "min/max over the first 12 messages; every element of each array" in s["notes"]
    (keys,) = [n for n in s["notes"] if n.startswith(f"{pre}joint_names keys ")]
    assert keys == (f"{pre}joint_names keys ['knee', 'ankle'] select elements of "
                    f"{pre}points[*].positions, {pre}points[*].velocities: e.g. field = "
                    f'"{pre}points[*].positions", key = "knee"')
