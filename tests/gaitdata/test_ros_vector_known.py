"""Known answers for the vector CDR / ROS 1 decoder (``gaitdata.sources.ros._vector``).

Fast and focused (the mutation group's first file): messages packed by hand with ``struct`` (the
offsets and paddings of CDR and ROS 1 written out here, not taken from rosbags), the refusals at
each limit (encapsulation, trailing bytes, terminators, lengths, :data:`LOOP_LIMIT`), and a
hypothesis property over one message type with every kind of field (numbers of each width,
strings, fixed arrays of numbers / strings / messages, sequences of each): each decoded value,
presence and watched identity equals what the message itself holds, as rosbags deserialises it.
"""

from __future__ import annotations

import struct
from typing import Any

import numpy as np
import pytest
from bagfactory import packed_frames as _frames
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from gaitdata.recording import FieldRef
from gaitdata.sources.ros import _vector
from gaitdata.sources.ros._layout import parse_path
from gaitdata.sources.ros._vector import LOOP_LIMIT, decode_columns, vector_path

SMALL, MIX, INNER = "test_msgs/msg/Small", "test_msgs/msg/Mix", "test_msgs/msg/Inner"
LEAF, JOINTS = "test_msgs/msg/Leaf", "test_msgs/msg/Joints"
TAIL, NOTHING = "test_msgs/msg/Tail", "test_msgs/msg/Nothing"
ODD, STAMPED, ONE, SEQ = ("test_msgs/msg/Odd", "test_msgs/msg/Stamped", "test_msgs/msg/One",
                          "test_msgs/msg/Seq")
_DEFS = {
    ODD: "string s\nuint16 c\nstring[2] t\nuint16 d\nstring[] u\nuint16 e",
    STAMPED: "test_msgs/Inner inner\nuint16 after",
    ONE: "string name\nfloat64[] position",
    SEQ: "int64[] v",
    "test_msgs/msg/Fixed": "float64 x\nuint16 y",
    "test_msgs/msg/Names": "string[] names",
    "test_msgs/msg/Str": "string s",
    TAIL: "float64[] position\nstring[] name",
    NOTHING: "",
    SMALL: "uint8 a\nfloat64 b\nstring s\nint32[] v\nuint16 c",
    INNER: "int16 a\nfloat64 b\nstring id\nstring[] name",
    LEAF: "string[] name\nfloat64[] position",
    JOINTS: "string[] name\nfloat64[] position\ntest_msgs/Leaf sub",
    MIX: ("uint8 u8\nint64 i64\nstring label\nfloat32[3] fixed\nstring[2] tags\n"
          "test_msgs/Inner[2] pair\nint32[] seq\ntest_msgs/Inner[] inners\nstring[] name\n"
          "float64[] position\nbool flag\nuint16 tail\nint8[] small\ntest_msgs/Joints js"),
}


def _store() -> Any:
    ts = get_typestore(Stores.EMPTY)
    for name, text in _DEFS.items():
        ts.register(get_types_from_msg(text, name))
    return ts


TS = _store()
T = TS.types


def _decode(raws: list[bytes], refs: list[FieldRef], cdr: bool, msgtype: str = SMALL,
            **kw: Any) -> Any:
    return decode_columns(TS, msgtype, _frames(raws, **kw), refs, cdr=cdr)


# ------------------------------------------------------------------ bytes packed by hand
def _small_cdr(a: int, b: float, s: bytes, v: list[int], c: int, tail: bytes = b"") -> bytes:
    """CDR (little endian): offsets relative to the data after the 4-byte encapsulation."""
    out = bytearray(b"\x00\x01\x00\x00")
    out += struct.pack("<B", a) + b"\0" * 7  # a at 0, b aligned to 8
    out += struct.pack("<d", b)  # b at 8
    out += struct.pack("<I", len(s) + 1) + s + b"\0"  # s at 16: length with its terminator
    while (len(out) - 4) % 4:
        out += b"\0"
    out += struct.pack("<I", len(v)) + struct.pack(f"<{len(v)}i", *v)
    while (len(out) - 4) % 2:
        out += b"\0"
    return bytes(out + struct.pack("<H", c) + tail)


def _small_ros1(a: int, b: float, s: bytes, v: list[int], c: int) -> bytes:
    """ROS 1: packed, strings without terminator."""
    return (struct.pack("<Bd", a, b) + struct.pack("<I", len(s)) + s + struct.pack("<I", len(v))
            + struct.pack(f"<{len(v)}i", *v) + struct.pack("<H", c))


