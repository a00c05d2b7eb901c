"""Ingest = rosbags: a dataset written by ``gait ingest`` equals the one built from every message
deserialised by rosbags' own readers (the golden path), on every format, for variable-layout types.

The log has JointState with changing name lists (order and length) and frame_ids, TFMessage with a
changing number of transforms, Float64MultiArray with changing dims and data lengths, and
WrenchStamped with changing frame_ids, so no two neighbouring messages of a topic share one byte
layout. The golden dataset: rosbags ``AnyReader`` deserialises every message, the mapped fields
are picked message by message (keys by name), sorted by log time, aligned by
:func:`gaitdata.align.align`; frame values and the per-episode / dataset statistics must equal the
ingested dataset's exactly.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from gaitdata.align import align
from gaitdata.lerobot._stats import aggregate_stats, episode_stats
from gaitdata.mapping import Mapping
from gaitdata.pipeline import ingest
from gaitdata.recording import FieldRef, Recording, Series
from gaitdata.sources.ros import _limits as ros_limits
from gaitdata.sources.ros._layout import parse_path

T0 = 1_600_000_000_000_000_000
JOINT_LISTS = [["knee", "ankle", "hip"], ["ankle", "knee"], ["hip", "toe", "ankle", "knee"]]
RATES = {"/js": 200.0, "/tf": 100.0, "/ma": 20.0, "/w": 250.0}
TYPES = {
    "/js": "sensor_msgs/msg/JointState",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/ma": "std_msgs/msg/Float64MultiArray",
    "/w": "geometry_msgs/msg/WrenchStamped",
}
MAPPING: dict[str, Any] = {
    "fps": 50,
    "task": "golden",
    "clock": "header",
    "features": {
        "observation.state": {
            "knee": {"topic": "/js", "field": "position", "key": "knee"},
            "ankle_vel": {"topic": "/js", "field": "velocity", "key": "ankle"},
            "hip": {"topic": "/js", "field": "position", "key": "hip", "interp": "nearest"},
            "tf_x": {"topic": "/tf", "field": "transforms[0].transform.translation.x"},
            "tf_w": {"topic": "/tf", "field": "transforms[1].transform.rotation.w"},
            "load": {"topic": "/w", "field": "wrench.force.z", "scale": -1.0},
        },
        "action": {
            "k": {"topic": "/ma", "field": "data[1]", "interp": "hold"},
            "tail": {"topic": "/ma", "field": "data[3]", "interp": "hold"},
        },
    },
}


def _store(ros1: bool) -> Any:
    if not ros1:
        return get_typestore(Stores.ROS2_HUMBLE)
    ts = get_typestore(Stores.EMPTY)
    ts.register(get_typestore(Stores.ROS1_NOETIC).fielddefs)
    ts.register(
        get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage")
    )
    return ts


def _message(T: Any, topic: str, i: int, t_ns: int, ros1: bool) -> Any:
    t = (t_ns - T0) * 1e-9
    stamp = T["builtin_interfaces/msg/Time"](sec=t_ns // 10**9, nanosec=t_ns % 10**9)
    seq = {"seq": i} if ros1 else {}
    header = T["std_msgs/msg/Header"](stamp=stamp, frame_id="f" * (i % 5), **seq)
    V = T["geometry_msgs/msg/Vector3"]
    if topic == "/js":
        names = JOINT_LISTS[(i // 7) % 3]
        pos = np.array([np.sin(t + 0.3 * len(n)) for n in names])
        return T[TYPES[topic]](
            header=header, name=names, position=pos, velocity=2 * pos, effort=np.zeros(i % 2)
        )
    if topic == "/tf":
        out = []
        for k in range(1 + i % 3):
            tr = T["geometry_msgs/msg/Transform"](
                translation=V(x=np.cos(t) + k, y=0.0, z=0.0),
                rotation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=np.sin(t) - k),
            )
            out.append(
                T["geometry_msgs/msg/TransformStamped"](
                    header=header, child_frame_id="c" * (k + i % 4), transform=tr
                )
            )
        return T[TYPES[topic]](transforms=out)
    if topic == "/ma":
        D = T["std_msgs/msg/MultiArrayDimension"]
        dims = [D(label="x" * (i % 3), size=3, stride=3)] * (i % 2)
        layout = T["std_msgs/msg/MultiArrayLayout"](dim=dims, data_offset=0)
        data = np.arange(4 + i % 3) * (1.0 + 0.1 * (i // 4))
        return T[TYPES[topic]](layout=layout, data=data)
    force, torque = V(x=0.0, y=0.0, z=500 * np.sin(t)), V(x=1.0, y=2.0, z=3.0)
    wrench = T["geometry_msgs/msg/Wrench"](force=force, torque=torque)
    return T[TYPES[topic]](header=header, wrench=wrench)


def _write(path: Path, fmt: str, compression: str | None = None, duration_s: float = 1.5) -> Path:
    ros1 = fmt == "ros1"
    ts = _store(ros1)
    events = sorted(
        (T0 + round(k * 1e9 / rate) + 17 * j, topic, k)
        for j, (topic, rate) in enumerate(RATES.items())
        for k in range(round(rate * duration_s))
    )
    if ros1:
        from rosbags.rosbag1 import Writer as W1

        writer: Any = W1(path)
        writer.chunk_threshold = 2048  # many chunks
        if compression:
            writer.set_compression(W1.CompressionFormat[compression.upper()])
    else:
        from rosbags.rosbag2 import StoragePlugin
        from rosbags.rosbag2 import Writer as W2

        plugin = StoragePlugin.MCAP if fmt == "mcap" else StoragePlugin.SQLITE3
        writer = W2(path, version=9, storage_plugin=plugin)
    writer.open()
    conns = {tp: writer.add_connection(tp, TYPES[tp], typestore=ts) for tp in TYPES}
    for t_ns, topic, k in events:
        msg = _message(ts.types, topic, k, t_ns, ros1)
        raw = ts.serialize_ros1(msg, TYPES[topic]) if ros1 else ts.serialize_cdr(msg, TYPES[topic])
        writer.write(conns[topic], t_ns, bytes(raw))
    writer.close()
    return path


def _pick(msg: Any, ref: FieldRef) -> float | None:
    obj = msg
    try:
        for name, idxs in parse_path(ref.field):
            obj = getattr(obj, name)
            for i in idxs:
                obj = obj[i]
        if ref.key is not None:
            obj = obj[list(msg.name).index(ref.key)]
    except (IndexError, ValueError):
        return None
    return float(obj)


def _golden(path: Path, mapping: Mapping, ros1: bool) -> Any:
    """The alignment of every message deserialised by rosbags (the golden path)."""
    from rosbags.highlevel import AnyReader

    refs = mapping.field_refs()
    cols: dict[FieldRef, tuple[list[int], list[float], list[int]]] = {r: ([], [], []) for r in refs}
    with AnyReader([path], default_typestore=_store(ros1)) as reader:
        for conn, t, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            for r in refs:
                if r.topic != conn.topic:
                    continue
                v = _pick(msg, r)
                if v is None:
                    continue
                tl, vals, th = cols[r]
                tl.append(t)
                vals.append(v)
                if hasattr(msg, "header"):
                    th.append(msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec)
    series = {}
    for r, (tl, vals, th) in cols.items():
        order = np.argsort(np.asarray(tl, dtype=np.int64), kind="stable")
        series[r] = Series(
            t_log_ns=np.asarray(tl, dtype=np.int64)[order],
            values=np.asarray(vals, dtype=np.float64)[order],
            t_header_ns=np.asarray(th, dtype=np.int64)[order] if th else None,
        )
    return align(Recording(path=path, format="golden", series=series), mapping)


def _assert_same(ds: Any, golden: Any, root: Path) -> None:
    assert ds.num_episodes == len(golden.episodes) >= 1
    stats = json.loads((root / "meta" / "stats.json").read_text())
    for name in ("observation.state", "action"):
        per_episode = []
        for e, ep in enumerate(golden.episodes):
            np.testing.assert_array_equal(ds.to_numpy(name, episodes=e), ep.data[name])
            per_episode.append(episode_stats(ep.data[name]))
        want = aggregate_stats(per_episode)
        for key, value in want.items():
            np.testing.assert_array_equal(np.asarray(stats[name][key]), value, err_msg=key)


CASES = [("ros1", None), ("ros1", "lz4"), ("ros1", "bz2"), ("sqlite3", None), ("mcap", None)]


@pytest.mark.parametrize(("fmt", "compression"), CASES)
def test_ingest_equals_the_rosbags_golden_dataset(
    tmp_path: Path, fmt: str, compression: str | None
) -> None:
    bag = _write(tmp_path / ("log.bag" if fmt == "ros1" else "log"), fmt, compression)
    m = Mapping.from_dict(MAPPING)
    ds = ingest([bag], mapping=m, out=tmp_path / "ds", progress=False)
    _assert_same(ds, _golden(bag, m, fmt == "ros1"), tmp_path / "ds")
    assert any("lack it" in w for w in ds.summary.warnings)  # tf_w: one transform -> absent


@pytest.mark.parametrize("fmt", ["ros1", "sqlite3", "mcap"])
def test_small_batches_and_rosbags_decoding_give_the_same_dataset(
    tmp_path: Path, fmt: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Pieces of 37 messages (chunks split across pieces) and rosbags for every message
    (``MAX_LAYOUTS = 0``, the decoder before the vector path) write the golden dataset too."""
    bag = _write(tmp_path / ("log.bag" if fmt == "ros1" else "log"), fmt, duration_s=0.6)
    m = Mapping.from_dict(MAPPING)
    golden = _golden(bag, m, fmt == "ros1")
    monkeypatch.setattr(ros_limits, "BATCH", 37)
    ds = ingest([bag], mapping=m, out=tmp_path / "a", progress=False)
    _assert_same(ds, golden, tmp_path / "a")
    monkeypatch.setattr(ros_limits, "MAX_LAYOUTS", 0)
    ds = ingest([bag], mapping=m, out=tmp_path / "b", progress=False)
    _assert_same(ds, golden, tmp_path / "b")
