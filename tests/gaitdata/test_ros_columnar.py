"""The columnar byte-layout decoder against rosbags' own deserialisers, value by value."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from gaitdata.sources.ros._layout import LayoutError, column, conforming_mask, parse_path, walk

ROS2 = get_typestore(Stores.ROS2_HUMBLE)
ROS1 = get_typestore(Stores.ROS1_NOETIC)


def _get(msg: Any, path: str) -> Any:
    obj = msg
    for part in path.split("."):
        m = re.match(r"(\w+)((?:\[\d+\])*)", part)
        assert m is not None
        obj = getattr(obj, m.group(1))
        for i in re.findall(r"\[(\d+)\]", m.group(2)):
            obj = obj[int(i)]
    return obj


def _same(a: Any, b: Any) -> bool:
    if isinstance(b, float) and np.isnan(b):
        return bool(np.isnan(a))
    return bool(a == b)


def _check_against_rosbags(ts: Any, msgtype: str, raw: bytes, *, cdr: bool) -> int:
    lay = walk(ts, msgtype, raw, cdr=cdr)
    msg = ts.deserialize_cdr(raw, msgtype) if cdr else ts.deserialize_ros1(raw, msgtype)
    for path, (off, dtype) in lay.leaves.items():
        got = np.frombuffer(raw, dtype=dtype, count=1, offset=off)[0]
        assert _same(got, _get(msg, path)), (msgtype, path)
    for path, (_s, _e, values) in lay.strings.items():
        ref = _get(msg, path)
        assert (list(ref) if isinstance(ref, list) else [ref]) == values
    return len(lay.leaves)


@pytest.mark.parametrize(
    "name",
    [
        "rosbag2__mcap_cdr_test",
        "rosbag2__sqlite3_cdr_test",
        "rosbagjs__example.bag",
        "segbot_arm__grab_2015.bag",
    ],
)
def test_walk_matches_rosbags_on_real_files(bags_dir: Path, name: str) -> None:
    """Every primitive and array type of test_msgs (CDR) and the turtlesim/segbot types (ROS 1)."""
    path = bags_dir / name
    with AnyReader([path]) as reader:
        leaves = 0
        for conn, _t, raw in reader.messages():
            leaves += _check_against_rosbags(reader.typestore, conn.msgtype, raw, cdr=reader.is2)
    expected = {
        "rosbag2__mcap_cdr_test": 679,
        "rosbag2__sqlite3_cdr_test": 679,
        "rosbagjs__example.bag": 51855,
        "segbot_arm__grab_2015.bag": 37,
    }
    assert leaves == expected[name]


def _joint_state(
    ts: Any, names: list[str], vals: list[float], frame: str, sec: int, ros1: bool
) -> Any:
    T = ts.types
    extra = {"seq": 7} if ros1 else {}
    header = T["std_msgs/msg/Header"](
        stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=5), frame_id=frame, **extra
    )
    arr = np.asarray(vals, dtype=np.float64)
    return T["sensor_msgs/msg/JointState"](
        header=header, name=names, position=arr, velocity=-arr, effort=arr[:1]
    )


joint_names = st.lists(st.text("abcxyz_", min_size=0, max_size=9), min_size=0, max_size=6)


@settings(max_examples=60, deadline=None)
@given(
    names=joint_names,
    frame=st.text("abcdefgh/", max_size=11),
    data=st.data(),
    ros1=st.booleans(),
)
def test_walk_matches_rosbags_on_random_joint_states(
    names: list[str], frame: str, data: st.DataObject, ros1: bool
) -> None:
    vals = data.draw(
        st.lists(
            st.floats(allow_nan=True, allow_infinity=True),
            min_size=max(1, len(names)),
            max_size=max(1, len(names)),
        )
    )
    ts = ROS1 if ros1 else ROS2
    msg = _joint_state(ts, names, vals, frame, 12, ros1)
    raw = bytes(
        ts.serialize_ros1(msg, msg.__msgtype__) if ros1 else ts.serialize_cdr(msg, msg.__msgtype__)
    )
    _check_against_rosbags(ts, msg.__msgtype__, raw, cdr=not ros1)


@settings(max_examples=60, deadline=None)
@given(
    dims=st.lists(
        st.tuples(st.text("ab", max_size=5), st.integers(0, 2**32 - 1), st.integers(0, 2**32 - 1)),
        max_size=3,
    ),
    values=st.lists(st.floats(allow_nan=False), max_size=5),
    ros1=st.booleans(),
)
def test_walk_handles_empty_and_nested_sequences(
    dims: list[tuple[str, int, int]], values: list[float], ros1: bool
) -> None:
    """Float64MultiArray: a sequence of structs, a uint32, then a float64 sequence (CDR's
    alignment quirk when a sequence is empty)."""
    ts = ROS1 if ros1 else ROS2
    T = ts.types
    layout = T["std_msgs/msg/MultiArrayLayout"](
        dim=[T["std_msgs/msg/MultiArrayDimension"](label=a, size=b, stride=c) for a, b, c in dims],
        data_offset=3,
    )
    msg = T["std_msgs/msg/Float64MultiArray"](
        layout=layout, data=np.asarray(values, dtype=np.float64)
    )
    raw = bytes(
        ts.serialize_ros1(msg, msg.__msgtype__) if ros1 else ts.serialize_cdr(msg, msg.__msgtype__)
    )
    n = _check_against_rosbags(ts, msg.__msgtype__, raw, cdr=not ros1)
    assert n == 1 + 2 * len(dims) + len(values)


def test_walk_rejects_a_wrong_definition() -> None:
    msg = ROS2.types["std_msgs/msg/Float64"](data=1.5)
    raw = bytes(ROS2.serialize_cdr(msg, "std_msgs/msg/Float64"))
    with pytest.raises(LayoutError, match="size mismatch"):
        walk(ROS2, "std_msgs/msg/Bool", raw, cdr=True)
    with pytest.raises(LayoutError, match=r"past the message end|shorter"):
        walk(ROS2, "geometry_msgs/msg/Vector3", raw, cdr=True)
    with pytest.raises(LayoutError, match="encapsulation"):
        walk(ROS2, "std_msgs/msg/Float64", b"\x00\x00\x00\x00" + raw[4:], cdr=True)


def test_columnar_equals_per_message_and_mask_rejects_other_layouts() -> None:
    """Same-length messages whose name list differs (so offsets shift) must be masked out."""
    ts = ROS2
    msgs = [
        _joint_state(ts, ["knee", "ankle"], [0.1 * i, -0.2 * i], "base", 100 + i, False)
        for i in range(6)
    ] + [
        _joint_state(ts, ["knee_", "ankle"], [9.0, 9.5], "base", 200, False)
    ]  # same total length, other prefixes
    raws = [bytes(ts.serialize_cdr(m, m.__msgtype__)) for m in msgs]
    assert len({len(r) for r in raws}) == 1
    lay = walk(ts, "sensor_msgs/msg/JointState", raws[0], cdr=True)
    buf = b"".join(raws)
    mask = conforming_mask(lay, buf, len(raws), cdr=True)
    assert mask.tolist() == [True] * 6 + [False]
    got = column(lay, "position[1]", buf, len(raws))[mask]
    np.testing.assert_array_equal(got, [m.position[1] for m in msgs[:6]])
    sec = column(lay, "header.stamp.sec", buf, len(raws))[mask]
    assert sec.dtype == np.int32 and sec.tolist() == [100 + i for i in range(6)]
    # an exact byte range (the name list) must also match: same lengths, other names
    other = _joint_state(ts, ["kneX", "ankle"], [1.0, 2.0], "base", 1, False)
    buf2 = buf[: lay.size] + bytes(ts.serialize_cdr(other, other.__msgtype__))
    start, end, _names = lay.strings["name"]
    assert conforming_mask(lay, buf2, 2, cdr=True).tolist() == [True, True]
    assert conforming_mask(lay, buf2, 2, cdr=True, exact=(start, end)).tolist() == [True, False]


def test_parse_path() -> None:
    assert parse_path("wrench.force.z") == [("wrench", []), ("force", []), ("z", [])]
    assert parse_path("transforms[2].transform.translation.x")[0] == ("transforms", [2])
    for bad in ("a..b", "a[x]", "[0]", "a b"):
        with pytest.raises(ValueError, match="malformed"):
            parse_path(bad)