SMALL_REFS = [FieldRef("t", f) for f in ("a", "b", "v[0]", "v[1]", "v[2]", "c")]


@pytest.mark.parametrize("cdr", [True, False])
@pytest.mark.parametrize("matrix", [True, False])
def test_hand_packed_messages_decode_to_their_values(cdr: bool, matrix: bool,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    if not matrix:
        monkeypatch.setattr(_vector, "MATRIX_MAX_BYTES", 0)
    pack = _small_cdr if cdr else _small_ros1
    msgs = [(7, 2.5, b"abc", [10, -20], 65535), (255, -1e300, b"", [], 1),
            (0, 0.125, b"longer_frame", [1, 2, 3], 300)]
    raws = [pack(*m) for m in msgs]
    for raw, m in zip(raws, msgs, strict=True):  # the packing agrees with rosbags
        got = (TS.deserialize_cdr if cdr else TS.deserialize_ros1)(raw, SMALL)
        assert (got.a, got.b, got.s.encode(), got.v.tolist(), got.c) == m
    for junk in (0, 3):
        d = _decode(raws, SMALL_REFS, cdr, junk=junk)
        assert d.handled.tolist() == [True, True, True]
        a, b, v0, v1, v2, c = (d.values[r] for r in SMALL_REFS)
        assert a.dtype == np.uint8 and a.tolist() == [7, 255, 0]
        assert b.dtype == np.float64 and b.tolist() == [2.5, -1e300, 0.125]
        assert c.dtype == np.uint16 and c.tolist() == [65535, 1, 300]
        assert v0.dtype == np.int32
        present = [d.present[r].tolist() for r in SMALL_REFS[2:5]]
        assert present == [[True, False, True], [True, False, True], [False, False, True]]
        assert v0[[0, 2]].tolist() == [10, 1] and v1[[0, 2]].tolist() == [-20, 2]
        assert v2[2] == 3
        assert all(d.present[r].all() for r in (SMALL_REFS[0], SMALL_REFS[1], SMALL_REFS[5]))


@pytest.mark.parametrize("strided", [False, True])
def test_a_non_contiguous_buffer_decodes_the_same(strided: bool) -> None:
    raws = [_small_cdr(k, k / 4, b"x" * k, list(range(k)), 1000 + k) for k in range(5)]
    d = _decode(raws, SMALL_REFS, True, junk=1, strided=strided)
    assert d.handled.all()
    assert d.values[SMALL_REFS[0]].tolist() == [0, 1, 2, 3, 4]
    assert d.values[SMALL_REFS[1]].tolist() == [0.0, 0.25, 0.5, 0.75, 1.0]
    assert d.values[SMALL_REFS[5]].tolist() == [1000, 1001, 1002, 1003, 1004]
    assert d.present[SMALL_REFS[3]].tolist() == [False, False, True, True, True]
    assert d.values[SMALL_REFS[3]][2:].tolist() == [1, 1, 1]


def test_cdr_refusals_at_each_limit() -> None:
    """Each message is left to rosbags (unhandled) exactly when it breaks one rule; the intact
    one beside it is decoded."""
    good = _small_cdr(1, 1.0, b"ok", [5], 2)
    big_endian = b"\x00\x00" + good[2:]
    no_terminator = bytearray(good)
    no_terminator[4 + 16 + 4 + 2] = ord("!")  # the NUL after "ok"
    long_count = bytearray(good)
    long_count[4 + 24 : 4 + 28] = struct.pack("<I", 2)  # v claims 2 ints, has 1
    empty_string = bytearray(good)  # length 0: CDR strings hold at least the terminator
    empty_string[4 + 16 : 4 + 20] = struct.pack("<I", 0)
    huge_string = bytearray(good)
    huge_string[4 + 16 : 4 + 20] = struct.pack("<I", 10**6)
    cases = {
        "intact": (good, True),
        "3 trailing bytes (CDR padding)": (good + b"\0\0\0", True),
        "4 trailing bytes": (good + b"\0\0\0\0", False),
        "truncated": (good[:-1], False),
        "big-endian encapsulation": (big_endian, False),
        "no terminator": (bytes(no_terminator), False),
        "count past the end": (bytes(long_count), False),
        "empty string length": (bytes(empty_string), False),
        "string past the end": (bytes(huge_string), False),
        "header only": (good[:4], False),
        "shorter than the header": (good[:3], False),
    }
    for matrix in (True, False):
        saved = _vector.MATRIX_MAX_BYTES
        _vector.MATRIX_MAX_BYTES = saved if matrix else 0
        try:
            d = _decode([raw for raw, _ in cases.values()], SMALL_REFS, True)
        finally:
            _vector.MATRIX_MAX_BYTES = saved
        assert dict(zip(cases, d.handled.tolist(), strict=True)) == {
            k: ok for k, (_, ok) in cases.items()}, matrix
        assert d.values[SMALL_REFS[5]][0] == 2 and d.present[SMALL_REFS[5]][0]
        assert not d.present[SMALL_REFS[5]][~d.handled].any()


def test_ros1_refusals_at_each_limit() -> None:
    good = _small_ros1(1, 1.0, b"ok", [5], 2)
    long_count = bytearray(good)
    long_count[9 + 4 + 2 : 9 + 4 + 2 + 4] = struct.pack("<I", 2)
    cases = {
        "intact": (good, True),
        "empty string": (_small_ros1(1, 1.0, b"", [5], 2), True),
        "1 trailing byte": (good + b"\0", False),
        "truncated": (good[:-1], False),
        "count past the end": (bytes(long_count), False),
        "empty": (b"", False),
    }
    d = _decode([raw for raw, _ in cases.values()], SMALL_REFS, False)
    assert dict(zip(cases, d.handled.tolist(), strict=True)) == {
        k: ok for k, (_, ok) in cases.items()}
    assert d.values[SMALL_REFS[1]][:2].tolist() == [1.0, 1.0]


@pytest.mark.parametrize("cdr", [True, False])
def test_empty_messages_and_an_empty_batch(cdr: bool) -> None:
    d = _decode([b"", b""], SMALL_REFS, cdr)  # a one-byte buffer: nothing can be read
    assert d.handled.tolist() == [False, False]
    assert not any(d.present[r].any() for r in SMALL_REFS if r in d.present)
    d = _decode([], SMALL_REFS, cdr)
    assert d.handled.shape == (0,)
    assert all(d.values[r].shape == (0,) for r in d.values)


@pytest.mark.parametrize("cdr", [True, False])
def test_loop_limit_for_string_and_message_sequences(cdr: bool) -> None:
    """A sequence of strings / of messages of LOOP_LIMIT elements is decoded; one more element
    sends that message (only) to rosbags."""
    inner = T[INNER]

    def mix(n_names: int, n_inners: int) -> bytes:
        msg = T[MIX](u8=1, i64=2, label="", fixed=np.zeros(3, np.float32), tags=["", ""],
                     pair=[inner(a=0, b=0.0, id="", name=[]), inner(a=0, b=0.0, id="", name=[])],
                     seq=np.zeros(0, np.int32),
                     inners=[inner(a=i % 7, b=0.0, id="", name=[]) for i in range(n_inners)],
                     name=["n"] * n_names, position=np.zeros(0), flag=False, tail=3,
                     small=np.zeros(0, np.int8), js=_joints([], [], [], []))
        return bytes(TS.serialize_cdr(msg, MIX) if cdr else TS.serialize_ros1(msg, MIX))

    raws = [mix(LOOP_LIMIT, 2), mix(LOOP_LIMIT + 1, 2), mix(0, LOOP_LIMIT), mix(0, LOOP_LIMIT + 1)]
    refs = [FieldRef("t", "tail"), FieldRef("t", f"inners[{LOOP_LIMIT - 1}].a")]
    d = decode_columns(TS, MIX, _frames(raws), refs, cdr=cdr)
    assert d.handled.tolist() == [True, False, True, False]
    assert d.values[refs[0]][d.handled].tolist() == [3, 3]
    assert d.present[refs[1]].tolist() == [False, False, True, False]
    assert d.values[refs[1]][2] == (LOOP_LIMIT - 1) % 7


@pytest.mark.parametrize("cdr", [True, False])
def test_a_damaged_message_stays_unhandled_through_the_sequences(cdr: bool) -> None:
    """Messages that fail before the string / message sequences (a bad CDR encapsulation, a
    truncation) stay unhandled however many sequences follow; a batch of only damaged
    messages decodes nothing and raises nothing."""
    inner = T[INNER]
    msgs = [T[MIX](u8=k, i64=-k, label="ab", fixed=np.zeros(3, np.float32), tags=["x", "yz"],
                   pair=[inner(a=1, b=2.0, id="p", name=["l"]),
                         inner(a=3, b=4.0, id="q", name=[])],
                   seq=np.arange(k, dtype=np.int32),
                   inners=[inner(a=5, b=6.0, id="r", name=[])] * k,
                   name=["knee", "hip"][:k], position=np.arange(k, dtype=np.float64),
                   flag=True, tail=7 + k, small=np.zeros(0, np.int8),
                   js=_joints(["knee"], [1.5], ["hip"], [2.5])) for k in range(3)]
    raws = [bytes(TS.serialize_cdr(m, MIX) if cdr else TS.serialize_ros1(m, MIX)) for m in msgs]
    bad = [b"\x00\x00" + raws[1][2:] if cdr else raws[1][:5], raws[2][:-3]]
    refs = [FieldRef("t", "tail"), FieldRef("t", "inners[0].a"),
            FieldRef("t", "position", key="hip"), FieldRef("t", "js.sub.position", key="hip")]
    d = decode_columns(TS, MIX, _frames([raws[0], *bad, raws[2]]), refs, cdr=cdr)
    assert d.handled.tolist() == [True, False, False, True]
    assert d.values[refs[0]][[0, 3]].tolist() == [7, 9]
    assert d.present[refs[1]].tolist() == [False, False, False, True]
    assert d.present[refs[2]].tolist() == [False, False, False, True]
    assert d.values[refs[2]][3] == 1.0
    assert d.present[refs[3]].tolist() == [True, False, False, True]
    d = decode_columns(TS, MIX, _frames(bad), refs, cdr=cdr)
    assert d.handled.tolist() == [False, False]
    assert not any(p.any() for p in d.present.values())


# ------------------------------------------------------------------ the property
def _joints(n1: list[str], p1: list[float], n2: list[str], p2: list[float]) -> Any:
    sub = T[LEAF](name=n2, position=np.array(p2, dtype=np.float64))
    return T[JOINTS](name=n1, position=np.array(p1, dtype=np.float64), sub=sub)


TEXT = st.text(alphabet="abz_/", min_size=1, max_size=6)
NAMES = ["knee", "hip", "kn", "ankle", "keen", "hop"]  # names of one length: bytes compared
MIX_REFS = [FieldRef("t", f) for f in (
    "u8", "i64", "fixed[0]", "fixed[2]", "pair[0].a", "pair[1].b", "seq[0]", "seq[2]",
    "inners[0].a", "inners[1].b", "position[0]", "position[1]", "flag", "tail", "small[1]")]
KEY_REFS = [FieldRef("t", "position", key="knee"), FieldRef("t", "position", key="hip"),
            FieldRef("t", "seq", key="yz"), FieldRef("t", "small", key="knee"),
            FieldRef("t", "js.position", key="knee"), FieldRef("t", "js.sub.position", key="hip")]
KEY_LISTS = {KEY_REFS[2]: "tags"}


@st.composite
def mixes(draw: st.DrawFn) -> Any:
    inner = T[INNER]

    def inners(k: int) -> list[Any]:
        return [inner(a=draw(st.integers(-(2**15), 2**15 - 1)),
                      b=draw(st.floats(allow_nan=False)), id=draw(TEXT),
                      name=draw(st.lists(TEXT, max_size=2))) for _ in range(k)]

    js_names = st.lists(st.sampled_from(NAMES), max_size=3)
    js_values = st.lists(st.floats(allow_nan=False), max_size=3)
    return T[MIX](
        u8=draw(st.integers(0, 255)), i64=draw(st.integers(-(2**63), 2**63 - 1)),
        label=draw(st.text(alphabet="ab", max_size=9)),
        fixed=np.array(draw(st.lists(st.floats(allow_nan=False, width=32), min_size=3,
                                     max_size=3)), np.float32),
        tags=draw(st.lists(st.sampled_from(["x", "yz", ""]), min_size=2, max_size=2)),
        pair=inners(2),
        seq=np.array(draw(st.lists(st.integers(-(2**31), 2**31 - 1), max_size=4)), np.int32),
        inners=inners(draw(st.integers(0, 3))),
        name=draw(st.lists(st.sampled_from(NAMES), max_size=4)),
        position=np.array(draw(st.lists(st.floats(allow_nan=False), max_size=4))),
        flag=draw(st.booleans()), tail=draw(st.integers(0, 65535)),
        small=np.array(draw(st.lists(st.integers(-128, 127), max_size=3)), np.int8),
        js=_joints(draw(js_names), draw(js_values), draw(js_names), draw(js_values)),
    )


def _expected(msg: Any, ref: FieldRef) -> Any:
    """``ref`` of one deserialised message (None: the message does not have it)."""
    obj = msg
    try:
        for name, idxs in parse_path(ref.field):
            obj = getattr(obj, name)
            for i in idxs:
                obj = obj[i]
        if ref.key is not None:  # the key list: the chosen one, else ``name`` beside the array
            owner = msg
            for name, _ in parse_path(ref.field)[:-1]:
                owner = getattr(owner, name)
            names = list(getattr(msg if ref in KEY_LISTS else owner, KEY_LISTS.get(ref, "name")))
            obj = obj[names.index(ref.key)]
    except (IndexError, ValueError):
        return None
    return obj.item() if isinstance(obj, np.generic) else obj


@pytest.mark.parametrize("cdr", [True, False])
@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow],
          phases=[Phase.explicit, Phase.reuse, Phase.generate])  # no shrinking: fails fast
