"""``/tf`` in real ROS 1 and ROS 2 MCAP bags (written with rosbags): several transforms in separate
messages. ``transforms[child_frame_id=X]`` selects one frame (messages without it contribute no
sample, frames with names of equal length are not confused); a positional ``transforms[0]``
that sees its element change is warned about."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from realfiles import std, std1, write_ros1, write_ros2_mcap, write_toml

from gaitdata.lerobot import Dataset
from gaitdata.sources.ros import _decode as ros_decode

T0 = 1_700_000_000_000_000_000


def _tf(ts: Any, ros1: bool, t_ns: int, frames: list[tuple[str, str, float]]) -> Any:
    T = ts.types
    stamp = T["builtin_interfaces/msg/Time"](sec=t_ns // 10**9, nanosec=t_ns % 10**9)
    out = []
    for parent, child, x in frames:
        hdr = (T["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id=parent) if ros1
               else T["std_msgs/msg/Header"](stamp=stamp, frame_id=parent))
        tr = T["geometry_msgs/msg/Transform"](
            translation=T["geometry_msgs/msg/Vector3"](x=x, y=0.0, z=0.0),
            rotation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
        )
        out.append(T["geometry_msgs/msg/TransformStamped"](header=hdr, child_frame_id=child,
                                                           transform=tr))
    return T["tf2_msgs/msg/TFMessage"](transforms=out)


def _bag(tmp: Path, fmt: str) -> Path:
    ros1 = fmt == "ros1"
    ts = std1 if ros1 else std
    msgs = []
    for k in range(250):  # 5 s at 50 Hz: odom -> base_link, x = 1 + t
        t = T0 + k * 20_000_000
        msgs.append((t, _tf(ts, ros1, t, [("odom", "base_link", 1.0 + k * 0.02)])))
        if k % 5 == 0:  # map -> odom at 10 Hz
            msgs.append((t + 1_000_000, _tf(ts, ros1, t, [("map", "odom", -5.0)])))
        if k % 2 == 0:  # two wheels at 25 Hz each, names of equal length, separate messages
            msgs.append((t + 2_000_000, _tf(ts, ros1, t, [("base_link", "wheel_lf", 0.2)])))
            msgs.append((t + 3_000_000, _tf(ts, ros1, t, [("base_link", "wheel_rf", -0.2)])))
    topics = {"/tf": ("tf2_msgs/msg/TFMessage", msgs)}
    if ros1:
        return write_ros1(tmp / "tf.bag", topics)
    return write_ros2_mcap(tmp / "tf_bag", topics)


SELECT = """
fps = 50
clock = "log"
[features."observation.state".base_x]
topic = "/tf"
field = "transforms[child_frame_id=base_link].transform.translation.x"
unit = "m"
[features."observation.state".wheel_rf_x]
topic = "/tf"
field = "transforms[child_frame_id=wheel_rf].transform.translation.x"
unit = "m"
"""


@pytest.mark.parametrize("fmt", ["ros1", "mcap"])
def test_tf_element_selected_by_child_frame(tmp_path: Path, run_gait, fmt: str) -> None:  # type: ignore[no-untyped-def]
    bag = _bag(tmp_path, fmt)
    m = write_toml(tmp_path / "m.toml", SELECT)
    status, out, err = run_gait("ingest", bag, "--mapping", m, "--out", tmp_path / "ds", "--json")
    assert status == 0, err
    ds = Dataset.open(tmp_path / "ds")
    x = np.asarray(ds.to_numpy("observation.state"))
    t = np.arange(x.shape[0]) / 50.0
    # base_link follows 1 + t exactly (to float32); the wheel is always its own -0.2, never 0.2
    start = float(x[0, 0]) - 1.0
    np.testing.assert_allclose(x[:, 0], 1.0 + start + t, atol=1e-5)
    np.testing.assert_array_equal(x[:, 1], np.float32(-0.2))
    assert not any("not always the same element" in w for w in json.loads(out)["warnings"])


def _vector_only(monkeypatch: pytest.MonkeyPatch) -> None:
    """Make any message that leaves the vector decoder (for the same-layout groups or rosbags)
    fail the test: the identity watch must happen inside the vector decoder."""
    def refuse(*args: Any, **kwargs: Any) -> None:
        raise AssertionError("a message left the vector decoder")

    monkeypatch.setattr(ros_decode, "fallback", refuse)


@pytest.mark.parametrize("vector_only", [False, True])
@pytest.mark.parametrize("fmt", ["ros1", "mcap"])
def test_positional_index_changing_element_is_warned(  # type: ignore[no-untyped-def]
    tmp_path: Path, run_gait, fmt: str, vector_only: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    bag = _bag(tmp_path, fmt)
    if vector_only:
        _vector_only(monkeypatch)
    m = write_toml(tmp_path / "m.toml", """
fps = 50
[features."observation.state"]
x = { topic = "/tf", field = "transforms[0].transform.translation.x", unit = "m" }
""")
    status, out, err = run_gait("ingest", bag, "--mapping", m, "--out", tmp_path / "ds", "--json")
    assert status == 0, err
    hits = [w for w in json.loads(out)["warnings"] if "not always the same element" in w]
    assert len(hits) == 1, json.loads(out)["warnings"]
    assert "child_frame_id takes 4 values (base_link, odom, wheel_lf, wheel_rf)" in hits[0]
    assert 'field = "transforms[child_frame_id=base_link].transform.translation.x"' in hits[0]


def test_bad_selectors_are_named(tmp_path: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    bag = _bag(tmp_path, "mcap")
    m = write_toml(tmp_path / "m.toml", """
