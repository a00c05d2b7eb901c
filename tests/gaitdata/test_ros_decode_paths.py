"""Which path decodes a batch (:func:`gaitdata.sources.ros._decode.decode`), observed directly.

The reader is layered: the vector decoder for every message and field it serves, then same-layout
groups (``columnar``), then rosbags / json message by message (``per_message``). Every layer decodes
the same numbers, so the values alone cannot tell a batch that went the slow way; these tests wrap
the three layers with spies and assert which one saw which messages, next to the values (known
answers: the numbers the messages were built from).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from gaitdata.recording import FieldRef
from gaitdata.sources.ros import _decode
from gaitdata.sources.ros import _limits as ros_limits
from gaitdata.sources.ros._base import Backend, TopicMeta
from gaitdata.sources.ros._columnar import columnar
from gaitdata.sources.ros._context import Context
from gaitdata.sources.ros._frames import RawFrames

STORE = {"cdr": get_typestore(Stores.ROS2_HUMBLE), "ros1": get_typestore(Stores.EMPTY)}
STORE["ros1"].register(get_typestore(Stores.ROS1_NOETIC).fielddefs)
STORE["ros1"].register(
    get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage")
)
JS, MA = "sensor_msgs/msg/JointState", "std_msgs/msg/Float64MultiArray"
TF, JT = "tf2_msgs/msg/TFMessage", "trajectory_msgs/msg/JointTrajectory"
T = "/t"


def _backend(wire: str, msgtype: str, n: int) -> Backend:
    if wire == "cdr":
        defs = [("none", "")]  # no embedded definition: the standard ROS 2 types
    elif wire == "ros1":
        defs = [("msg", STORE["ros1"].generate_msgdef(msgtype, ros_version=1)[0])]
    else:
        defs = []
    meta = TopicMeta(name=T, msgtype=msgtype, count=n, wire=wire, definitions=defs)
    return Backend(path=Path("mem.bag"), format="mcap", topics={T: meta},
                   iterate=lambda _names: iter(()), close=lambda: None)


def _raw(wire: str, msg: Any) -> bytes:
    ts = STORE[wire]
    out = ts.serialize_cdr(msg, msg.__msgtype__) if wire == "cdr" else ts.serialize_ros1(
        msg, msg.__msgtype__)
    return bytes(out)


def _header(wire: str, k: int, frame: str | None = None) -> Any:
    ty = STORE[wire].types
    stamp = ty["builtin_interfaces/msg/Time"](sec=100 + k, nanosec=1000 * k)
    extra = {"seq": k} if wire == "ros1" else {}
    return ty["std_msgs/msg/Header"](stamp=stamp, frame_id="f" * (k % 3) if frame is None
                                     else frame, **extra)


def _joint_state(wire: str, k: int, names: list[str], frame: str | None = None) -> Any:
    ty = STORE[wire].types
    m = len(names)
    return ty[JS](header=_header(wire, k, frame), name=names,
                  position=np.arange(m, dtype=np.float64) + 10.0 * k,
                  velocity=np.arange(m, dtype=np.float64) - 0.5 * k,
                  effort=np.zeros(m, dtype=np.float64))


def _multi_array(wire: str, data: list[float]) -> Any:
    ty = STORE[wire].types
    layout = ty["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0)
    return ty[MA](layout=layout, data=np.asarray(data, dtype=np.float64))


class Spies:
    """Wraps the three layers; records the message count each one was given."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch) -> None:
        self.vector: list[tuple[list[FieldRef], bool, dict[FieldRef, str] | None, int]] = []
        self.columnar: list[int] = []
        self.per_message: list[int] = []
        self.fallback_rows: list[list[int]] = []
        layers = vars(_decode)  # the names the module looks up at call time
        vec, col, per, fb = (layers[k] for k in ("decode_columns", "columnar", "per_message",
                                                  "fallback"))

        def spy_vec(ts: Any, msgtype: str, c: RawFrames, refs: list[FieldRef], *, cdr: bool,
                    key_lists: dict[FieldRef, str] | None = None) -> Any:
            self.vector.append((list(refs), cdr, key_lists, len(c)))
            return vec(ts, msgtype, c, refs, cdr=cdr, key_lists=key_lists)

        def spy_col(*a: Any) -> Any:
            self.columnar.append(len(a[4]))
            return col(*a)

        def spy_per(*a: Any) -> Any:
            self.per_message.append(len(a[5]))
            return per(*a)

        def spy_fb(*a: Any) -> Any:
            self.fallback_rows.append([int(i) for i in a[5]])
            return fb(*a)

        monkeypatch.setattr(_decode, "decode_columns", spy_vec)
        monkeypatch.setattr(_decode, "columnar", spy_col)
        monkeypatch.setattr(_decode, "per_message", spy_per)
        monkeypatch.setattr(_decode, "fallback", spy_fb)