@given(data=st.data())
def test_every_field_kind_equals_the_message(cdr: bool, data: st.DataObject) -> None:
    msgs = data.draw(st.lists(mixes(), min_size=1, max_size=6))
    raws = [bytes(TS.serialize_cdr(m, MIX) if cdr else TS.serialize_ros1(m, MIX)) for m in msgs]
    frames = _frames(raws, data.draw(st.integers(0, 3)), data.draw(st.booleans()))
    saved = _vector.MATRIX_MAX_BYTES
    _vector.MATRIX_MAX_BYTES = saved if data.draw(st.booleans()) else 0
    try:
        d = decode_columns(TS, MIX, frames, MIX_REFS + KEY_REFS, cdr=cdr, key_lists=KEY_LISTS)
    finally:
        _vector.MATRIX_MAX_BYTES = saved
    assert d.handled.all()
    for k, raw in enumerate(raws):
        msg = TS.deserialize_cdr(raw, MIX) if cdr else TS.deserialize_ros1(raw, MIX)
        for ref in MIX_REFS + KEY_REFS:
            want = _expected(msg, ref)
            present = ref in d.present and bool(d.present[ref][k])
            assert present == (want is not None), (k, ref)
            if want is not None:
                assert d.values[ref][k].item() == want, (k, ref)
            else:  # read() gives 0 outside the rows it reads
                assert ref not in d.values or d.values[ref][k] == 0, (k, ref)
    # the identities a positional ref watches: the element's ``id``, entry 1 of ``name``
    ids = {m.pair[1].id for m in msgs}
    assert d.idents[("pair[1].b", "pair[1].id")] == ids
    inner_ids = {m.inners[1].id for m in msgs if len(m.inners) > 1}
    assert d.idents.get(("inners[1].b", "inners[1].id"), set()) == inner_ids
    entries = {m.name[1] for m in msgs if len(m.name) > 1}
    assert d.idents.get(("position[1]", "name#1"), set()) == entries
    assert ("position[0]", "name#1") not in d.idents
    assert {k: v for k, v in d.idents.items() if v} == _layout_idents(raws, cdr)


