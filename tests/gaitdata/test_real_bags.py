"""Every file in ../shared/data/bags: read right (known counts, values) or fail cleanly."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader as Rosbag2Reader

from gaitdata.errors import MappingError, SourceError
from gaitdata.recording import FieldRef, Inspection
from gaitdata.sources import open_reader

REPO = Path(__file__).resolve().parents[2]


def _inspect(path: Path) -> Inspection:
    reader = open_reader(path)
    try:
        return reader.inspect()
    finally:
        reader.close()


def _counts(ins: Inspection) -> dict[str, int]:
    return {s.name: s.count for s in ins.streams}


def _notes(ins: Inspection, topic: str) -> str:
    return " | ".join(next(s for s in ins.streams if s.name == topic).notes)


def _one_line(err: pytest.ExceptionInfo[SourceError], path: Path, what: str) -> None:
    assert len(err.value.problems) == 1
    assert "\n" not in str(err.value)
    assert str(path) in str(err.value) and what in str(err.value)


# ----------------------------------------------------------------------------- ROS 1


@pytest.mark.parametrize("name", ["rosbagjs__example.bag", "rosbagjs__example-lz4.bag"])
def test_turtlesim_session(bags_dir: Path, name: str) -> None:
    path = bags_dir / name
    ins = _inspect(path)
    assert ins.format == "ros1"
    counts = _counts(ins)
    assert sum(counts.values()) == 8647
    assert (
        counts["/turtle1/pose"] == 1344
        and counts["/turtle1/cmd_vel"] == 357
        and counts["/tf"] == 2688
    )
    pose = next(s for s in ins.streams if s.name == "/turtle1/pose")
    assert pose.type == "turtlesim/msg/Pose" and pose.fields == [
        "x",
        "y",
        "theta",
        "linear_velocity",
        "angular_velocity",
    ]
    assert pose.rate_hz == pytest.approx(62.5, rel=1e-3)
    refs = [
        FieldRef("/turtle1/pose", "x"),
        FieldRef("/turtle1/cmd_vel", "angular.z"),
        FieldRef("/tf", "transforms[0].transform.translation.x"),
    ]
    rec = open_reader(path).read(refs)
    # known answers from rosbags' own deserialisation of the same file
    with AnyReader([path]) as reader:
        want: dict[str, list[float]] = {r.topic: [] for r in refs}
        times: dict[str, list[int]] = {r.topic: [] for r in refs}
        for conn, t, raw in reader.messages([c for c in reader.connections if c.topic in want]):
            msg = reader.deserialize(raw, conn.msgtype)
            v = {
                "/turtle1/pose": lambda m: m.x,
                "/turtle1/cmd_vel": lambda m: m.angular.z,
                "/tf": lambda m: m.transforms[0].transform.translation.x,
            }[conn.topic](msg)
            want[conn.topic].append(v)
            times[conn.topic].append(t)
    for ref in refs:
        s = rec.series[ref]
        order = np.argsort(np.asarray(times[ref.topic]), kind="stable")
        np.testing.assert_array_equal(s.t_log_ns, np.asarray(times[ref.topic])[order])
        np.testing.assert_array_equal(s.values, np.asarray(want[ref.topic])[order])
        assert s.t_header_ns is None  # Pose, Twist and tfMessage carry no top-level header
    x = rec.series[refs[0]].values
    assert x.dtype == np.float32 and len(x) == 1344
    assert x[0] == np.float32(5.5444446)


def test_lz4_and_uncompressed_sessions_are_identical(bags_dir: Path) -> None:
    refs = [FieldRef("/turtle2/pose", "theta"), FieldRef("/rosout", "level")]
    a = open_reader(bags_dir / "rosbagjs__example.bag").read(refs)
    b = open_reader(bags_dir / "rosbagjs__example-lz4.bag").read(refs)
    for ref in refs:
        np.testing.assert_array_equal(a.series[ref].values, b.series[ref].values)
        np.testing.assert_array_equal(a.series[ref].t_log_ns, b.series[ref].t_log_ns)
    rosout = a.series[refs[1]]
    assert (
        rosout.t_header_ns is not None and len(rosout.values) == 10
    )  # rosgraph_msgs/Log has a header


def test_unsorted_chunks_read_in_time_order(bags_dir: Path) -> None:
    path = bags_dir / "rosbagjs__example-unsorted-chunks.bag"
    ins = _inspect(path)
    (foo,) = ins.streams
    assert (foo.name, foo.type, foo.count) == ("foo", "std_msgs/msg/String", 3)
    assert (foo.start_ns, foo.end_ns) == (1_000_000_000, 3_000_000_000)
    assert foo.fields == []  # a String has no numeric field
    with pytest.raises(SourceError, match="no messages with numeric fields"):
        open_reader(path).read(None)


def test_segbot_joint_state_by_key(bags_dir: Path) -> None:
    path = bags_dir / "segbot_arm__grab_2015.bag"
    ins = _inspect(path)
    assert _counts(ins) == {"joint_states": 1, "tool_position": 1}
    assert "'mico_joint_1'" in _notes(ins, "joint_states") and 'key = "mico_joint_1"' in _notes(
        ins, "joint_states"
    )
    refs = [
        FieldRef("joint_states", "position", key="mico_joint_3"),
        FieldRef("joint_states", "position", key="mico_joint_finger_2"),
        FieldRef("joint_states", "effort[0]"),
        FieldRef("tool_position", "pose.orientation.w"),
    ]
    rec = open_reader(path).read(refs)
    assert rec.series[refs[0]].values.tolist() == [-0.5447737025836092]
    assert rec.series[refs[1]].values.tolist() == [0.84]
    assert rec.series[refs[2]].values[0] > 1e13  # the garbage efforts, faithfully
    assert rec.series[refs[3]].values[0] == pytest.approx(0.6278784409952836, abs=0)
    s = rec.series[refs[0]]
    assert s.t_log_ns.tolist() == [1436999279007403856]
    assert s.t_header_ns is not None and s.t_header_ns.tolist() == [1436999278923403975]
    with pytest.raises(
        MappingError, match=r"key 'elbow' is not in the message's name list \['mico_joint_1'"
    ):
        open_reader(path).read([FieldRef("joint_states", "position", key="elbow")])


def test_damaged_index_fails_cleanly(bags_dir: Path) -> None:
    path = bags_dir / "segbot_arm__grab.bag"
    with pytest.raises(SourceError) as err:
        open_reader(path)
    _one_line(err, path, "Bag index looks damaged")


def test_empty_file_fails_cleanly(bags_dir: Path) -> None:
    path = bags_dir / "rosbagjs__empty-file.bag"
    with pytest.raises(SourceError) as err:
        open_reader(path)
    _one_line(err, path, "empty file (0 bytes)")


def test_bag_without_messages(bags_dir: Path) -> None:
    path = bags_dir / "rosbagjs__no-messages.bag"
    ins = _inspect(path)
    assert ins.format == "ros1" and all(s.count == 0 for s in ins.streams)
    with pytest.raises(SourceError) as err:
        open_reader(path).read(None)
    _one_line(err, path, "no messages")


# ----------------------------------------------------------------------------- ROS 2


@pytest.mark.parametrize("name", ["rosbag2__mcap_cdr_test", "rosbag2__sqlite3_cdr_test"])
def test_cdr_test_every_primitive(bags_dir: Path, name: str) -> None:
    path = bags_dir / name
    ins = _inspect(path)
    assert _counts(ins) == {"/array_topic": 4, "/test_topic": 3}
    basic = next(s for s in ins.streams if s.name == "/test_topic")
    assert len(basic.fields) == 13 and "uint64_value" in basic.fields
    rec = open_reader(path).read(None)
    assert len(rec.series) == 173 and sum(len(s.values) for s in rec.series.values()) == 679
    assert rec.series[FieldRef("/test_topic", "int32_value")].values.tolist() == [123, 123, 123]
    dtypes = {r.field: s.values.dtype for r, s in rec.series.items() if r.topic == "/test_topic"}
    assert (
        dtypes["bool_value"] == np.bool_
        and dtypes["byte_value"] == np.int8
        and dtypes["char_value"] == np.uint8
    )
    assert dtypes["uint64_value"] == np.uint64 and dtypes["float32_value"] == np.float32
    assert rec.series[FieldRef("/array_topic", "bool_values[0]")].values.tolist() == [True] * 4
    assert rec.series[FieldRef("/array_topic", "bool_values[1]")].values.tolist() == [False] * 4
    with AnyReader([path]) as reader:
        for conn, t, raw in reader.messages():
            msg: Any = reader.deserialize(raw, conn.msgtype)
            for ref, s in rec.series.items():
                if ref.topic == conn.topic and ref.field.startswith("float64_values["):
                    i = int(ref.field[len("float64_values[") : -1])
                    assert s.values[list(s.t_log_ns).index(t)] == msg.float64_values[i]


def test_cdr_test_same_in_both_storages(bags_dir: Path) -> None:
    a = open_reader(bags_dir / "rosbag2__mcap_cdr_test").read(None)
    b = open_reader(bags_dir / "rosbag2__sqlite3_cdr_test").read(None)
    assert set(a.series) == set(b.series)
    for ref in a.series:
        np.testing.assert_array_equal(a.series[ref].values, b.series[ref].values)
        np.testing.assert_array_equal(a.series[ref].t_log_ns, b.series[ref].t_log_ns)


def test_split_bag_without_definitions_uses_the_ros2_fallback(bags_dir: Path) -> None:
    path = bags_dir / "rosbag2__sqlite3_wbag"
    assert len(list(path.glob("*.db3"))) == 5
    ins = _inspect(path)
    counts = _counts(ins)
    assert sum(counts.values()) == 6074
    assert counts == {
        "AAA": 804,
        "BBB": 742,
        "CCC": 742,
        "DDD": 753,
        "EEE": 804,
        "FFF": 772,
        "GGG": 731,
        "HHH": 726,
    }
    assert {s.type for s in ins.streams} == {"std_msgs/msg/String"}
    assert all(not s.notes for s in ins.streams)  # the type is known (Humble fallback)
    with pytest.raises(
        MappingError, match=r"no field 'x'.*numeric fields of std_msgs/msg/String: \(none\)"
    ):
        open_reader(path).read([FieldRef("AAA", "x")])


@pytest.mark.parametrize("name", ["rosbag2__mcap_talker", "rosbag2__sqlite3_talker"])
def test_talker_metadata_disagreeing_with_storage(bags_dir: Path, name: str) -> None:
    """rosbags' folder reader yields nothing here; the storage file holds all 20 messages."""
    path = bags_dir / name
    with Rosbag2Reader(path) as folder:
        assert folder.message_count == 20 and sum(1 for _ in folder.messages()) == 0
    counts = _counts(_inspect(path))
    assert counts == {"/parameter_events": 0, "/rosout": 10, "/topic": 10}