def _decode_batch(wire: str, msgtype: str, raws: list[bytes], refs: list[FieldRef],
                  ctx: Context | None = None) -> dict[FieldRef, Any]:
    c = RawFrames.from_raws(1_000 + 10 * np.arange(len(raws)), raws)
    return _decode.decode(ctx or Context(Path("mem.bag")), _backend(wire, msgtype, len(raws)), T,
                          refs, c)


@pytest.mark.parametrize("wire", ["cdr", "ros1"])
def test_intact_messages_go_to_the_vector_decoder_only(
    wire: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    spies = Spies(monkeypatch)
    msgs = [_joint_state(wire, k, ["knee", "ankle"] if k % 2 else ["ankle", "hip", "knee"])
            for k in range(6)]
    refs = [FieldRef(T, "position", key="knee"), FieldRef(T, "velocity[1]")]
    out = _decode_batch(wire, JS, [_raw(wire, m) for m in msgs], refs)
    # one vector call over all six messages, with the header stamp of a type that has one
    assert len(spies.vector) == 1
    got_refs, cdr, _lists, n = spies.vector[0]
    assert got_refs == [*refs, *_decode.HEADER] and cdr == (wire == "cdr") and n == 6
    assert spies.columnar == [] and spies.per_message == [] and spies.fallback_rows == []
    knee = [list(m.name).index("knee") for m in msgs]
    np.testing.assert_array_equal(out[refs[0]].values, [10.0 * k + knee[k] for k in range(6)])
    np.testing.assert_array_equal(out[refs[1]].values, [1.0 - 0.5 * k for k in range(6)])
    want_header = [(100 + k) * 1_000_000_000 + 1000 * k for k in range(6)]
    for ref in refs:
        np.testing.assert_array_equal(out[ref].t_header_ns, want_header)
        np.testing.assert_array_equal(out[ref].t_log_ns, 1_000 + 10 * np.arange(6))


def test_a_headerless_type_asks_for_no_header_and_keeps_partial_fields(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    spies = Spies(monkeypatch)
    data = [[1.0, 2.0, 3.0, 4.0], [5.0], [6.0, 7.0, 8.0, 9.5], []]
    refs = [FieldRef(T, "data[3]"), FieldRef(T, "data[0]")]
    out = _decode_batch("cdr", MA, [_raw("cdr", _multi_array("cdr", d)) for d in data], refs)
    assert [v[0] for v in spies.vector] == [refs]  # no header fields asked for
    np.testing.assert_array_equal(out[refs[0]].values, [4.0, 9.5])
    np.testing.assert_array_equal(out[refs[0]].t_log_ns, [1_000, 1_020])  # messages 0 and 2
    assert out[refs[0]].t_header_ns is None
    np.testing.assert_array_equal(out[refs[1]].values, [1.0, 5.0, 6.0])
    np.testing.assert_array_equal(out[refs[1]].t_log_ns, [1_000, 1_010, 1_020])
    assert out[refs[1]].t_header_ns is None


@pytest.mark.parametrize(("layouts", "vector_used"), [(0, False), (1, True), (2, True)])
def test_max_layouts_zero_turns_the_vector_decoder_off(
    layouts: int, vector_used: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(ros_limits, "MAX_LAYOUTS", layouts)
    spies = Spies(monkeypatch)
    msgs = [_joint_state("cdr", k, ["knee", "ankle"]) for k in range(4)]
    refs = [FieldRef(T, "position", key="ankle")]
    out = _decode_batch("cdr", JS, [_raw("cdr", m) for m in msgs], refs)
    assert bool(spies.vector) == vector_used
    if vector_used:
        assert spies.per_message == [] and spies.columnar == []
    else:  # no columnar layout either: rosbags for every message
        assert spies.per_message == [4] and spies.fallback_rows == [[0, 1, 2, 3]]
    np.testing.assert_array_equal(out[refs[0]].values, [1.0 + 10.0 * k for k in range(4)])
    np.testing.assert_array_equal(out[refs[0]].t_header_ns,
                                  [(100 + k) * 1_000_000_000 + 1000 * k for k in range(4)])


@pytest.mark.parametrize("wire", ["cdr", "ros1"])
def test_messages_the_vector_decoder_leaves_are_decoded_the_slow_way(
    wire: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A name list longer than the vector decoder's loop limit (1024) goes to the same-layout
    path, only that message; the others keep the vector decoder's values."""
    spies = Spies(monkeypatch)
    long_names = [f"j{i}" for i in range(1100)] + ["knee"]
    msgs = [_joint_state(wire, k, long_names if k == 2 else ["knee", "ankle"]) for k in range(5)]
    refs = [FieldRef(T, "position", key="knee"), FieldRef(T, "velocity[0]")]
    out = _decode_batch(wire, JS, [_raw(wire, m) for m in msgs], refs)
    assert spies.fallback_rows == [[2]]  # only the long message
    assert spies.columnar == [1] and spies.per_message == []
    knee = [list(m.name).index("knee") for m in msgs]
    np.testing.assert_array_equal(out[refs[0]].values, [10.0 * k + knee[k] for k in range(5)])
    np.testing.assert_array_equal(out[refs[1]].values, [-0.5 * k for k in range(5)])
    np.testing.assert_array_equal(out[refs[0]].t_header_ns,
                                  [(100 + k) * 1_000_000_000 + 1000 * k for k in range(5)])


@pytest.mark.parametrize("wire", ["cdr", "ros1"])
def test_selectors_go_to_the_same_layout_groups(
    wire: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """An element selector is not a vector path: those refs go to the same-layout groups for all
    messages (not rosbags one by one); a first ref no message has does not drop the next."""
    spies = Spies(monkeypatch)
    ty = STORE[wire].types
    V, Q = ty["geometry_msgs/msg/Vector3"], ty["geometry_msgs/msg/Quaternion"]

    def tf(k: int) -> Any:
        out = []
        for j, child in enumerate(["shank", "foot"]):
            tr = ty["geometry_msgs/msg/Transform"](
                translation=V(x=float(k + 10 * j), y=0.0, z=0.0),
                rotation=Q(x=0.0, y=0.0, z=0.0, w=1.0))
            out.append(ty["geometry_msgs/msg/TransformStamped"](
                header=_header(wire, k), child_frame_id=child, transform=tr))
        return ty[TF](transforms=out)

    refs = [FieldRef(T, "transforms[child_frame_id=hand].transform.translation.x"),
            FieldRef(T, "transforms[child_frame_id=foot].transform.translation.x"),
            FieldRef(T, "transforms[0].transform.translation.x")]
    out = _decode_batch(wire, TF, [_raw(wire, tf(k)) for k in range(4)], refs)
    assert spies.columnar == [4] and spies.per_message == []
    assert [v[0] for v in spies.vector] == [[refs[2]]]
    assert refs[0] not in out
    np.testing.assert_array_equal(out[refs[1]].values, [10.0, 11.0, 12.0, 13.0])
    np.testing.assert_array_equal(out[refs[2]].values, [0.0, 1.0, 2.0, 3.0])
    assert out[refs[1]].t_header_ns is None  # TFMessage itself has no header


def test_key_lists_the_reader_found_reach_the_vector_decoder(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A trajectory's key is looked up in ``joint_names`` (the reader's choice in
    ``Context.keylists``), not in a ``name`` list beside the array (there is none)."""
    spies = Spies(monkeypatch)
    ty = STORE["cdr"].types
    P = ty["trajectory_msgs/msg/JointTrajectoryPoint"]
    D = ty["builtin_interfaces/msg/Duration"]

    def traj(k: int) -> Any:
        pt = P(positions=np.array([1.0 + k, 2.0 + k]), velocities=np.zeros(0),
               accelerations=np.zeros(0), effort=np.zeros(0),
               time_from_start=D(sec=0, nanosec=0))
        return ty[JT](header=_header("cdr", k), joint_names=["hip", "knee"], points=[pt])

    ref = FieldRef(T, "points[0].positions", key="knee")
    ctx = Context(Path("mem.bag"))
    ctx.keylists[ref] = "joint_names"
    out = _decode_batch("cdr", JT, [_raw("cdr", traj(k)) for k in range(3)], [ref], ctx)
    assert spies.vector[0][2] == {ref: "joint_names"}
    assert spies.columnar == [] and spies.per_message == []
    np.testing.assert_array_equal(out[ref].values, [2.0, 3.0, 4.0])


def test_json_messages_are_decoded_one_by_one_in_their_own_types(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    spies = Spies(monkeypatch)
    docs = [{"ok": k % 2 == 0, "n": 3 * k, "x": 0.25 * k,
             "header": {"stamp": {"sec": 5, "nanosec": k}}} for k in range(5)]
    raws = [json.dumps(d).encode() for d in docs]
    refs = [FieldRef(T, "ok"), FieldRef(T, "n"), FieldRef(T, "x")]
    out = _decode_batch("json", "Doc", raws, refs)
    assert spies.vector == [] and spies.columnar == [] and spies.per_message == [5]
    assert out[refs[0]].values.dtype == np.bool_
    np.testing.assert_array_equal(out[refs[0]].values, [True, False, True, False, True])
    assert out[refs[1]].values.dtype == np.int64
    np.testing.assert_array_equal(out[refs[1]].values, [0, 3, 6, 9, 12])
    np.testing.assert_array_equal(out[refs[2]].values, [0.0, 0.25, 0.5, 0.75, 1.0])
    for ref in refs:  # json carries no type: no header stamp is decoded, even if one is there
        assert out[ref].t_header_ns is None


# ------------------------------------------------------------------ same-layout groups, directly


def _columnar(wire: str, msgtype: str, msgs: list[Any], refs: list[FieldRef],
              ctx: Context | None = None) -> tuple[Context, dict[FieldRef, Any],
                                                   dict[FieldRef, Any], list[int]]:
    raws = [_raw(wire, m) for m in msgs]
    ctx = ctx or Context(Path("mem.bag"))
    values: dict[FieldRef, Any] = {}
    ok = {r: np.zeros(len(raws), dtype=bool) for r in refs}
    left = columnar(ctx, _backend(wire, msgtype, len(raws)), T, refs, raws, values, ok)
    return ctx, values, ok, [int(i) for i in left]


@pytest.mark.parametrize("wire", ["cdr", "ros1"])
@pytest.mark.parametrize("layouts", [1, 2, 3])
def test_same_layout_groups_one_layout_at_a_time(
    wire: str, layouts: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Three layouts (two names, other names of the same byte lengths, three names), interleaved;
    ``MAX_LAYOUTS`` of them are decoded, in the order their first message comes; the rest are
    returned for the per-message path, untouched."""
    monkeypatch.setattr(ros_limits, "MAX_LAYOUTS", layouts)
    lists = [["knee", "hips"], ["hips", "knee"], ["knee", "toes", "hips"]]  # same lengths
    which = [0, 1, 0, 2, 1, 0, 2]
    msgs = [_joint_state(wire, k, lists[w], "base") for k, w in enumerate(which)]
    refs = [FieldRef(T, "position", key="knee"), FieldRef(T, "velocity[1]"),
            FieldRef(T, "header.stamp.sec"), FieldRef(T, "velocity", key="hips")]
    ctx, values, ok, left = _columnar(wire, JS, msgs, refs)
    done = [k for k, w in enumerate(which) if w < layouts]
    assert left == [k for k in range(7) if k not in done]
    for r in refs:
        assert ok[r].tolist() == [k in done for k in range(7)]
    knee = [lists[w].index("knee") for w in which]
    np.testing.assert_array_equal(values[refs[0]][done], [10.0 * k + knee[k] for k in done])
    np.testing.assert_array_equal(values[refs[1]][done], [1.0 - 0.5 * k for k in done])
    hips = [lists[w].index("hips") for w in which]
    np.testing.assert_array_equal(values[refs[3]][done], [hips[k] - 0.5 * k for k in done])
    assert values[refs[2]].dtype == np.int32  # the field's own type
    np.testing.assert_array_equal(values[refs[2]][done], [100 + k for k in done])
    assert not values[refs[0]][left].any()  # rows left over are not written
    # the element velocity[1] names, per layout seen: "hip", "knee", "toe"
    assert ctx.idents[(T, "velocity[1]", "name#1")] == {"hips", "knee", "toes"}.intersection(
        lists[w][1] for w in range(layouts))
    assert ctx.elements[refs[0]] == set().union(*(lists[w] for w in range(layouts)))


def test_a_key_missing_from_a_layout_leaves_its_rows_absent() -> None:
    """``ankl`` has the length of ``knee``: one byte layout, told apart by the names' bytes."""
    msgs = [_joint_state("cdr", k, ["knee", "hip"] if k % 2 else ["ankl", "hip"], "b")
            for k in range(4)]
    ty = STORE["cdr"].types
    short = ty[JS](header=_header("cdr", 4, "b"), name=["hip", "ab", "knee"],
                   position=np.array([1.0, 2.0]), velocity=np.array([5.0, 6.0, 7.0]),
                   effort=np.zeros(0))  # knee is named, but has no position
    refs = [FieldRef(T, "position", key="knee"), FieldRef(T, "velocity[0]")]
    ctx, values, ok, left = _columnar("cdr", JS, [*msgs, short], refs)
    assert left == [] and ok[refs[0]].tolist() == [False, True, False, True, False]
    np.testing.assert_array_equal(values[refs[0]][[1, 3]], [10.0, 30.0])
    assert ctx.elements[refs[0]] == {"knee", "hip", "ankl", "ab"}
    assert ok[refs[1]].all()
    np.testing.assert_array_equal(values[refs[1]], [0.0, -0.5, -1.0, -1.5, 5.0])


def _tf(wire: str, k: int, children: list[str]) -> Any:
    ty = STORE[wire].types
    V, Q = ty["geometry_msgs/msg/Vector3"], ty["geometry_msgs/msg/Quaternion"]
    out = []
    for j, child in enumerate(children):
        tr = ty["geometry_msgs/msg/Transform"](
            translation=V(x=float(k + 10 * j), y=float(j), z=0.0),
            rotation=Q(x=0.0, y=0.0, z=0.0, w=1.0))
        out.append(ty["geometry_msgs/msg/TransformStamped"](
            header=_header(wire, 0), child_frame_id=child, transform=tr))
    return ty[TF](transforms=out)


@pytest.mark.parametrize("wire", ["cdr", "ros1"])
def test_selectors_pick_the_element_by_its_name_in_every_layout(wire: str) -> None:
    """``shin`` and ``foot`` have the same length: both orders are one byte layout, told apart by
    the selector's strings (``same_bytes``); a name no element has lists the names seen."""
    order = [["shin", "foot"], ["foot", "shin"], ["shin", "foot"], ["foot", "shin", "hand"]]
    msgs = [_tf(wire, k, o) for k, o in enumerate(order)]
    refs = [FieldRef(T, "transforms[child_frame_id=foot].transform.translation.x"),
            FieldRef(T, "transforms[child_frame_id=toe].transform.translation.x"),
            FieldRef(T, "transforms[1].transform.translation.y")]
    ctx, values, ok, left = _columnar(wire, TF, msgs, refs)
    assert left == []
    foot = [o.index("foot") for o in order]
    np.testing.assert_array_equal(values[refs[0]], [k + 10.0 * foot[k] for k in range(4)])
    assert ok[refs[0]].all() and not ok[refs[1]].any() and refs[1] not in values
    assert ctx.elements[refs[1]] == {"shin", "foot", "hand"}
    np.testing.assert_array_equal(values[refs[2]], [1.0] * 4)
    assert ctx.idents[(T, "transforms[1].transform.translation.y",
                       "transforms[1].child_frame_id")] == {"foot", "shin"}


def test_layouts_that_vary_message_by_message_go_per_message() -> None:
    """A first layout that only its own message has, among more than a thousand messages of which
    most are left: columnar decoding stops after it (it does not pay)."""
    n = 1202
    lengths = [1] + [2 + (k % 3) for k in range(n - 1)]
    msgs = [_multi_array("cdr", [float(k)] * m) for k, m in enumerate(lengths)]
    ref = FieldRef(T, "data[0]")
    _ctx, values, ok, left = _columnar("cdr", MA, msgs, [ref])
    assert left == list(range(1, n))  # only message 0 decoded, three layouts were allowed
    assert ok[ref].tolist() == [True] + [False] * (n - 1) and values[ref][0] == 0.0
    few = [_multi_array("cdr", [float(k)] * m) for k, m in enumerate(lengths[:30])]
    _ctx, values, ok, left = _columnar("cdr", MA, few, [ref])
    assert left == [] and ok[ref].all()  # a small batch: every layout decoded
    np.testing.assert_array_equal(values[ref], np.arange(30.0))


def test_leftover_rows_keep_the_field_type_whichever_slow_path_decodes_them(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The long message left by the vector decoder goes message by message here (no same-layout
    group takes it): rosbags gives Python ints, the column keeps its int32 of the definition."""
    monkeypatch.setattr(_decode, "columnar", lambda *a: np.arange(len(a[4])))
    long_names = [f"j{i}" for i in range(1100)] + ["knee"]
    msgs = [_joint_state("cdr", k, long_names if k == 1 else ["knee"]) for k in range(3)]
    refs = [FieldRef(T, "header.stamp.sec"), FieldRef(T, "position", key="knee")]
    out = _decode_batch("cdr", JS, [_raw("cdr", m) for m in msgs], refs)
    assert out[refs[0]].values.dtype == np.int32
    np.testing.assert_array_equal(out[refs[0]].values, [100, 101, 102])
    assert out[refs[1]].values.dtype == np.float64
    np.testing.assert_array_equal(out[refs[1]].values, [0.0, 1100.0 + 10.0, 20.0])


def test_a_selector_onto_a_non_number_gives_no_value() -> None:
    msgs = [_tf("cdr", k, ["shin", "foot"]) for k in range(3)]
    refs = [FieldRef(T, "transforms[child_frame_id=foot].child_frame_id"),
            FieldRef(T, "transforms[child_frame_id=foot].transform.translation")]
    _ctx, values, ok, left = _columnar("cdr", TF, msgs, refs)
    assert left == [] and values == {} and not any(o.any() for o in ok.values())


@pytest.mark.parametrize("wire", ["cdr", "ros1"])
def test_same_length_names_in_another_order_are_another_group(
    wire: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Two orders of three same-length names: exactly two groups (MAX_LAYOUTS = 2 suffices),
    each picking ``foot`` where its own messages have it, the last name alike in both."""
    monkeypatch.setattr(ros_limits, "MAX_LAYOUTS", 2)
    order = [["shin", "foot", "hand"], ["foot", "shin", "hand"]] * 3
    msgs = [_tf(wire, k, o) for k, o in enumerate(order)]
    ref = FieldRef(T, "transforms[child_frame_id=foot].transform.translation.x")
    _ctx, values, ok, left = _columnar(wire, TF, msgs, [ref])
    assert left == [] and ok[ref].all()
    np.testing.assert_array_equal(values[ref], [k + 10.0 * order[k].index("foot")
                                                for k in range(6)])


def test_same_layout_groups_of_short_arrays_and_trajectories() -> None:
    """``data[3]`` exists only in messages with four values; a trajectory's key is looked up in
    the list the reader found (``joint_names``); a selector matching nothing lists the names of
    every element, the first one included."""
    data = [[1.0, 2.0, 3.0, 4.0], [5.0], [6.0, 7.0, 8.0, 9.5]]
    ref = FieldRef(T, "data[3]")
    _ctx, values, ok, left = _columnar("cdr", MA, [_multi_array("cdr", d) for d in data], [ref])
    assert left == [] and ok[ref].tolist() == [True, False, True]
    np.testing.assert_array_equal(values[ref][[0, 2]], [4.0, 9.5])
    ty = STORE["cdr"].types
    P = ty["trajectory_msgs/msg/JointTrajectoryPoint"]
    D = ty["builtin_interfaces/msg/Duration"]
    trajs = [ty[JT](header=_header("cdr", k, "b"), joint_names=["hip", "knee"], points=[
        P(positions=np.array([1.0 + k, 2.0 + k]), velocities=np.zeros(0),
          accelerations=np.zeros(0), effort=np.zeros(0),
          time_from_start=D(sec=0, nanosec=0))]) for k in range(3)]
    key = FieldRef(T, "points[0].positions", key="knee")
    ctx = Context(Path("mem.bag"))
    ctx.keylists[key] = "joint_names"
    _ctx, values, ok, left = _columnar("cdr", JT, trajs, [key], ctx)
    assert left == [] and ok[key].all()
    np.testing.assert_array_equal(values[key], [2.0, 3.0, 4.0])
    none = FieldRef(T, "transforms[child_frame_id=toe].transform.translation.x")
    ctx, values, ok, left = _columnar("cdr", TF, [_tf("cdr", k, ["shin", "foot", "hand"])
                                                  for k in range(2)], [none])
    assert left == [] and ctx.elements[none] == {"shin", "foot", "hand"}