def _layout_idents(raws: list[bytes], cdr: bool) -> dict[tuple[str, str], set[str]]:
    """The identities the same-layout path collects, walking each message on its own (an
    element's string list, ``pair[1].name``, is watched as one byte range)."""
    from gaitdata.sources.ros._idents import identifying, listed, strings_in
    from gaitdata.sources.ros._layout import walk

    out: dict[tuple[str, str], set[str]] = {}
    for raw in raws:
        lay = walk(TS, MIX, raw, cdr=cdr)
        for ref in MIX_REFS:
            found = identifying(lay, ref, ref.field) + listed(lay, raw, ref, ref.field, cdr=cdr)
            for _r, spath, (start, end) in found:
                got = strings_in(raw, 1, len(raw), start, end, np.ones(1, dtype=bool))
                out.setdefault((ref.field, spath), set()).update(got)
    return {k: v for k, v in out.items() if v}


def test_vector_path_serves_plain_paths_only() -> None:
    assert vector_path(FieldRef("t", "pair[1].b")) == "pair[1].b"
    assert vector_path(FieldRef("t", "grid[1][2]")) == "grid[1][2]"  # indexes of one name
    assert vector_path(FieldRef("t", "position", key="knee")) == "position"
    assert vector_path(FieldRef("t", "position[01]")) is None  # not written canonically
    assert vector_path(FieldRef("t", "position[0]", key="knee")) is None
    assert vector_path(FieldRef("t", "transforms[child_frame_id=foot].transform.x")) is None