def test_mcap_talker_values(bags_dir: Path) -> None:
    refs = [FieldRef("/rosout", "level"), FieldRef("/rosout", "stamp.sec")]
    rec = open_reader(bags_dir / "rosbag2__mcap_talker").read(refs)
    assert (
        rec.series[refs[0]].values.tolist() == [20] * 10
        and rec.series[refs[0]].values.dtype == np.uint8
    )
    assert rec.series[refs[1]].values[0] == 1585866235
    assert np.all(np.diff(rec.series[refs[0]].t_log_ns) > 0)


def test_sqlite_talker_wrong_definition_fails_cleanly_when_mapped(bags_dir: Path) -> None:
    path = bags_dir / "rosbag2__sqlite3_talker"
    ins = _inspect(path)
    assert "CDR message size mismatch" in _notes(ins, "/rosout")
    assert "refers to an unknown type" in _notes(ins, "/parameter_events")
    with pytest.raises(SourceError) as err:
        open_reader(path).read([FieldRef("/rosout", "level")])
    _one_line(err, path, "messages do not match the definition of rcl_interfaces/msg/Log")
    with pytest.raises(SourceError, match="no messages with numeric fields"):
        open_reader(path).read(
            None
        )  # /topic is a String, /rosout cannot be decoded: nothing numeric


