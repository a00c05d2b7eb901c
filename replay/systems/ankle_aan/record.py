"""``ankle-aan`` protocol sessions written as real ROS 2 bags (MCAP or sqlite3), one per walker.

Each walk of the protocol (ramp-ups, B, T1…Tn, P) is one stretch of the bag, separated from the
next by a silence of ``gap_s`` (5 s) on every topic, so an ingest recipe with an episode gap of 1 s
splits the bag into one episode per walk. Topics (header stamps = simulation time from
``start_ns``; log time = stamp + 0.2 ms), all at the controller rate (100 Hz):

- ``/ankle/joint_states`` sensor_msgs/JointState: name ["ankle"], position [rad] (the encoder),
  velocity [rad/s] (finite difference), effort [N·m] (the orthosis torque of eq. 1);
- ``/insole/heel`` geometry_msgs/WrenchStamped: wrench.force.z = heel load in N (``body_weight_n``
  × the insole signal), the other components 0;
- ``/aan/controller`` std_msgs/Float64MultiArray: [φ_a rad, θ_sr rad (NaN when not assisting),
  d rad (NaN when transparent), walk index].

Messages are serialised columnar with the knee recorder's templates (one message serialised by the
rosbags typestore with sentinels, the other messages' bytes filled in with numpy) and checked
against the typestore's serialiser for the first message of every topic.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError, SourceError
from replay.systems.ankle_aan.protocol import ProtocolResult
from replay.systems.knee_fsm.record import (
    _F64_SENTINELS,
    DEFAULT_START_NS,
    _emit,
    _Layout,
    _layout,
    _stamp_fields,
)

__all__ = ["ANKLE_TOPICS", "AnkleRecordSummary", "record_protocol"]

ANKLE_TOPICS: dict[str, str] = {
    "/ankle/joint_states": "sensor_msgs/msg/JointState",
    "/insole/heel": "geometry_msgs/msg/WrenchStamped",
    "/aan/controller": "std_msgs/msg/Float64MultiArray",
}
_N_CTRL = 4


@dataclass
class AnkleRecordSummary:
    """What :func:`record_protocol` wrote: one bag per walker."""

    paths: list[Path]
    walks: list[str]
    messages: int


def _layouts(store: Any) -> dict[str, _Layout]:
    t = store.types
    ser = store.serialize_cdr
    time_t = t["builtin_interfaces/msg/Time"]

    def header(i: list[int]) -> object:
        return t["std_msgs/msg/Header"](stamp=time_t(sec=i[0], nanosec=i[1]), frame_id="ankle")

    def joint(f: list[float], i: list[int]) -> object:
        return t["sensor_msgs/msg/JointState"](
            header=header(i), name=["ankle"], position=np.array([f[0]]),
            velocity=np.array([f[1]]), effort=np.array([f[2]]))

    def wrench(f: list[float], i: list[int]) -> object:
        v3 = t["geometry_msgs/msg/Vector3"]
        return t["geometry_msgs/msg/WrenchStamped"](
            header=header(i), wrench=t["geometry_msgs/msg/Wrench"](
                force=v3(x=0.0, y=0.0, z=f[0]), torque=v3(x=0.0, y=0.0, z=0.0)))

    sec = {"sec": "<i4", "nanosec": "<u4"}
    out = {
        "/ankle/joint_states": _layout(
            joint, {**sec, "position": "<f8", "velocity": "<f8", "effort": "<f8"},
            lambda m: ser(m, "sensor_msgs/msg/JointState")),
        "/insole/heel": _layout(wrench, {**sec, "force_z": "<f8"},
                                lambda m: ser(m, "geometry_msgs/msg/WrenchStamped")),
    }
    layout = t["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0)
    probe = t["std_msgs/msg/Float64MultiArray"](
        layout=layout, data=np.array(_F64_SENTINELS[:_N_CTRL]))
    buf = bytes(ser(probe, "std_msgs/msg/Float64MultiArray"))
    off = buf.find(np.array(_F64_SENTINELS[:_N_CTRL]).tobytes())
    if off < 0:
        raise SourceError("record: cannot locate Float64MultiArray.data in the template")
    out["/aan/controller"] = _Layout(buf, {f"d{k}": (off + 8 * k, "<f8")
                                           for k in range(_N_CTRL)})
    return out


def record_protocol(
    res: ProtocolResult,
    out_dir: str | os.PathLike[str],
    *,
    fmt: str = "mcap",
    start_ns: int = DEFAULT_START_NS,
    gap_s: float = 5.0,
    body_weight_n: float = 750.0,
    walkers: list[int] | None = None,
) -> AnkleRecordSummary:
    """Write one ROS 2 bag per walker of ``res`` (run with ``keep_walks=True``) into ``out_dir``:
    ``subject-<id>.mcap`` (learning group) / ``control-<id>.mcap``; ``fmt`` "mcap" or "db3"."""
    from rosbags.typesys import Stores, get_typestore

    if fmt not in ("mcap", "db3"):
        raise ConfigError(f"record: fmt must be 'mcap' or 'db3', got {fmt!r}")
    if not res.walks:
        raise ConfigError("record: the protocol kept no samples; run it with keep_walks=True")
    store = get_typestore(Stores.ROS2_HUMBLE)
    layouts = _layouts(store)
    names = list(res.walks)
    n_walkers = next(iter(res.walks.values())).theta_rad.shape[0]
    chosen = list(range(n_walkers)) if walkers is None else walkers
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths, total = [], 0
    for i in chosen:
        cols: dict[str, list[NDArray[Any]]] = {k: [] for k in ("t", "th", "om", "tau", "fsr",
                                                              "ph", "ref", "d", "walk")}
        t0 = start_ns
        for wi, name in enumerate(names):
            w = res.walks[name]
            n = w.n_samples
            t = t0 + np.round(np.arange(n) * w.dt_s * 1e9).astype(np.int64)
            th = w.theta_rad[i]
            cols["t"].append(t)
            cols["th"].append(th)
            cols["om"].append(np.gradient(th, w.dt_s) if n > 1 else np.zeros(n))
            cols["tau"].append(w.torque_nm[i])
            cols["fsr"].append(w.fsr[i] * body_weight_n)
            cols["ph"].append(w.phase_rad[i])
            cols["ref"].append(w.ref_rad[i])
            cols["d"].append(w.d_rad[i])
            cols["walk"].append(np.full(n, float(wi)))
            t0 = int(t[-1]) + round(gap_s * 1e9)
        c = {k: np.concatenate(v) for k, v in cols.items()}
        t_ns = c["t"]
        stamps = _stamp_fields(t_ns)
        payload = {
            "/ankle/joint_states": (layouts["/ankle/joint_states"].pack(
                t_ns.size, {**stamps, "position": c["th"], "velocity": c["om"],
                            "effort": c["tau"]}), t_ns),
            "/insole/heel": (layouts["/insole/heel"].pack(
                t_ns.size, {**stamps, "force_z": c["fsr"]}), t_ns),
            "/aan/controller": (layouts["/aan/controller"].pack(
                t_ns.size, {"d0": c["ph"], "d1": c["ref"], "d2": c["d"], "d3": c["walk"]}),
                t_ns),
        }
        _verify(store, payload)
        group = "subject" if i < res.n_subjects else "control"
        sid = res.subject_ids[i % res.n_subjects]
        path = out / f"{group}-{sid}.{fmt}"
        _write(path, store, payload, fmt)
        paths.append(path)
        total += 3 * int(t_ns.size)
    return AnkleRecordSummary(paths=paths, walks=names, messages=total)


def _verify(store: Any, payload: dict[str, tuple[NDArray[np.uint8], NDArray[np.int64]]]) -> None:
    for topic, (rows, _t) in payload.items():
        raw = rows[0].tobytes()
        msg = store.deserialize_cdr(raw, ANKLE_TOPICS[topic])
        if bytes(store.serialize_cdr(msg, ANKLE_TOPICS[topic])) != raw:
            raise SourceError(f"record: {topic}: columnar bytes differ from the serialiser's")


def _write(path: Path, store: Any,
           payload: dict[str, tuple[NDArray[np.uint8], NDArray[np.int64]]], fmt: str) -> None:
    from rosbags.rosbag2 import StoragePlugin, Writer

    tmp_dir = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
    try:
        bag_dir = tmp_dir / path.stem
        plugin = StoragePlugin.MCAP if fmt == "mcap" else StoragePlugin.SQLITE3
        with Writer(bag_dir, version=9, storage_plugin=plugin) as writer:
            conns = [writer.add_connection(k, ANKLE_TOPICS[k], typestore=store) for k in payload]
            _emit(writer.write, conns, payload)
        os.replace(next(bag_dir.glob(f"*.{fmt}")), path)
    finally:
        shutil.rmtree(tmp_dir, ignore_errors=True)