def test_a_key_list_at_the_end_of_the_buffer() -> None:
    """The key is the last bytes of the batch (the byte windows reach the buffer's end)."""
    for cdr in (True, False):
        msgs = [T[TAIL](position=np.array([1.0, 2.0]), name=["hip", "knee"]),
                T[TAIL](position=np.array([3.0]), name=["knee"])]
        raws = [bytes(TS.serialize_cdr(m, TAIL) if cdr else TS.serialize_ros1(m, TAIL))
                for m in msgs]
        ref = FieldRef("t", "position", key="knee")
        d = decode_columns(TS, TAIL, _frames(raws), [ref], cdr=cdr)
        assert d.handled.all() and d.values[ref].tolist() == [2.0, 3.0]


def test_a_message_without_fields() -> None:
    """rosbags gives a definition without fields one ``uint8`` member: CDR writes it (header and
    one byte, decoded here), ROS 1 writes no byte at all (left to rosbags, which reads b"")."""
    assert [f for f, _ in TS.get_msgdef(NOTHING).fields] == ["structure_needs_at_least_one_member"]
    d = decode_columns(TS, NOTHING, _frames([b"", b""]), [], cdr=False)
    assert d.handled.tolist() == [False, False]
    raw = bytes(TS.serialize_cdr(T[NOTHING](), NOTHING))
    assert raw == b"\x00\x01\x00\x00\x00"
    d = decode_columns(TS, NOTHING, _frames([raw, raw + b"\0" * 4, raw[:4]]), [], cdr=True)
    assert d.handled.tolist() == [True, False, False]


