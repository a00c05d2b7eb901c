"""A public bag writer for recorded sessions: fixed-layout messages serialised columnar, written as
real ROS bags (ROS 2 mcap / sqlite3, ROS 1), atomically.

Every system's recorder (``replay/systems/<name>/record.py``) builds its messages the same way:

1. :func:`layout` serialises one message of a type with the rosbags typestore, filled with sentinel
   values (:data:`F64_SENTINELS`, :data:`I32_SENTINELS`), and locates each sentinel's byte offset;
   :func:`float64_array_layout` does the same for a ``std_msgs/Float64MultiArray`` of n doubles;
2. :meth:`Layout.pack` fills every message's bytes into an (n, size) uint8 array with numpy
   (header stamps from :func:`stamp_fields`);
3. :func:`verify_first` checks each topic's first columnar message against the typestore's own
   serialiser (and its header stamp);
4. :func:`write_payload` writes all topics' messages in time order (ties in topic order) with log
   time = stamp + :data:`LATENCY_NS`.

A *payload* (:data:`Payload`) maps a topic to ``(rows, t_ns)``: rows (n, size) uint8, the serialised
messages; t_ns (n,) int64, their header stamps in ns.

Output path rules of :func:`write_payload`: ``fmt="mcap"`` or ``"db3"`` with a path ending in
``.mcap`` / ``.db3`` writes a bare storage file; any other path becomes a ROS 2 bag folder
(metadata.yaml + storage file). ``fmt="bag"`` writes a ROS 1 bag file. A temporary sibling is
written first, then renamed into place.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import SourceError

__all__ = [
    "DEFAULT_START_NS",
    "F64_SENTINELS",
    "FORMATS",
    "I32_SENTINELS",
    "LATENCY_NS",
    "Layout",
    "Payload",
    "emit",
    "float64_array_layout",
    "layout",
    "stamp_fields",
    "typestore",
    "verify_first",
    "write_payload",
]

FORMATS: tuple[str, ...] = ("mcap", "db3", "bag")
"""Output formats: ROS 2 MCAP, ROS 2 sqlite3, ROS 1 bag."""
LATENCY_NS = 200_000
"""Log time − header stamp of every message (ns): a 0.2 ms transport latency."""
DEFAULT_START_NS = 1_700_000_000_000_000_000
"""Header stamp (ns since the epoch) a recording starts at unless told otherwise."""
F64_SENTINELS: list[float] = [
    float(v) for v in (1.1e-300, 2.2e-300, 3.3e-300, 4.4e-300, 5.5e-300, 6.6e-300)
]
"""Float64 values a template message carries where its variable doubles go (up to six)."""
I32_SENTINELS: list[int] = [0x1A2B3C01, 0x1A2B3C02, 0x1A2B3C03]
"""Integer values a template message carries where its variable integers go (up to three)."""

Payload = dict[str, tuple[NDArray[np.uint8], NDArray[np.int64]]]
"""topic -> (rows (n, size) uint8 serialised messages, t_ns (n,) int64 header stamps)."""


class Layout:
    """Byte template of one message type + offsets of its variable scalars.

    ``offsets``: field name -> (byte offset in the template, numpy dtype string, e.g. "<f8").
    """

    def __init__(self, template: bytes, offsets: dict[str, tuple[int, str]]) -> None:
        self.template = np.frombuffer(template, dtype=np.uint8)
        self.size = len(template)
        self.offsets = offsets

    def pack(self, n: int, values: dict[str, NDArray[Any]]) -> NDArray[np.uint8]:
        """n messages (n, size) uint8: the template with each field's ``values[name]`` (n,)."""
        out = np.empty((n, self.size), dtype=np.uint8)
        out[:] = self.template
        for name, (off, dt) in self.offsets.items():
            width = np.dtype(dt).itemsize
            col = np.ascontiguousarray(np.asarray(values[name], dtype=dt).reshape(n))
            out[:, off : off + width] = col.view(np.uint8).reshape(n, width)
        return out


def _find(buf: bytes, value: bytes, what: str) -> int:
    i = buf.find(value)
    if i < 0 or buf.find(value, i + 1) >= 0:
        raise SourceError(f"record: cannot locate field {what} in the serialised template")
    return i


def layout(
    make: Callable[[list[float], list[int]], object],
    fields: dict[str, str],
    serialize: Callable[[object], bytes],
) -> Layout:
    """Serialise ``make(F64_SENTINELS, I32_SENTINELS)`` and locate each named sentinel.

    ``fields``: name -> dtype in the order the message uses the sentinels ("<f8" fields take
    F64_SENTINELS[0], [1], …; the others I32_SENTINELS[0], [1], …). Raises :class:`SourceError`
    when a sentinel is not found exactly once.
    """
    msg = make(F64_SENTINELS, I32_SENTINELS)
    buf = bytes(serialize(msg))
    offsets: dict[str, tuple[int, str]] = {}
    fi = ii = 0
    for name, dt in fields.items():
        if dt == "<f8":
            offsets[name] = (_find(buf, np.float64(F64_SENTINELS[fi]).tobytes(), name), dt)
            fi += 1
        else:
            offsets[name] = (_find(buf, np.array(I32_SENTINELS[ii], dtype=dt).tobytes(), name), dt)
            ii += 1
    return Layout(buf, offsets)


