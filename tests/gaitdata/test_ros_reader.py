"""The ROS / MCAP reader on generated bags with known analytic signals (all formats), mapping
validation, custom definitions, plain MCAP encodings, bad input and salvage."""

from __future__ import annotations

import json
import shutil
import sqlite3
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from bagfactory import HEADER_LAG_NS, JOINTS, T0_NS, TOPICS, log_times, signal, write_bag

from gaitdata.errors import MappingError, SourceError
from gaitdata.recording import FieldRef
from gaitdata.sources import open_reader
from gaitdata.sources.ros import _limits as ros_limits
from gaitdata.sources.ros import _raw as ros_raw

JS, LOAD, IMU, IMP = (TOPICS[k].name for k in ("joint", "wrench", "imu", "impedance"))
KEY_OF = {TOPICS[k].name: k for k in TOPICS}

REFS = [
    FieldRef(JS, "position", key="knee"),
    FieldRef(JS, "velocity", key="hip"),
    FieldRef(JS, "effort[3]"),
    FieldRef(LOAD, "wrench.force.z"),
    FieldRef(LOAD, "wrench.torque.x"),
    FieldRef(IMU, "angular_velocity.y"),
    FieldRef(IMU, "linear_acceleration.z"),
    FieldRef(IMU, "orientation.w"),
    FieldRef(IMP, "data[0]"),
    FieldRef(IMP, "data[2]"),
]
FORMATS = [("ros1", None), ("ros1", "lz4"), ("ros1", "bz2"), ("sqlite3", None), ("mcap", None)]


def _bag(tmp_path: Path, fmt: str, compression: str | None = None, **kw: Any) -> Path:
    name = f"log_{fmt}_{compression}.bag" if fmt == "ros1" else f"log_{fmt}"
    return write_bag(tmp_path / name, fmt, compression=compression, **kw)


def _expected_field(ref: FieldRef) -> str:
    if ref.key is None:
        return ref.field
    return f"{ref.field}[{JOINTS.index(ref.key)}]"


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[str, str | None], Path]:
    d = tmp_path_factory.mktemp("bags")
    return {(f, c): _bag(d, f, c, duration_s=0.25) for f, c in FORMATS}


@pytest.mark.parametrize(("fmt", "compression"), FORMATS)
def test_values_match_the_analytic_signals(
    bags: dict[tuple[str, str | None], Path], fmt: str, compression: str | None
) -> None:
    reader = open_reader(bags[fmt, compression])
    rec = reader.read(REFS)
    reader.close()
    assert set(rec.series) == set(REFS)
    assert rec.format == {"ros1": "ros1", "sqlite3": "ros2", "mcap": "ros2"}[fmt]
    for ref in REFS:
        s = rec.series[ref]
        key = KEY_OF[ref.topic]
        np.testing.assert_array_equal(s.t_log_ns, log_times(TOPICS[key].rate_hz, 0.25))
        t_s = (s.t_log_ns - T0_NS) * 1e-9
        np.testing.assert_array_equal(s.values, signal(key, _expected_field(ref), t_s))  # exact
        assert s.values.dtype == np.float64
        if key == "impedance":
            assert s.t_header_ns is None  # Float64MultiArray has no header
        else:
            assert s.t_header_ns is not None
            np.testing.assert_array_equal(s.t_log_ns - s.t_header_ns, HEADER_LAG_NS)


def test_ros1_and_ros2_give_identical_series(bags: dict[tuple[str, str | None], Path]) -> None:
    recs = [
        open_reader(bags[f]).read(REFS)
        for f in [("ros1", None), ("sqlite3", None), ("mcap", None), ("ros1", "lz4")]
    ]
    for other in recs[1:]:
        for ref in REFS:
            a, b = recs[0].series[ref], other.series[ref]
            np.testing.assert_array_equal(a.t_log_ns, b.t_log_ns)
            np.testing.assert_array_equal(a.values, b.values)
            if a.t_header_ns is None:
                assert b.t_header_ns is None
            else:
                np.testing.assert_array_equal(a.t_header_ns, b.t_header_ns)


