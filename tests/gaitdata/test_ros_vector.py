"""The vector decoder (all messages at once, any byte layout) against rosbags, message by message.

Variable-layout types — JointState with name lists of changing length and order, TFMessage with a
changing number of transforms, Float64MultiArray with changing dims and data lengths — serialised by
rosbags for ROS 2 (CDR) and ROS 1; every decoded value must equal rosbags' deserialisation of that
message, every field a message lacks must be absent, and a damaged message must be left to the
per-message path exactly when rosbags cannot read it either.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from bagfactory import packed_frames as _frames
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from gaitdata.recording import FieldRef
from gaitdata.sources.ros import _vector
from gaitdata.sources.ros._frames import Batcher, RawFrames, gather
from gaitdata.sources.ros._layout import parse_path
from gaitdata.sources.ros._vector import decode_columns, vector_path

STORES = {"cdr": get_typestore(Stores.ROS2_HUMBLE), "ros1": get_typestore(Stores.EMPTY)}
STORES["ros1"].register(get_typestore(Stores.ROS1_NOETIC).fielddefs)
STORES["ros1"].register(
    get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage")
)
JS, TF = "sensor_msgs/msg/JointState", "tf2_msgs/msg/TFMessage"
MA = "std_msgs/msg/Float64MultiArray"
NAMES = ["knee", "ankle", "hip", "toe", "kn", "knee2", "ünï"]
TEXT = st.text(alphabet="abcdé_/", max_size=7)
FLOATS = st.floats(allow_nan=False, width=64)

REFS: dict[str, list[FieldRef]] = {
    JS: [
        FieldRef("t", "position", key="knee"),
        FieldRef("t", "velocity", key="ünï"),
        FieldRef("t", "position[1]"),
        FieldRef("t", "effort[0]"),
        FieldRef("t", "header.stamp.sec"),
        FieldRef("t", "header.stamp.nanosec"),
    ],
    TF: [
        FieldRef("t", "transforms[0].transform.translation.x"),
        FieldRef("t", "transforms[2].transform.rotation.w"),
        FieldRef("t", "transforms[1].header.stamp.sec"),
    ],
    MA: [
        FieldRef("t", "data[0]"),
        FieldRef("t", "data[3]"),
        FieldRef("t", "layout.data_offset"),
        FieldRef("t", "layout.dim[0].size"),
        FieldRef("t", "layout.dim[1].stride"),
    ],
}


def _header(T: Any, wire: str, sec: int, frame: str) -> Any:
    stamp = T["builtin_interfaces/msg/Time"](sec=sec, nanosec=sec * 7 % 1_000_000_000)
    extra = {"seq": sec % 11} if wire == "ros1" else {}
    return T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame, **extra)


@st.composite
def joint_states(draw: st.DrawFn, wire: str) -> Any:
    T = STORES[wire].types
    names = draw(st.lists(st.sampled_from(NAMES), max_size=5))
    arr = {f: np.array(draw(st.lists(FLOATS, max_size=6))) for f in ("position", "velocity")}
    effort = np.array(draw(st.lists(FLOATS, max_size=2)))
    header = _header(T, wire, draw(st.integers(0, 2**31 - 1)), draw(TEXT))
    return T[JS](header=header, name=names, effort=effort, **arr)


@st.composite
def tf_messages(draw: st.DrawFn, wire: str) -> Any:
    T = STORES[wire].types
    V, Q = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Quaternion"]
    out = []
    for _ in range(draw(st.integers(0, 4))):
        x, w = draw(FLOATS), draw(FLOATS)
        tr = T["geometry_msgs/msg/Transform"](
            translation=V(x=x, y=1.0, z=2.0), rotation=Q(x=0.0, y=0.0, z=0.0, w=w)
        )
        out.append(
            T["geometry_msgs/msg/TransformStamped"](
                header=_header(T, wire, draw(st.integers(0, 2**31 - 1)), draw(TEXT)),
                child_frame_id=draw(TEXT),
                transform=tr,
            )
        )
    return T[TF](transforms=out)


@st.composite
def multi_arrays(draw: st.DrawFn, wire: str) -> Any:
    T = STORES[wire].types
    D = T["std_msgs/msg/MultiArrayDimension"]
    dims = [
        D(label=draw(TEXT), size=draw(st.integers(0, 9)), stride=draw(st.integers(0, 9)))
        for _ in range(draw(st.integers(0, 3)))
    ]
    layout = T["std_msgs/msg/MultiArrayLayout"](dim=dims, data_offset=draw(st.integers(0, 99)))
    return T[MA](layout=layout, data=np.array(draw(st.lists(FLOATS, max_size=6))))


def _expected(msg: Any, ref: FieldRef) -> float | None:
    """``ref`` of one deserialised message, as per-message decoding picks it (None: absent)."""
    obj = msg
    try:
        for name, idxs in parse_path(ref.field):
            obj = getattr(obj, name)
            for i in idxs:
                obj = obj[i]
        if ref.key is not None:
            names = list(msg.name)
            obj = obj[names.index(ref.key)]
    except (IndexError, ValueError):
        return None
    return float(obj)


def _serialise(msgtype: str, msg: Any, wire: str) -> bytes:
    ts = STORES[wire]
    raw = ts.serialize_cdr(msg, msgtype) if wire == "cdr" else ts.serialize_ros1(msg, msgtype)
    return bytes(raw)


def _deserialise(raw: bytes, msgtype: str, wire: str) -> Any:
    ts = STORES[wire]
    return ts.deserialize_cdr(raw, msgtype) if wire == "cdr" else ts.deserialize_ros1(raw, msgtype)


def _check(msgtype: str, wire: str, raws: list[bytes], junk: int, matrix: bool) -> None:
    saved = _vector.MATRIX_MAX_BYTES
    _vector.MATRIX_MAX_BYTES = saved if matrix else 0
    try:
        d = decode_columns(
            STORES[wire], msgtype, _frames(raws, junk), REFS[msgtype], cdr=wire == "cdr"
        )
    finally:
        _vector.MATRIX_MAX_BYTES = saved
    for k, raw in enumerate(raws):
        try:
            msg = _deserialise(raw, msgtype, wire)
        except Exception as err:  # rosbags cannot read it: the vector decoder must not claim it
            if isinstance(err.__cause__, UnicodeDecodeError):
                continue  # string contents are not checked (numbers only), as by the layout walk
            assert not d.handled[k], f"message {k} is damaged but was decoded"
            continue
        if not d.handled[k]:
            continue  # left to rosbags (allowed: rosbags is lenient where the walk is exact)
        for ref in REFS[msgtype]:
            want = _expected(msg, ref)
            present = ref in d.present and bool(d.present[ref][k])
            assert present == (want is not None), (k, ref)
            if want is not None:
                assert float(d.values[ref][k]) == want, (k, ref)


@pytest.mark.parametrize("wire", ["cdr", "ros1"])
@pytest.mark.parametrize(
    ("msgtype", "strategy"), [(JS, joint_states), (TF, tf_messages), (MA, multi_arrays)]
)
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_vector_decoding_equals_rosbags_per_message(
    wire: str, msgtype: str, strategy: Any, data: st.DataObject
) -> None:
    msgs = data.draw(st.lists(strategy(wire), min_size=1, max_size=12))
    raws = [_serialise(msgtype, m, wire) for m in msgs]
    junk = data.draw(st.integers(0, 5))
    matrix = data.draw(st.booleans())
    d = decode_columns(STORES[wire], msgtype, _frames(raws, junk), REFS[msgtype], cdr=wire == "cdr")
    assert d.handled.all()  # intact messages are all decoded here
    _check(msgtype, wire, raws, junk, matrix)


@pytest.mark.parametrize("wire", ["cdr", "ros1"])
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_damaged_messages_are_left_to_rosbags(wire: str, data: st.DataObject) -> None:
    msgs = data.draw(st.lists(joint_states(wire), min_size=2, max_size=8))
    raws = [_serialise(JS, m, wire) for m in msgs]
    for k in data.draw(st.lists(st.integers(0, len(raws) - 1), max_size=3)):
        raw = bytearray(raws[k])
        cut = data.draw(st.integers(0, len(raw)))
        if data.draw(st.booleans()):
            raws[k] = bytes(raw[:cut])  # truncated
        elif cut + 4 <= len(raw):
            raw[cut : cut + 4] = data.draw(st.binary(min_size=4, max_size=4))  # overwritten
            raws[k] = bytes(raw)
    _check(JS, wire, raws, data.draw(st.integers(0, 3)), data.draw(st.booleans()))


def test_vector_path_serves_plain_paths_only() -> None:
    assert vector_path(FieldRef("t", "transforms[1].transform.rotation.w")) == (
        "transforms[1].transform.rotation.w"
    )
    assert vector_path(FieldRef("t", "position", key="knee")) == "position"
    assert vector_path(FieldRef("t", "position[0]", key="knee")) is None
    assert vector_path(FieldRef("t", "transforms[child_frame_id=foot].transform.x")) is None


def test_gather_reads_any_alignment() -> None:
    raw = np.arange(40, dtype=np.uint8)
    pos = np.array([0, 1, 3, 7, 31], dtype=np.int64)
    got = gather(raw, pos, "<u4")
    want = [int.from_bytes(bytes(raw[p : p + 4]), "little") for p in pos.tolist()]
    assert got.tolist() == want
    assert gather(raw, pos, "<f8").dtype == np.float64
    assert gather(raw, np.zeros(0, dtype=np.int64), "<u2").shape == (0,)


def test_batcher_keeps_file_order_and_piece_size() -> None:
    ends_seen: list[int] = []

    def locate(buf: Any, t: Any, offs: Any, sizes: Any, ends: Any) -> Any:
        ends_seen.extend(ends.tolist())
        assert (offs + sizes <= ends).all()  # each message inside its own chunk
        return t, offs, sizes

    b = Batcher(3, locate)
    out: list[tuple[str, RawFrames]] = []
    for c in range(4):
        buf = np.full(10, c, dtype=np.uint8)
        t = np.arange(2, dtype=np.int64) + 10 * c
        found = {"a": (t, np.array([0, 5], dtype=np.int64), np.array([5, 5], dtype=np.int64))}
        out.extend(b.add(buf, found))
    out.extend(b.flush())
    assert all(len(f) <= 3 for _, f in out)
    times = np.concatenate([f.t_log_ns for _, f in out])
    assert times.tolist() == [0, 1, 10, 11, 20, 21, 30, 31]
    firsts = [f.raw(k)[0] for _, f in out for k in range(len(f))]
    assert firsts == [0, 0, 1, 1, 2, 2, 3, 3]
    assert ends_seen == [10, 10, 20, 20, 10, 10, 20, 20]  # two chunks per batch of 4 messages


# positional refs into identified elements: the identities the same-layout path would watch
WATCHED: dict[str, list[FieldRef]] = {
    JS: [FieldRef("t", "position[1]"), FieldRef("t", "velocity[0]")],
    TF: [
        FieldRef("t", "transforms[1].transform.translation.x"),
        FieldRef("t", "transforms[0].header.stamp.sec"),
    ],
}


def _layout_idents(msgtype: str, wire: str, raws: list[bytes]) -> dict[tuple[str, str], set[str]]:
    """Per (field, identifying string path), the values the same-layout path collects, walking
    each message on its own (:func:`gaitdata.sources.ros._idents.identifying` / ``listed``)."""
    from gaitdata.sources.ros._idents import identifying, listed, strings_in
    from gaitdata.sources.ros._layout import walk

    out: dict[tuple[str, str], set[str]] = {}
    for raw in raws:
        lay = walk(STORES[wire], msgtype, raw, cdr=wire == "cdr")
        for ref in WATCHED[msgtype]:
            found = identifying(lay, ref, ref.field)
            found += listed(lay, raw, ref, ref.field, cdr=wire == "cdr")
            for _r, spath, (start, end) in found:
                got = strings_in(raw, 1, len(raw), start, end, np.ones(1, dtype=bool))
                out.setdefault((ref.field, spath), set()).update(got)
    return {k: v for k, v in out.items() if v}


@pytest.mark.parametrize("wire", ["cdr", "ros1"])
@pytest.mark.parametrize(("msgtype", "strategy"), [(JS, joint_states), (TF, tf_messages)])
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_vector_decoder_watches_element_identities_as_the_layout_path(
    wire: str, msgtype: str, strategy: Any, data: st.DataObject
) -> None:
    """``position[1]`` (entry 1 of ``name``), ``transforms[1]...`` (its ``child_frame_id`` and
    ``header.frame_id``): the distinct strings over all messages equal those of a per-message
    walk, so the reader warns about a changing element without leaving the vector path."""
    msgs = data.draw(st.lists(strategy(wire), min_size=1, max_size=12))
    raws = [_serialise(msgtype, m, wire) for m in msgs]
    d = decode_columns(
        STORES[wire], msgtype, _frames(raws, data.draw(st.integers(0, 5))), WATCHED[msgtype],
        cdr=wire == "cdr",
    )
    assert d.handled.all()
    assert {k: v for k, v in d.idents.items() if v} == _layout_idents(msgtype, wire, raws)


def test_vector_decoder_keys_into_a_joint_names_list() -> None:
    """A key over ``joint_names`` (a trajectory's list, not ``name`` beside the array), with the
    joint order changing between messages."""
    ts = STORES["cdr"]
    T = ts.types
    msgs = []
    for k, names in enumerate([["hip", "knee"], ["knee", "hip"], ["ankle"], ["knee"]]):
        pts = [T["trajectory_msgs/msg/JointTrajectoryPoint"](
            positions=np.array([10.0 * k + i for i in range(len(names))]), velocities=np.zeros(0),
            accelerations=np.zeros(0), effort=np.zeros(0),
            time_from_start=T["builtin_interfaces/msg/Duration"](sec=0, nanosec=0))]
        msgs.append(T["trajectory_msgs/msg/JointTrajectory"](
            header=_header(T, "cdr", k, "base"), joint_names=names, points=pts))
    jt = "trajectory_msgs/msg/JointTrajectory"
    raws = [_serialise(jt, m, "cdr") for m in msgs]
    ref = FieldRef("t", "points[0].positions", key="knee")
    d = decode_columns(ts, jt, _frames(raws, 3), [ref], cdr=True, key_lists={ref: "joint_names"})
    assert d.handled.all()
    assert d.present[ref].tolist() == [True, True, False, True]
    assert d.values[ref][d.present[ref]].tolist() == [1.0, 10.0, 30.0]