@pytest.mark.parametrize("cdr", [True, False])
def test_alignment_after_strings_and_nested_messages(cdr: bool) -> None:
    """A uint16 after a string / a fixed string array (CDR pads odd ends to 2) and after a
    nested message; values against the messages rosbags wrote."""
    inner = T[INNER]
    odd = [T[ODD](s="ab" * k, c=100 + k, t=["x" * k, "yz"[:k]], d=200 + k, u=["q"] * k,
                  e=400 + k) for k in range(4)]
    stamped = [T[STAMPED](inner=inner(a=k, b=0.5, id="i" * k, name=["n"] * k), after=300 + k)
               for k in range(4)]
    for msgtype, msgs, refs in ((ODD, odd, ["c", "d", "e"]),
                                (STAMPED, stamped, ["after", "inner.a"])):
        raws = [bytes(TS.serialize_cdr(m, msgtype) if cdr else TS.serialize_ros1(m, msgtype))
                for m in msgs]
        frefs = [FieldRef("t", f) for f in refs]
        d = decode_columns(TS, msgtype, _frames(raws, 1), frefs, cdr=cdr)
        assert d.handled.all(), msgtype
        for r in frefs:
            want = [_expected(m, r) for m in msgs]
            assert d.values[r].tolist() == want, (msgtype, r)


@pytest.mark.parametrize("cdr", [True, False])
def test_a_lone_name_string_names_entry_0(cdr: bool) -> None:
    """``name`` a single string beside ``position``: ``position[0]``'s element is named by it
    (a list of one), ``position[1]``'s by nothing."""
    msgs = [T[ONE](name=n, position=np.array([1.0, 2.0])) for n in ("knee", "hip", "knee")]
    raws = [bytes(TS.serialize_cdr(m, ONE) if cdr else TS.serialize_ros1(m, ONE)) for m in msgs]
    refs = [FieldRef("t", "position[0]"), FieldRef("t", "position[1]")]
    d = decode_columns(TS, ONE, _frames(raws, 2), refs, cdr=cdr)
    assert d.handled.all() and d.values[refs[1]].tolist() == [2.0, 2.0, 2.0]
    assert {k: v for k, v in d.idents.items() if v} == {("position[0]", "name#0"): {"knee", "hip"}}