@pytest.mark.parametrize(
    ("name", "services"),
    [
        (
            "rosbag2__topics_and_services.mcap",
            ["/add_two_ints/_service_event", "/add_two_ints2/_service_event"],
        ),
        (
            "rosbag2__mcap_bag_with_topics_and_service_events",
            ["/test_service1/_service_event", "/test_service2/_service_event"],
        ),
    ],
)
def test_service_event_channels_are_skipped_with_a_warning(
    bags_dir: Path, name: str, services: list[str]
) -> None:
    path = bags_dir / name
    ins = _inspect(path)
    for svc in services:
        assert "does not parse" in _notes(ins, svc)
    if name.endswith(".mcap"):  # plain topics beside the service events
        assert _counts(ins)["/parameter_events"] == 7
        ref = FieldRef("/parameter_events", "stamp.nanosec")
        rec = open_reader(path).read([ref])
        assert rec.series[ref].values.tolist()[:2] == [120951237, 122868668]
        assert sum(services[0] in w and "not mapped" in w for w in rec.warnings) == 1
    else:
        assert (
            _counts(ins)["/test_topic1"] == 1 and _counts(ins)["/test_service1/_service_event"] == 4
        )
    with pytest.raises(SourceError) as err:
        open_reader(path).read([FieldRef(services[0], "request[0].a")])
    _one_line(err, path, f"mapped topic {services[0]} cannot be decoded: its definition")