@pytest.mark.parametrize("fmt", ["ros1", "sqlite3"])
def test_columnar_equals_per_message_deserialisation(
    bags: dict[tuple[str, str | None], Path], fmt: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = bags[fmt, None]
    fast = open_reader(path).read(REFS)
    monkeypatch.setattr(ros_limits, "MAX_LAYOUTS", 0)  # nothing columnar: rosbags for every message
    slow = open_reader(path).read(REFS)
    for ref in REFS:
        np.testing.assert_array_equal(fast.series[ref].values, slow.series[ref].values)
        np.testing.assert_array_equal(fast.series[ref].t_log_ns, slow.series[ref].t_log_ns)
        assert fast.series[ref].values.dtype == slow.series[ref].values.dtype


def test_changing_name_lists_use_several_layouts(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """JointState whose joint list changes mid-recording: the key follows the name per message."""
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    path = tmp_path / "changing"
    with Writer(path, version=9) as w:
        conn = w.add_connection("/js", "sensor_msgs/msg/JointState", typestore=ts)
        for i in range(30):
            names = (
                ["knee", "ankle"]
                if i < 10
                else (["ankle", "knee", "hip"] if i < 20 else ["hip", "ankle"])
            )
            pos = np.array([float(j) + 10 * (nm == "knee") + i for j, nm in enumerate(names)])
            stamp = T["builtin_interfaces/msg/Time"](sec=i, nanosec=0)
            msg = T["sensor_msgs/msg/JointState"](
                header=T["std_msgs/msg/Header"](stamp=stamp, frame_id="f" * (i % 3)),
                name=names,
                position=pos,
                velocity=pos,
                effort=np.zeros(0),
            )
            w.write(conn, 1_000 + i, bytes(ts.serialize_cdr(msg, msg.__msgtype__)))
    ref = FieldRef("/js", "position", key="knee")
    rec = open_reader(path).read([ref])
    s = rec.series[ref]
    assert len(s.values) == 20  # messages 20..29 have no "knee"
    assert any("10 of 30 messages lack it" in w for w in rec.warnings)
    idx = np.r_[0:10, 10:20]
    expect = np.where(idx < 10, 10.0 + idx, 11.0 + idx)
    np.testing.assert_array_equal(s.values, expect)
    np.testing.assert_array_equal(s.t_header_ns, idx * 1_000_000_000)
    monkeypatch.setattr(ros_limits, "MAX_LAYOUTS", 0)
    slow = open_reader(path).read([ref]).series[ref]
    np.testing.assert_array_equal(slow.values, s.values)


def test_read_none_reads_every_numeric_field(bags: dict[tuple[str, str | None], Path]) -> None:
    rec = open_reader(bags["mcap", None]).read(None)
    names = {(r.topic, r.field) for r in rec.series}
    assert {(JS, f"position[{j}]") for j in range(4)} <= names
    assert (LOAD, "wrench.force.z") in names and (IMP, "data[2]") in names
    assert (IMU, "orientation_covariance[8]") in names and (JS, "header.stamp.sec") in names
    s = rec.series[FieldRef(LOAD, "wrench.force.z")]
    t_s = (s.t_log_ns - T0_NS) * 1e-9
    np.testing.assert_array_equal(s.values, signal("wrench", "wrench.force.z", t_s))
    assert rec.series[FieldRef(JS, "header.stamp.sec")].values.dtype == np.int32


def test_inspect_shows_what_a_mapping_needs(bags: dict[tuple[str, str | None], Path]) -> None:
    ins = open_reader(bags["ros1", None]).inspect()
    by = {s.name: s for s in ins.streams}
    assert set(by) == {JS, LOAD, IMU, IMP}
    assert [by[t].count for t in (JS, LOAD, IMU, IMP)] == [125, 250, 100, 25]
    assert by[LOAD].rate_hz == pytest.approx(1000.0, rel=1e-6)
    assert by[JS].type == "sensor_msgs/msg/JointState"
    assert "wrench.force.z" in by[LOAD].fields and "position[i]" in by[JS].fields
    assert (
        by[IMU].fields.count("orientation_covariance[0..8]") == 0
    )  # 9 elements are listed one by one
    assert "orientation_covariance[8]" in by[IMU].fields
    assert any("['knee', 'ankle', 'hip', 'toe']" in n and 'key = "knee"' in n for n in by[JS].notes)
    assert any("median +0.001000 s" in n for n in by[LOAD].notes)
    assert by[JS].start_ns == T0_NS and by[LOAD].end_ns == T0_NS + 249_000_000


def test_bad_mapping_reports_every_problem_at_once(
    bags: dict[tuple[str, str | None], Path],
) -> None:
    refs = [
        FieldRef("/nope", "x"),
        FieldRef(LOAD, "wrench.force.w"),
        FieldRef(JS, "position", key="elbow"),
        FieldRef(JS, "position"),
        FieldRef(IMP, "data[0].x"),
        FieldRef(IMU, "orientation_covariance[9]"),
        FieldRef(JS, "position[0]"),  # fine
    ]
    with pytest.raises(MappingError) as info:
        open_reader(bags["sqlite3", None]).read(refs)
    p = info.value.problems
    assert len(p) == 6
    assert "unknown topic '/nope'" in p[0] and "/knee/joint_states" in p[0] and "/load_cell" in p[0]
    assert "no field 'w'" in p[1] and "wrench.force.z" in p[1]
    assert "key 'elbow' is not in the message's name list ['knee', 'ankle', 'hip', 'toe']" in p[5]
    assert any("add an index" in x for x in p) and any("out of range" in x for x in p)
    assert any("not a message" in x for x in p)


def test_custom_types_from_msg_dir(tmp_path: Path, bags_dir: Path) -> None:
    """A ROS 2 bag of unitree_go/msg/IMUState without embedded definitions needs --msg-dir."""
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    from gaitdata.sources.ros._types import load_msg_dir

    msg_dir = bags_dir / "unitree_go" / "msg"
    custom = load_msg_dir(msg_dir)
    assert len(custom) == 23 and "unitree_go/msg/LowState" in custom
    ts = get_typestore(Stores.ROS2_HUMBLE)
    ts.register(custom)
    path = tmp_path / "go"
    with Writer(path, version=9) as w:
        conn = w.add_connection("/imu", "unitree_go/msg/IMUState", typestore=ts)
        for i in range(5):
            msg = ts.types["unitree_go/msg/IMUState"](
                quaternion=np.array([1, 0, 0, 0], np.float32),
                gyroscope=np.array([i, 2 * i, 3], np.float32),
                accelerometer=np.zeros(3, np.float32),
                rpy=np.zeros(3, np.float32),
                temperature=40 + i,
            )
            w.write(conn, 10 + i, bytes(ts.serialize_cdr(msg, msg.__msgtype__)))
    db = next(path.glob("*.db3"))
    con = sqlite3.connect(db)
    con.execute("DELETE FROM message_definitions")
    con.commit()
    con.close()
    refs = [FieldRef("/imu", "gyroscope[1]"), FieldRef("/imu", "temperature")]
    with pytest.raises(SourceError, match=r"no definition of unitree_go/msg/IMUState.*--msg-dir"):
        open_reader(path).read(refs)
    rec = open_reader(path, msg_dir=msg_dir).read(refs)
    np.testing.assert_array_equal(rec.series[refs[0]].values, np.arange(5, dtype=np.float32) * 2)
    assert rec.series[refs[0]].values.dtype == np.float32
    np.testing.assert_array_equal(rec.series[refs[1]].values, np.arange(40, 45, dtype=np.int8))
    with pytest.raises(SourceError, match="does not exist"):
        open_reader(path, msg_dir=tmp_path / "missing")


def _plain_mcap(
    path: Path, encoding: str, n: int = 20, chunk_size: int = 1024 * 1024, compression: str = "zstd"
) -> Path:
    from mcap.writer import CompressionType, Writer
    from rosbags.typesys import Stores, get_typestore

    with path.open("wb") as fh:
        w = Writer(fh, chunk_size=chunk_size, compression=CompressionType[compression.upper()])
        w.start(profile={"json": "", "ros1": "ros1", "cdr": "ros2"}[encoding], library="test")
        ros1 = encoding == "ros1"
        ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
        if encoding == "json":
            sid = w.register_schema("Wrench", "jsonschema", b'{"type": "object"}')
            cid = w.register_channel("/load", "json", sid)
        else:
            text = ts.generate_msgdef(
                "geometry_msgs/msg/WrenchStamped", ros_version=1 if ros1 else 2
            )[0]
            sid = w.register_schema(
                "geometry_msgs/msg/WrenchStamped", "ros1msg" if ros1 else "ros2msg", text.encode()
            )
            cid = w.register_channel("/load", encoding, sid)
        for i in range(n):
            t = 1_000_000_000 + i * 10_000_000
            if encoding == "json":
                data = json.dumps(
                    {"wrench": {"force": {"z": 2.5 * i, "x": i}}, "ok": i % 2 == 0, "v": [i, -i]}
                ).encode()
            else:
                T = ts.types
                V = T["geometry_msgs/msg/Vector3"]
                seq = {"seq": i} if ros1 else {}
                hdr = T["std_msgs/msg/Header"](
                    stamp=T["builtin_interfaces/msg/Time"](sec=1, nanosec=i * 10_000_000),
                    frame_id="lc",
                    **seq,
                )
                msg = T["geometry_msgs/msg/WrenchStamped"](
                    header=hdr,
                    wrench=T["geometry_msgs/msg/Wrench"](
                        force=V(x=0.0, y=0.0, z=2.5 * i), torque=V(x=0.0, y=0.0, z=0.0)
                    ),
                )
                data = bytes(
                    ts.serialize_ros1(msg, msg.__msgtype__)
                    if ros1
                    else ts.serialize_cdr(msg, msg.__msgtype__)
                )
            w.add_message(cid, log_time=t, data=data, publish_time=t)
        w.finish()  # type: ignore[no-untyped-call]
    return path


def test_plain_mcap_ros1msg_encoding(tmp_path: Path) -> None:
    path = _plain_mcap(tmp_path / "ros1.mcap", "ros1")
    reader = open_reader(path)
    ins = reader.inspect()
    assert (
        ins.format == "mcap"
        and ins.streams[0].count == 20
        and "wrench.force.z" in ins.streams[0].fields
    )
    ref = FieldRef("/load", "wrench.force.z")
    s = reader.read([ref]).series[ref]
    np.testing.assert_array_equal(s.values, 2.5 * np.arange(20))
    np.testing.assert_array_equal(s.t_header_ns, s.t_log_ns)


def test_plain_mcap_json_encoding(tmp_path: Path) -> None:
    path = _plain_mcap(tmp_path / "j.mcap", "json")
    reader = open_reader(path)
    assert set(reader.inspect().streams[0].fields) == {
        "wrench.force.z",
        "wrench.force.x",
        "ok",
        "v[0]",
        "v[1]",
    }
    refs = [FieldRef("/load", "wrench.force.z"), FieldRef("/load", "ok"), FieldRef("/load", "v[1]")]
    rec = reader.read(refs)
    np.testing.assert_array_equal(rec.series[refs[0]].values, 2.5 * np.arange(20))
    np.testing.assert_array_equal(rec.series[refs[1]].values, np.arange(20) % 2 == 0)
    np.testing.assert_array_equal(rec.series[refs[2]].values, -np.arange(20))
    assert rec.series[refs[0]].t_header_ns is None
    with pytest.raises(MappingError, match=r"/load:wrench\.torque.*fields: wrench\.force\.z"):
        reader.read([FieldRef("/load", "wrench.torque")])


def test_truncated_mcap_fails_cleanly_or_is_salvaged(tmp_path: Path) -> None:
    full = _plain_mcap(tmp_path / "full.mcap", "ros1", n=200, chunk_size=2000)
    cut = tmp_path / "cut.mcap"
    data = full.read_bytes()
    cut.write_bytes(data[: len(data) * 2 // 3])
    ref = FieldRef("/load", "wrench.force.z")
    with pytest.raises(SourceError, match=r"cut.mcap: cannot read MCAP .*--salvage") as info:
        open_reader(cut).read([ref])
    assert len(info.value.problems) == 1
    rec = open_reader(cut).read([ref], salvage=True)
    values = rec.series[ref].values
    assert 50 < len(values) < 200
    np.testing.assert_array_equal(values, 2.5 * np.arange(len(values)))  # complete chunks, in order
    assert any("salvaged" in w and "lost" in w for w in rec.warnings)


def test_truncated_ros2_mcap_salvaged(tmp_path: Path) -> None:
    full = _plain_mcap(tmp_path / "full.mcap", "cdr", n=300, chunk_size=3000)
    assert open_reader(full).inspect().streams[0].count == 300  # intact: read through rosbags
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(full.read_bytes()[: full.stat().st_size // 2])
    ref = FieldRef("/load", "wrench.force.z")
    with pytest.raises(SourceError, match="salvage"):
        open_reader(cut).read([ref])
    with pytest.raises(SourceError, match="salvage"):
        open_reader(cut).inspect()
    s = open_reader(cut).read([ref], salvage=True).series[ref]
    assert 50 < len(s.values) < 300
    np.testing.assert_array_equal(s.values, 2.5 * np.arange(len(s.values)))
    np.testing.assert_array_equal(s.t_header_ns, s.t_log_ns)
    # a cut inside the first chunk leaves nothing to salvage: an error, not an empty success
    head = tmp_path / "head.mcap"
    head.write_bytes(full.read_bytes()[:200])
    with pytest.raises(SourceError, match="nothing could be salvaged"):
        open_reader(head).read([ref], salvage=True)


def test_crashed_sqlite_recording_salvaged(tmp_path: Path) -> None:
    """A recorder that died: no metadata.yaml, committed rows still in the -wal file."""
    bag = _bag(tmp_path, "sqlite3", duration_s=0.1, keys=("wrench",))
    db = next(bag.glob("*.db3"))
    crashed = tmp_path / "crashed"
    crashed.mkdir()
    con = sqlite3.connect(db)
    con.execute("PRAGMA journal_mode=WAL")
    con.execute("PRAGMA wal_autocheckpoint=0")
    rows = con.execute(
        "SELECT topic_id, timestamp, data FROM messages ORDER BY timestamp"
    ).fetchall()
    for k, (tid, t, raw) in enumerate(rows):  # 100 more messages, committed only to the WAL
        con.execute(
            "INSERT INTO messages (topic_id, timestamp, data) VALUES (?, ?, ?)",
            (tid, t + 100_000_000, raw),
        )
        if k % 10 == 9:
            con.commit()
    shutil.copyfile(db, crashed / db.name)
    shutil.copyfile(db.with_name(db.name + "-wal"), crashed / (db.name + "-wal"))
    con.close()
    ref = FieldRef(LOAD, "wrench.force.z")
    with pytest.raises(SourceError, match=r"not closed cleanly.*--salvage"):
        open_reader(crashed).read([ref])
    rec = open_reader(crashed).read([ref], salvage=True)
    assert len(rec.series[ref].values) == 200
    assert any(
        "recovered from the write-ahead log" in w and "(100 recovered" in w for w in rec.warnings
    )


def test_truncated_and_garbage_files_fail_with_one_line(tmp_path: Path) -> None:
    bag = _bag(tmp_path, "ros1", duration_s=0.2)
    cut = tmp_path / "cut.bag"
    cut.write_bytes(bag.read_bytes()[: bag.stat().st_size // 2])
    garbage = tmp_path / "garbage.db3"
    garbage.write_bytes(b"this is not a database" * 100)
    for p in (cut, garbage):
        with pytest.raises(SourceError) as info:
            open_reader(p).read([FieldRef(LOAD, "wrench.force.z")])
        assert len(info.value.problems) == 1 and str(p) in str(info.value)
        assert "\n" not in str(info.value)


def test_folder_metadata_claiming_more_than_the_storage(tmp_path: Path) -> None:
    bag = _bag(tmp_path, "sqlite3", duration_s=0.1, keys=("wrench",))
    meta = bag / "metadata.yaml"
    meta.write_text(
        meta.read_text().replace("\n  message_count: 100\n", "\n  message_count: 180\n", 1)
    )
    ins = open_reader(bag).inspect()
    assert any("claims 180 messages, the storage files hold 100" in n for n in ins.notes)
    ref = FieldRef(LOAD, "wrench.force.z")
    assert len(open_reader(bag).read([ref]).series[ref].values) == 100


def test_mapping_is_checked_before_any_message_is_read(
    bags: dict[tuple[str, str | None], Path], monkeypatch: pytest.MonkeyPatch
) -> None:
    def no_reading(*_a: object, **_k: object) -> None:
        raise AssertionError("messages were read before the mapping was validated")

    monkeypatch.setattr(ros_raw, "batches", no_reading)
    monkeypatch.setattr(ros_raw, "collect", no_reading)
    with pytest.raises(MappingError) as info:
        open_reader(bags["mcap", None]).read([FieldRef(LOAD, "wrench.force"), FieldRef("/x", "y")])
    assert len(info.value.problems) == 2


def test_ros1_and_ros2_ingest_to_identical_datasets(
    bags: dict[tuple[str, str | None], Path], tmp_path: Path
) -> None:
    from gaitdata.pipeline import ingest

    mapping = {
        "fps": 100,
        "task": "walk",
        "features": {
            "observation.state": {
                "knee": {"topic": JS, "field": "position", "key": "knee", "unit": "rad"},
                "load_z": {"topic": LOAD, "field": "wrench.force.z", "unit": "N"},
            },
            "action": {"k": {"topic": IMP, "field": "data[0]", "interp": "hold"}},
        },
    }
    frames = []
    for i, key in enumerate([("ros1", None), ("sqlite3", None), ("mcap", None)]):
        ds = ingest([bags[key]], mapping=mapping, out=tmp_path / f"ds{i}", progress=False)
        frames.append(ds.frames(columns=["observation.state", "action", "timestamp"]))
    assert len(frames[0]) > 10
    for other in frames[1:]:
        assert frames[0].equals(other)


@pytest.mark.parametrize("fmt", ["ros1", "sqlite3", "mcap"])
def test_small_batches_give_the_same_series(
    bags: dict[tuple[str, str | None], Path], fmt: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Decoding in pieces (bounded memory) changes nothing, for mapped fields and read(None)."""
    whole = open_reader(bags[fmt, None]).read(REFS)
    every = open_reader(bags[fmt, None]).read(None)
    monkeypatch.setattr(ros_limits, "BATCH", 7)
    pieces = open_reader(bags[fmt, None]).read(REFS)
    every_pieces = open_reader(bags[fmt, None]).read(None)
    assert set(every.series) == set(every_pieces.series)
    for a, b in [(whole, pieces), (every, every_pieces)]:
        for ref, s in a.series.items():
            np.testing.assert_array_equal(s.values, b.series[ref].values)
            np.testing.assert_array_equal(s.t_log_ns, b.series[ref].t_log_ns)
            if s.t_header_ns is not None:
                np.testing.assert_array_equal(s.t_header_ns, b.series[ref].t_header_ns)


@pytest.mark.parametrize(
    ("fmt", "mode"), [("sqlite3", "file"), ("sqlite3", "message"), ("mcap", "file")]
)
def test_zstd_compressed_ros2_bags(tmp_path: Path, fmt: str, mode: str) -> None:
    bag = write_bag(tmp_path / "z", fmt, duration_s=0.1, compression=mode)
    ref = FieldRef(JS, "position", key="toe")
    s = open_reader(bag).read([ref]).series[ref]
    np.testing.assert_array_equal(s.t_log_ns, log_times(500.0, 0.1))
    np.testing.assert_array_equal(
        s.values, signal("joint", "position[3]", (s.t_log_ns - T0_NS) * 1e-9)
    )


@pytest.mark.parametrize("compression", [None, "lz4", "bz2"])
def test_ros1_bag_of_many_chunks(
    bags: dict[tuple[str, str | None], Path], tmp_path: Path, compression: str | None
) -> None:
    """The chunk-level ROS 1 path (index offsets into decompressed chunks) over ~40 chunks."""
    path = write_bag(
        tmp_path / "many.bag", "ros1", duration_s=0.25, compression=compression, chunk_bytes=2000
    )
    from rosbags.rosbag1 import Reader

    with Reader(path) as r:
        assert len(r.chunks) > 20
    got = open_reader(path).read(REFS)
    ref_rec = open_reader(bags["sqlite3", None]).read(REFS)
    for ref in REFS:
        np.testing.assert_array_equal(got.series[ref].values, ref_rec.series[ref].values)
        np.testing.assert_array_equal(got.series[ref].t_log_ns, ref_rec.series[ref].t_log_ns)


@pytest.mark.parametrize(
    ("fmt", "compression"),
    [
        ("ros1", "lz4"),
        ("ros1", "bz2"),
        ("sqlite3", None),
        ("mcap", None),
        ("mcap", "file"),
        ("sqlite3", "message"),
    ],
)
def test_damaged_bytes_never_crash(tmp_path: Path, fmt: str, compression: str | None) -> None:
    """Random byte damage anywhere: a SourceError/MappingError naming the file, or a clean read
    whose values are the written ones or what an independent reader decodes — never a crash."""
    import random

    name = "d.bag" if fmt == "ros1" else "d"
    bag = write_bag(tmp_path / name, fmt, duration_s=0.2, compression=compression, chunk_bytes=2000)
    target = bag if bag.is_file() else next(p for p in bag.iterdir() if p.name != "metadata.yaml")
    original = target.read_bytes()
    rng = random.Random(f"{fmt}{compression}7")
    refs = [FieldRef(LOAD, "wrench.force.z"), FieldRef(JS, "position", key="knee")]
    outcomes = {"ok": 0, "error": 0}
    for _ in range(12):
        data = bytearray(original)
        at, width = rng.randrange(len(data)), rng.choice([1, 8, 200])
        data[at : at + width] = bytes(rng.randrange(256) for _ in data[at : at + width])
        target.write_bytes(bytes(data))
        try:
            rec = open_reader(bag).read(refs)
        except (SourceError, MappingError) as err:
            assert all(str(bag) in p or str(target) in p for p in err.problems)
            outcomes["error"] += 1
            continue
        # a clean read of a damaged file: every value is the analytic one, or (damage inside a
        # payload: the file says another number) the one rosbags decodes at the same time
        outcomes["ok"] += 1
        independent: dict[str, dict[int, float]] | None = None
        for ref, (key, field) in zip(refs, [("wrench", "wrench.force.z"),
                                            ("joint", "position[0]")], strict=True):
            ser = rec.series[ref]
            want = signal(key, field, (ser.t_log_ns - T0_NS) * 1e-9)
            off = np.flatnonzero(ser.values != want)
            if off.size == 0:
                continue
            independent = independent or _rosbags_values(bag)
            assert independent is not None, (
                f"{ref}: {off.size} value(s) differ from the written ones and rosbags cannot "
                "read the damaged file to confirm them")
            theirs = independent[ref.topic]
            for i in off:
                t = int(ser.t_log_ns[i])
                assert t in theirs and (theirs[t] == ser.values[i] or (
                    np.isnan(theirs[t]) and np.isnan(ser.values[i]))), (ref, t, ser.values[i])
    assert sum(outcomes.values()) == 12


def _rosbags_values(bag: Path) -> dict[str, dict[int, float]] | None:
    """Log time -> load force z and knee position, as rosbags decodes the (damaged) bag."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    out: dict[str, dict[int, float]] = {LOAD: {}, JS: {}}
    try:
        with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as r:
            for conn, t, raw in r.messages():
                if conn.topic not in out:
                    continue
                msg = r.deserialize(raw, conn.msgtype)
                out[conn.topic][t] = (float(msg.wrench.force.z) if conn.topic == LOAD
                                      else float(msg.position[list(msg.name).index("knee")]))
    except Exception:  # rosbags gives up on this damage
        return None
    return out


@pytest.mark.parametrize("compression", ["none", "lz4", "zstd"])
def test_mcap_chunk_compressions(tmp_path: Path, compression: str) -> None:
    path = _plain_mcap(tmp_path / "c.mcap", "cdr", n=300, chunk_size=2000, compression=compression)
    ref = FieldRef("/load", "wrench.force.z")
    s = open_reader(path).read([ref]).series[ref]
    np.testing.assert_array_equal(s.values, 2.5 * np.arange(300))
    np.testing.assert_array_equal(s.t_log_ns, 1_000_000_000 + np.arange(300) * 10_000_000)


@pytest.mark.parametrize("fmt", ["sqlite3", "mcap", "ros1"])
def test_out_of_order_and_duplicate_times_are_sorted_stably(tmp_path: Path, fmt: str) -> None:
    from rosbags.typesys import Stores, get_typestore

    ros1 = fmt == "ros1"
    ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    stamps = [30, 10, 20, 20, 5, 20]
    if ros1:
        from rosbags.rosbag1 import Writer as W1

        w: Any = W1(tmp_path / "o.bag")
    else:
        from rosbags.rosbag2 import StoragePlugin
        from rosbags.rosbag2 import Writer as W2

        plugin = StoragePlugin.MCAP if fmt == "mcap" else StoragePlugin.SQLITE3
        w = W2(tmp_path / "o", version=9, storage_plugin=plugin)
    with w:
        conn = w.add_connection("/f", "std_msgs/msg/Float64", typestore=ts)
        for i, t in enumerate(stamps):
            msg = ts.types["std_msgs/msg/Float64"](data=float(i))
            raw = (
                ts.serialize_ros1(msg, msg.__msgtype__)
                if ros1
                else ts.serialize_cdr(msg, msg.__msgtype__)
            )
            w.write(conn, t, bytes(raw))
    ref = FieldRef("/f", "data")
    s = open_reader(tmp_path / ("o.bag" if ros1 else "o")).read([ref]).series[ref]
    assert s.t_log_ns.tolist() == [5, 10, 20, 20, 20, 30]
    assert s.values.tolist() == [4.0, 1.0, 2.0, 3.0, 5.0, 0.0]  # duplicates keep file order