def float64_array_layout(store: Any, n: int, ros1: bool = False) -> Layout:
    """Layout of a ``std_msgs/Float64MultiArray`` with ``n`` doubles, fields ``d0`` … ``d{n-1}``.

    The template's data are ``F64_SENTINELS[k % 6]`` (the pattern repeats beyond six, so the block
    is located as a whole). Raises :class:`SourceError` when it is not found.
    """
    t = store.types
    ser: Callable[[object, str], bytes]
    ser = store.serialize_ros1 if ros1 else store.serialize_cdr
    msg_layout = t["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0)
    data = np.array([F64_SENTINELS[k % len(F64_SENTINELS)] for k in range(n)])
    probe = t["std_msgs/msg/Float64MultiArray"](layout=msg_layout, data=data)
    buf = bytes(ser(probe, "std_msgs/msg/Float64MultiArray"))
    off = buf.find(data.tobytes())
    if off < 0:
        raise SourceError("record: cannot locate Float64MultiArray.data in the serialised template")
    return Layout(buf, {f"d{k}": (off + 8 * k, "<f8") for k in range(n)})


def stamp_fields(t_ns: NDArray[np.int64]) -> dict[str, NDArray[Any]]:
    """Header stamp fields of ``t_ns`` (n,) int64 ns: ``sec`` and ``nanosec`` (n,) int64."""
    return {
        "sec": (t_ns // 1_000_000_000).astype(np.int64),
        "nanosec": (t_ns % 1_000_000_000).astype(np.int64),
    }


def typestore(fmt: str) -> Any:
    """The rosbags typestore for ``fmt``: ROS 1 Noetic for "bag", ROS 2 Humble otherwise."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS1_NOETIC if fmt == "bag" else Stores.ROS2_HUMBLE)


def verify_first(store: Any, ros1: bool, payload: Payload, types: dict[str, str]) -> None:
    """Each topic's first columnar message decodes to its stamp and re-serialises identically.

    ``types``: topic -> message type. Raises :class:`SourceError` otherwise.
    """
    de = store.deserialize_ros1 if ros1 else store.deserialize_cdr
    ser = store.serialize_ros1 if ros1 else store.serialize_cdr
    for topic, (rows, t_ns) in payload.items():
        raw = rows[0].tobytes()
        msg = de(raw, types[topic])
        if bytes(ser(msg, types[topic])) != raw:
            raise SourceError(
                f"record: {topic}: columnar bytes differ from the rosbags serialiser's"
            )
        if hasattr(msg, "header"):
            got = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
            if got != int(t_ns[0]):
                raise SourceError(f"record: {topic} header stamp {got} != {int(t_ns[0])}")


def write_payload(
    out: Path, fmt: str, store: Any, payload: Payload, types: dict[str, str]
) -> None:
    """Write serialised messages as a bag at ``out``, atomically (see the module docstring).

    ``fmt``: one of :data:`FORMATS`; ``types``: topic -> message type.
    """
    ros1 = fmt == "bag"
    parent = out.parent if str(out.parent) else Path(".")
    parent.mkdir(parents=True, exist_ok=True)
    tmp_dir = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=parent))
    try:
        if ros1:
            target = tmp_dir / "out.bag"
            _write_ros1(target, store, payload, types)
            os.replace(target, out)
        else:
            bag_dir = tmp_dir / (out.stem if out.suffix in (".mcap", ".db3") else out.name)
            _write_ros2(bag_dir, store, payload, fmt, types)
            if out.suffix in (".mcap", ".db3"):
                storage = next(bag_dir.glob(f"*.{fmt}"))
                os.replace(storage, out)
            else:
                os.replace(bag_dir, out)
    finally:
        shutil.rmtree(tmp_dir, ignore_errors=True)


def _order(
    payload: Payload,
) -> tuple[list[str], NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    topics = list(payload)
    t_all = np.concatenate([payload[k][1] for k in topics])
    which = np.concatenate([np.full(len(payload[k][1]), i) for i, k in enumerate(topics)])
    local = np.concatenate([np.arange(len(payload[k][1])) for k in topics])
    order = np.lexsort((which, t_all))
    return topics, which[order], local[order], t_all[order]


def emit(
    write: Callable[[Any, int, memoryview], None],
    conns: list[Any],
    payload: Payload,
) -> None:
    """Call ``write(conn, log_time_ns, bytes)`` for every message in time order (ties: topic order).

    ``conns`` holds one writer connection per topic of ``payload``, in its order; log time =
    header stamp + :data:`LATENCY_NS`.
    """
    topics, which, local, t_all = _order(payload)
    views = [memoryview(payload[k][0].tobytes()) for k in topics]
    sizes = [payload[k][0].shape[1] for k in topics]
    for w, i, t in zip(which.tolist(), local.tolist(), t_all.tolist(), strict=True):
        size = sizes[w]
        write(conns[w], t + LATENCY_NS, views[w][i * size : (i + 1) * size])


def _write_ros2(
    bag_dir: Path, store: Any, payload: Payload, fmt: str, types: dict[str, str]
) -> None:
    from rosbags.rosbag2 import StoragePlugin, Writer

    plugin = StoragePlugin.MCAP if fmt == "mcap" else StoragePlugin.SQLITE3
    with Writer(bag_dir, version=9, storage_plugin=plugin) as writer:
        conns = [writer.add_connection(k, types[k], typestore=store) for k in payload]
        emit(writer.write, conns, payload)


def _write_ros1(path: Path, store: Any, payload: Payload, types: dict[str, str]) -> None:
    from rosbags.rosbag1 import Writer

    with Writer(path) as writer:
        conns = [writer.add_connection(k, types[k], typestore=store) for k in payload]
        emit(writer.write, conns, payload)