def test_reads_past_a_buffer_shorter_than_the_value() -> None:
    """ROS 1 ``int64[] v`` with no element: 4 bytes in all; ``v[0]`` (8 bytes) is absent, the
    message handled, the column int64 zeros. A one-byte buffer holding a one-byte message."""
    ref = FieldRef("t", "v[0]")
    for matrix in (True, False):
        saved = _vector.MATRIX_MAX_BYTES
        _vector.MATRIX_MAX_BYTES = saved if matrix else 0
        try:
            d = decode_columns(TS, SEQ, _frames([struct.pack("<I", 0)]), [ref], cdr=False)
            one = decode_columns(TS, SMALL, _frames([b"\x07"]), [FieldRef("t", "a")], cdr=False)
        finally:
            _vector.MATRIX_MAX_BYTES = saved
        assert d.handled.tolist() == [True] and d.present[ref].tolist() == [False]
        assert d.values[ref].dtype == np.int64 and d.values[ref].tolist() == [0]
        assert one.handled.tolist() == [False]  # the rest of Small is missing
        assert one.values[FieldRef("t", "a")].tolist() == [7]


def test_refs_the_walk_cannot_serve() -> None:
    """A key ref whose name list the type lacks is absent (the refs after it still decoded); a
    ref the vector decoder does not serve is refused with its name."""
    raws = [_small_cdr(1, 2.0, b"s", [3, 4], 5)]
    refs = [FieldRef("t", "v", key="knee"), FieldRef("t", "c")]  # Small has no ``name`` list
    d = decode_columns(TS, SMALL, _frames(raws), refs, cdr=True)
    assert d.handled.tolist() == [True]
    assert refs[0] not in d.present and d.values[refs[1]].tolist() == [5]
    bad = FieldRef("t", "v[01]")
    with pytest.raises(ValueError, match=r"v\[01\].*: not served by the vector decoder"):
        decode_columns(TS, SMALL, _frames(raws), [bad], cdr=True)


def test_a_sequence_longer_than_its_bytes_is_refused() -> None:
    """CDR ``int64[] v`` claiming 2 elements with bytes for 1: the walk ends past the message
    (no element read beyond it), so the message is left to rosbags; ROS 1 the same."""
    one = struct.pack("<Iq", 2, 7)
    cdr = b"\x00\x01\x00\x00" + struct.pack("<I", 2) + b"\0" * 4 + struct.pack("<q", 7)
    ref = FieldRef("t", "v[0]")
    assert decode_columns(TS, SEQ, _frames([cdr]), [ref], cdr=True).handled.tolist() == [False]
    assert decode_columns(TS, SEQ, _frames([one]), [ref], cdr=False).handled.tolist() == [False]
    good = b"\x00\x01\x00\x00" + struct.pack("<I", 1) + b"\0" * 4 + struct.pack("<q", 7)
    d = decode_columns(TS, SEQ, _frames([good]), [ref], cdr=True)
    assert d.handled.tolist() == [True] and d.values[ref].tolist() == [7]


def test_an_empty_key_matches_an_empty_name() -> None:
    msgs = [T[LEAF](name=["", "knee"], position=np.array([1.0, 2.0])),
            T[LEAF](name=["knee"], position=np.array([3.0]))]
    raws = [bytes(TS.serialize_cdr(m, LEAF)) for m in msgs]
    ref = FieldRef("t", "position", key="")
    d = decode_columns(TS, LEAF, _frames(raws), [ref], cdr=True)
    assert d.present[ref].tolist() == [True, False] and d.values[ref][0] == 1.0


def test_a_big_endian_message_stays_refused_whatever_follows() -> None:
    """A big-endian CDR message (otherwise well formed: the bytes of a little-endian one) of a
    fixed layout, an empty sequence, an empty string list or an empty string: refused at the
    encapsulation, and no later check (whose reads give 0 for it) lets it back in."""
    cases: dict[str, dict[str, Any]] = {
        "test_msgs/msg/Fixed": {"x": 1.5, "y": 2}, SEQ: {"v": np.zeros(0, np.int64)},
        "test_msgs/msg/Names": {"names": []}, "test_msgs/msg/Str": {"s": ""}}
    for msgtype, fields in cases.items():
        raw = bytes(TS.serialize_cdr(T[msgtype](**fields), msgtype))
        d = decode_columns(TS, msgtype, _frames([raw, b"\x00\x00" + raw[2:]]), [], cdr=True)
        assert d.handled.tolist() == [True, False], msgtype
