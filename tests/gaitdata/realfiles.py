"""Real-format recordings for the "no silent wrong answers" tests, written with the real libraries.

``write_ros2_mcap`` / ``write_ros1`` write a ROS 2 MCAP bag folder / a ROS 1 bag with rosbags'
own writers and typestores (every message serialised by rosbags), from ``{topic: (msgtype,
[(t_ns, message), ...])}``. ``std`` is the ROS 2 typestore, ``std1`` the ROS 1 (Noetic) one, for
building messages. ``write_toml`` writes a mapping file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rosbags.typesys import Stores, get_types_from_msg, get_typestore

__all__ = ["Msgs", "stamp", "std", "std1", "write_ros1", "write_ros2_mcap", "write_toml"]

std = get_typestore(Stores.ROS2_HUMBLE)
std1 = get_typestore(Stores.ROS1_NOETIC)
# Noetic's store lacks tf2_msgs; its definition, as ROS 1 ships it
std1.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms",
                                 "tf2_msgs/msg/TFMessage"))
Msgs = dict[str, tuple[str, list[tuple[int, Any]]]]


def stamp(ts: Any, t_ns: int) -> Any:
    """A ``builtin_interfaces/Time`` (ROS 2) or ROS 1 ``Time`` of ``t_ns``."""
    name = "builtin_interfaces/msg/Time"
    return ts.types[name](sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)


def write_ros2_mcap(path: Path, topics: Msgs) -> Path:
    """A ROS 2 bag folder with MCAP storage; messages written in time order."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    with Writer(path, version=8, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {
            name: w.add_connection(name, msgtype, typestore=std)
            for name, (msgtype, _) in topics.items()
        }
        rows = [(t, name, msg) for name, (_, msgs) in topics.items() for t, msg in msgs]
        rows.sort(key=lambda r: r[0])
        for t, name, msg in rows:
            w.write(conns[name], t, std.serialize_cdr(msg, topics[name][0]))
    return path


def write_ros1(path: Path, topics: Msgs, *, chunk_threshold: int | None = None) -> Path:
    """A ROS 1 bag (uncompressed chunks); ``chunk_threshold`` bytes per chunk (rosbags' default
    when ``None``)."""
    from rosbags.rosbag1 import Writer

    w = Writer(path)
    if chunk_threshold is not None:
        w.chunk_threshold = chunk_threshold
    with w:
        conns = {
            name: w.add_connection(name, msgtype, typestore=std1)
            for name, (msgtype, _) in topics.items()
        }
        rows = [(t, name, msg) for name, (_, msgs) in topics.items() for t, msg in msgs]
        rows.sort(key=lambda r: r[0])
        for t, name, msg in rows:
            w.write(conns[name], t, std1.serialize_ros1(msg, topics[name][0]))
    return path


def write_toml(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path