def test_only_topics_with_zero_message_topics(bags_dir: Path) -> None:
    path = bags_dir / "rosbag2__only_topics.mcap"
    assert _counts(_inspect(path)) == {
        "/events/write_split": 0,
        "/parameter_events": 7,
        "/rosout": 0,
    }
    with pytest.raises(SourceError) as err:
        open_reader(path).read([FieldRef("/rosout", "level")])
    _one_line(err, path, "mapped topic /rosout has no messages")
    rec = open_reader(path).read(None)
    assert {r.topic for r in rec.series} == {"/parameter_events"}


def test_empty_ros2_bag(bags_dir: Path) -> None:
    path = bags_dir / "rosbag2__empty_bag"
    ins = _inspect(path)
    assert _counts(ins) == {"/parameter_events": 0, "/rosout": 0}
    with pytest.raises(SourceError) as err:
        open_reader(path).read(None)
    _one_line(err, path, "no messages")


def test_every_real_bag_has_a_test(bags_dir: Path) -> None:
    text = Path(__file__).read_text()
    names = [p.name for p in bags_dir.iterdir() if p.name != "unitree_go"]
    assert names and all(n in text for n in names)
    assert (bags_dir / "unitree_go" / "msg").is_dir()  # used by test_ros_reader's --msg-dir test


# ----------------------------------------------------------------------------- recipes


@pytest.mark.parametrize(
    ("recipe", "bag", "frames"),
    [
        ("turtlesim-rosbagjs", "rosbagjs__example.bag", 1009),
        ("turtlesim-rosbagjs", "rosbagjs__example-lz4.bag", 1009),
        ("segbot-arm-grab", "segbot_arm__grab_2015.bag", 1),
    ],
)
def test_recipes_ingest(bags_dir: Path, tmp_path: Path, recipe: str, bag: str, frames: int) -> None:
    from gaitdata.pipeline import ingest

    ds = ingest(
        [bags_dir / bag],
        mapping=REPO / "datasets" / recipe / "mapping.toml",
        out=tmp_path / "ds",
        progress=False,
    )
    assert ds.num_episodes == 1 and ds.num_frames == frames
    state = ds.to_numpy("observation.state")
    if recipe == "segbot-arm-grab":
        np.testing.assert_allclose(state[0, 2], -0.5447737, rtol=1e-6)
    else:
        assert state.shape == (frames, 5) and np.all(
            (state[:, 0] > 0) & (state[:, 0] < 11.1)
        )  # x in the 11 m world


def test_damaged_bag_ingest_writes_nothing(bags_dir: Path, tmp_path: Path) -> None:
    from gaitdata.pipeline import ingest

    out = tmp_path / "ds"
    with pytest.raises(SourceError, match="Bag index looks damaged") as err:
        ingest(
            [bags_dir / "segbot_arm__grab.bag"],
            mapping=REPO / "datasets/segbot-arm-grab/mapping.toml",
            out=out,
            progress=False,
        )
    assert len(err.value.problems) == 1
    assert not out.exists() and list(tmp_path.iterdir()) == []
