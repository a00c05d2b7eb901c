"""Test and benchmark bags with known analytic signals, written with the rosbags writers.

A prosthesis-like log: ``/knee/joint_states`` (sensor_msgs/JointState, 4 named joints),
``/load_cell`` (geometry_msgs/WrenchStamped), ``/imu`` (sensor_msgs/Imu) and ``/impedance``
(std_msgs/Float64MultiArray, 3 values), and on request ``/tf`` (tf2_msgs/TFMessage, 2 transforms:
key ``"tf"``). Every numeric value is a closed-form function of the log
time ``t`` in seconds (:func:`signal`), so tests can check a decoded value against
``signal(topic, field, t)``. Header stamps are ``t_log - HEADER_LAG_NS``.

``write_bag(path, fmt, ...)`` writes ``fmt`` = ``"ros1"`` (optionally ``compression="lz4"|"bz2"``),
``"sqlite3"`` or ``"mcap"`` (ROS 2 folders). ``fast=True`` serialises one template per topic and
patches the values into a numpy byte matrix (for the 1M-message benchmark); ``fast=False``
serialises every message with rosbags (for tests: independent of the reader's layout code).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from gaitdata.sources.ros._frames import RawFrames

__all__ = [
    "HEADER_LAG_NS",
    "JOINTS",
    "T0_NS",
    "TOPICS",
    "TopicSpec",
    "log_times",
    "packed_frames",
    "signal",
    "write_bag",
]

T0_NS = 1_700_000_000_000_000_000
HEADER_LAG_NS = 1_000_000
JOINTS = ("knee", "ankle", "hip", "toe")


@dataclass(frozen=True)
class TopicSpec:
    name: str
    msgtype: str
    rate_hz: float


TOPICS: dict[str, TopicSpec] = {
    "joint": TopicSpec("/knee/joint_states", "sensor_msgs/msg/JointState", 500.0),
    "wrench": TopicSpec("/load_cell", "geometry_msgs/msg/WrenchStamped", 1000.0),
    "imu": TopicSpec("/imu", "sensor_msgs/msg/Imu", 400.0),
    "impedance": TopicSpec("/impedance", "std_msgs/msg/Float64MultiArray", 100.0),
    "tf": TopicSpec("/tf", "tf2_msgs/msg/TFMessage", 100.0),
}
TF_FRAMES = ("shank", "foot")


def packed_frames(raws: list[bytes], junk: int = 0, strided: bool = False) -> RawFrames:
    """``raws`` as the readers hand them to the decoders: one buffer (a ``RawFrames``), ``junk``
    bytes of 0xA5 before each message (offsets are not trivial); ``strided``: the buffer is a
    non-contiguous view (every other byte of a larger array)."""
    from gaitdata.sources.ros._frames import RawFrames

    parts, starts, pos = [], [], 0
    for raw in raws:
        parts.append(b"\xa5" * junk + raw)
        starts.append(pos + junk)
        pos += junk + len(raw)
    flat = np.frombuffer(b"".join(parts) or b"\0", dtype=np.uint8)
    if strided:
        big = np.zeros(2 * flat.shape[0], dtype=np.uint8)
        big[::2] = flat
        big[1::2] = 0x5A
        flat = big[::2]
        assert not flat.flags.c_contiguous
    return RawFrames(np.arange(len(raws), dtype=np.int64), flat,
                     np.asarray(starts, dtype=np.int64),
                     np.asarray([len(r) for r in raws], dtype=np.int64))


def log_times(rate_hz: float, duration_s: float) -> NDArray[np.int64]:
    """Log times (int64 ns) of a topic at ``rate_hz`` over ``duration_s``."""
    n = round(rate_hz * duration_s)
    return T0_NS + np.round(np.arange(n) * (1e9 / rate_hz)).astype(np.int64)


def signal(key: str, field: str, t_s: NDArray[np.floating[Any]]) -> NDArray[np.float64]:
    """The analytic value of ``field`` of topic ``key`` at log times ``t_s`` (seconds since T0)."""
    return np.asarray(_signal(key, field, np.asarray(t_s, dtype=np.float64)), dtype=np.float64)


def _signal(key: str, field: str, t_s: NDArray[np.float64]) -> Any:
    w = 2 * np.pi * 0.9  # ~gait frequency
    if key == "joint":
        name, idx = field.split("[")
        j = int(idx.rstrip("]"))
        if name == "position":
            return 0.6 * np.sin(w * t_s + j)
        if name == "velocity":
            return 0.6 * w * np.cos(w * t_s + j)
        return 10.0 * j + np.sin(3 * w * t_s)  # effort
    if key == "wrench":
        axis = "xyz".index(field[-1])
        base = 700.0 if field.startswith("wrench.force") else 20.0
        return base * np.sin(w * t_s + axis) + axis
    if key == "imu":
        part, axis_s = field.rsplit(".", 1)
        axis = "xyzw".index(axis_s)
        if part == "orientation":
            return np.full_like(t_s, [0.0, 0.0, 0.0, 1.0][axis])
        scale = 9.81 if part == "linear_acceleration" else 3.0
        return scale * np.cos(w * t_s + axis)
    if key == "impedance":
        j = int(field.split("[")[1].rstrip("]"))
        return np.asarray([100.0, 2.0, 0.1][j] * (1.0 + 0.1 * np.sin(0.2 * t_s)))
    if key == "tf":  # transforms[k].transform.{translation,rotation}.{x,y,z,w}
        k = int(field.split("[")[1].split("]")[0])
        part, axis_s = field.rsplit(".", 2)[1:]
        axis = "xyzw".index(axis_s)
        if part == "rotation":
            return np.cos(0.5 * w * t_s + axis + k) * (0.5 if axis < 3 else 1.0)
        return 0.4 * (k + 1) * np.sin(w * t_s + axis)
    raise KeyError(key)


def _typestore(ros1: bool) -> Any:
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    if not ros1:
        return get_typestore(Stores.ROS2_HUMBLE)
    ts = get_typestore(Stores.EMPTY)  # Noetic's store has no tf2_msgs
    ts.register(get_typestore(Stores.ROS1_NOETIC).fielddefs)
    ts.register(
        get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage")
    )
    return ts


def _message(ts: Any, key: str, t_ns: int, ros1: bool) -> Any:
    T = ts.types
    t_s = np.array([(t_ns - T0_NS) * 1e-9])
    hstamp = t_ns - HEADER_LAG_NS
    stamp = T["builtin_interfaces/msg/Time"](
        sec=hstamp // 1_000_000_000, nanosec=hstamp % 1_000_000_000
    )
    hkw: dict[str, Any] = {"seq": 0} if ros1 else {}
    header = T["std_msgs/msg/Header"](stamp=stamp, frame_id="base", **hkw)

    def v(f: str) -> float:
        return float(signal(key, f, t_s)[0])

    if key == "joint":
        arr = {
            f: np.array([v(f"{f}[{j}]") for j in range(len(JOINTS))])
            for f in ("position", "velocity", "effort")
        }
        return T["sensor_msgs/msg/JointState"](header=header, name=list(JOINTS), **arr)
    if key == "wrench":
        V = T["geometry_msgs/msg/Vector3"]
        wr = T["geometry_msgs/msg/Wrench"](
            force=V(x=v("wrench.force.x"), y=v("wrench.force.y"), z=v("wrench.force.z")),
            torque=V(x=v("wrench.torque.x"), y=v("wrench.torque.y"), z=v("wrench.torque.z")),
        )
        return T["geometry_msgs/msg/WrenchStamped"](header=header, wrench=wr)
    if key == "imu":
        V = T["geometry_msgs/msg/Vector3"]
        q = T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)
        cov = np.zeros(9)
        av = V(**{a: v(f"angular_velocity.{a}") for a in "xyz"})
        la = V(**{a: v(f"linear_acceleration.{a}") for a in "xyz"})
        return T["sensor_msgs/msg/Imu"](
            header=header,
            orientation=q,
            orientation_covariance=cov,
            angular_velocity=av,
            angular_velocity_covariance=cov,
            linear_acceleration=la,
            linear_acceleration_covariance=cov,
        )
    if key == "tf":
        V, Q = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Quaternion"]
        tfs = []
        for k, child in enumerate(TF_FRAMES):
            p = f"transforms[{k}].transform."
            tr = T["geometry_msgs/msg/Transform"](
                translation=V(**{a: v(f"{p}translation.{a}") for a in "xyz"}),
                rotation=Q(**{a: v(f"{p}rotation.{a}") for a in "xyzw"}),
            )
            tfs.append(
                T["geometry_msgs/msg/TransformStamped"](
                    header=header, child_frame_id=child, transform=tr
                )
            )
        return T["tf2_msgs/msg/TFMessage"](transforms=tfs)
    layout = T["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0)
    return T["std_msgs/msg/Float64MultiArray"](
        layout=layout, data=np.array([v(f"data[{j}]") for j in range(3)])
    )


def _serialize(ts: Any, msg: Any, msgtype: str, ros1: bool) -> bytes:
    return bytes(ts.serialize_ros1(msg, msgtype) if ros1 else ts.serialize_cdr(msg, msgtype))


def _fast_raws(ts: Any, key: str, times: NDArray[np.int64], ros1: bool) -> Iterator[bytes]:
    """Serialise once, then patch every numeric leaf column with numpy (same bytes as rosbags)."""
    from gaitdata.sources.ros._layout import walk

    spec = TOPICS[key]
    template = _serialize(ts, _message(ts, key, int(times[0]), ros1), spec.msgtype, ros1)
    layout = walk(ts, spec.msgtype, template, cdr=not ros1)
    n, size = len(times), len(template)
    mat = np.tile(np.frombuffer(template, dtype=np.uint8), (n, 1))
    t_s = ((times - T0_NS) * 1e-9).astype(np.float64)
    hstamp = times - HEADER_LAG_NS
    for leaf, (off, dtype) in layout.leaves.items():
        if leaf.endswith("header.stamp.sec"):
            vals: NDArray[Any] = hstamp // 1_000_000_000
        elif leaf.endswith("header.stamp.nanosec"):
            vals = hstamp % 1_000_000_000
        elif "header." in leaf or "covariance" in leaf or leaf.startswith("layout."):
            continue
        else:
            vals = signal(key, leaf, t_s)
        width = np.dtype(dtype).itemsize
        mat[:, off : off + width] = np.asarray(vals).astype(dtype).view(np.uint8).reshape(n, width)
    buf = mat.tobytes()
    for i in range(n):
        yield buf[i * size : (i + 1) * size]


def write_bag(
    path: Path,
    fmt: str,
    *,
    duration_s: float = 1.0,
    keys: tuple[str, ...] = ("joint", "wrench", "imu", "impedance"),
    rates: dict[str, float] | None = None,
    compression: str | None = None,
    fast: bool = False,
    max_messages: int | None = None,
    chunk_bytes: int | None = None,
) -> Path:
    """Write the analytic log as ``fmt`` (``ros1``, ``sqlite3``, ``mcap``) at ``path``; returns it.

    ROS 1 writes the file ``path`` (``.bag``; ``compression`` "lz4" or "bz2" chunks of about
    ``chunk_bytes``, default 1 MiB); ROS 2 writes
    the bag folder ``path`` (``compression`` "file" or "message": zstd).
    """
    ros1 = fmt == "ros1"
    ts = _typestore(ros1)
    rates = {k: TOPICS[k].rate_hz for k in keys} | (rates or {})
    times = {k: log_times(rates[k], duration_s) for k in keys}
    if ros1:
        from rosbags.rosbag1 import Writer as W1

        w1 = W1(path)
        if chunk_bytes is not None:
            w1.chunk_threshold = chunk_bytes
        if compression:
            w1.set_compression(W1.CompressionFormat[compression.upper()])
        writer: Any = w1
        writer.open()
        conns = {
            k: writer.add_connection(TOPICS[k].name, TOPICS[k].msgtype, typestore=ts) for k in keys
        }
    else:
        from rosbags.rosbag2 import StoragePlugin
        from rosbags.rosbag2 import Writer as W2

        plugin = StoragePlugin.MCAP if fmt == "mcap" else StoragePlugin.SQLITE3
        writer = W2(path, version=9, storage_plugin=plugin)
        if compression:  # "file" or "message" (zstd)
            from rosbags.rosbag2 import CompressionFormat, CompressionMode

            writer.set_compression(CompressionMode[compression.upper()], CompressionFormat.ZSTD)
        writer.open()
        conns = {
            k: writer.add_connection(TOPICS[k].name, TOPICS[k].msgtype, typestore=ts) for k in keys
        }
    try:
        # interleave topics in time order like a real recorder
        events = sorted((int(t), k, i) for k in keys for i, t in enumerate(times[k]))
        if max_messages is not None:
            events = events[:max_messages]
        if fast:
            gens = {k: _fast_raws(ts, k, times[k], ros1) for k in keys}
            for t, k, _i in events:
                writer.write(conns[k], t, next(gens[k]))
        else:
            for t, k, _i in events:
                writer.write(
                    conns[k], t, _serialize(ts, _message(ts, k, t, ros1), TOPICS[k].msgtype, ros1)
                )
    finally:
        writer.close()
    return path