fps = 50
[features."observation.state"]
a = { topic = "/tf", field = "transforms[frame=base_link].transform.translation.x" }
b = { topic = "/tf", field = "transforms[child_frame_id=].transform.translation.x" }
""")
    status, _, err = run_gait("ingest", bag, "--mapping", m, "--out", tmp_path / "ds")
    assert status == 2 and not (tmp_path / "ds").exists()
    lines = err.strip().splitlines()
    assert len(lines) == 2
    assert "'frame' is not a string field of geometry_msgs/msg/TransformStamped" in lines[0]
    assert "child_frame_id" in lines[0]  # the string fields it does have
    assert "needs an array before it and a value" in lines[1]


@pytest.mark.parametrize("vector_only", [False, True])
@pytest.mark.parametrize("fmt", ["ros1", "mcap"])
def test_joint_order_change_under_a_positional_index(  # type: ignore[no-untyped-def]
    tmp_path: Path, run_gait, fmt: str, vector_only: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    """/joint_states from two publishers (an arm and a gripper driver, say) list their joints in
    different orders: position[0] mixes them and is warned about; key picks by name."""
    ros1 = fmt == "ros1"
    ts = std1 if ros1 else std
    T = ts.types
    msgs = []
    for k in range(200):
        t = T0 + k * 10_000_000
        names = ["knee", "hip"] if k % 2 == 0 else ["hip", "knee"]
        vals = {"knee": 0.5 + k * 0.001, "hip": -0.25}
        stamp = T["builtin_interfaces/msg/Time"](sec=t // 10**9, nanosec=t % 10**9)
        hdr = (T["std_msgs/msg/Header"](seq=k, stamp=stamp, frame_id="") if ros1
               else T["std_msgs/msg/Header"](stamp=stamp, frame_id=""))
        msgs.append((t, T["sensor_msgs/msg/JointState"](
            header=hdr, name=names, position=np.array([vals[n] for n in names]),
            velocity=np.zeros(2), effort=np.zeros(2))))
    topics = {"/joint_states": ("sensor_msgs/msg/JointState", msgs)}
    bag = (write_ros1(tmp_path / "j.bag", topics) if ros1
           else write_ros2_mcap(tmp_path / "j", topics))
    if vector_only:
        _vector_only(monkeypatch)
    m = write_toml(tmp_path / "m.toml", """
fps = 100
[features."observation.state"]
first = { topic = "/joint_states", field = "position[0]", unit = "rad" }
knee = { topic = "/joint_states", field = "position", key = "knee", unit = "rad" }
""")
    status, out, err = run_gait("ingest", bag, "--mapping", m, "--out", tmp_path / "ds", "--json")
    assert status == 0, err
    hits = [w for w in json.loads(out)["warnings"] if "not always the same" in w]
    assert len(hits) == 1 and "position[0]" in hits[0] and "name names it hip, knee" in hits[0]
    assert 'field = "position", key = "hip"' in hits[0]
    x = np.asarray(Dataset.open(tmp_path / "ds").to_numpy("observation.state"))
    np.testing.assert_allclose(x[:, 1], 0.5 + np.arange(x.shape[0]) * 0.001, atol=1e-6)


@pytest.mark.parametrize("fmt", ["ros1", "mcap"])
def test_a_selector_matching_no_element_lists_the_elements(  # type: ignore[no-untyped-def]
    tmp_path: Path, run_gait, fmt: str
) -> None:
    bag = _bag(tmp_path, fmt)
    m = write_toml(tmp_path / "m.toml", SELECT.replace("child_frame_id=wheel_rf",
                                                       "child_frame_id=base_footprint"))
    status, _, err = run_gait("ingest", bag, "--mapping", m, "--out", tmp_path / "ds")
    assert status == 2
    (line,) = err.strip().splitlines()
    assert "no element with child_frame_id = 'base_footprint' in any of the 550 messages of " \
        "topic /tf; the elements there: 'base_link', 'odom', 'wheel_lf', 'wheel_rf'; select one" \
        in line  # 250 base_link + 50 odom + 2 x 125 wheel messages = 550: every child frame written
    assert "an index past the end" not in line
    assert not (tmp_path / "ds").exists()


@pytest.mark.parametrize("fmt", ["ros1", "mcap"])
def test_header_clock_on_tf_says_the_log_time_is_used(  # type: ignore[no-untyped-def]
    tmp_path: Path, run_gait, fmt: str
) -> None:
    bag = _bag(tmp_path, fmt)
    m = write_toml(tmp_path / "m.toml", SELECT.replace('clock = "log"', 'clock = "header"'))
    status, out, err = run_gait("ingest", bag, "--mapping", m, "--out", tmp_path / "ds", "--json")
    assert status == 0, err
    warnings = json.loads(out)["warnings"]
    (line,) = [w for w in warnings if "top-level header stamp" in w]
    assert '/tf: clock = "header", but its messages have no top-level header stamp (stamps ' \
        "inside an array, such as transforms[].header.stamp, are per element" in line
    assert 'set clock = "log"' in line
    # with clock = "log" (the mapping says what it uses) there is nothing to say
    m = write_toml(tmp_path / "m2.toml", SELECT)
    status, out, err = run_gait("ingest", bag, "--mapping", m, "--out", tmp_path / "ds2", "--json")
    assert status == 0, err
    assert not [w for w in json.loads(out)["warnings"] if "top-level header stamp" in w]
