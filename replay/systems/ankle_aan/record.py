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

Messages are serialised columnar with the shared bag writer :mod:`replay.bags` (one message
serialised by the rosbags typestore with sentinels, the other messages' bytes filled in with numpy)
and checked against the typestore's serialiser for the first message of every topic.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from replay.bags import (
    DEFAULT_START_NS,
    Layout,
    Payload,
    float64_array_layout,
    layout,
    stamp_fields,
    typestore,
    verify_first,
    write_payload,
)
from replay.systems.ankle_aan.protocol import ProtocolResult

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


def _layouts(store: Any) -> dict[str, Layout]:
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
        "/ankle/joint_states": layout(
            joint, {**sec, "position": "<f8", "velocity": "<f8", "effort": "<f8"},
            lambda m: ser(m, "sensor_msgs/msg/JointState")),
        "/insole/heel": layout(wrench, {**sec, "force_z": "<f8"},
                               lambda m: ser(m, "geometry_msgs/msg/WrenchStamped")),
    }
    out["/aan/controller"] = float64_array_layout(store, _N_CTRL)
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
    if fmt not in ("mcap", "db3"):
        raise ConfigError(f"record: fmt must be 'mcap' or 'db3', got {fmt!r}")
    if not res.walks:
        raise ConfigError("record: the protocol kept no samples; run it with keep_walks=True")
    store = typestore(fmt)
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
        stamps = stamp_fields(t_ns)
        payload: Payload = {
            "/ankle/joint_states": (layouts["/ankle/joint_states"].pack(
                t_ns.size, {**stamps, "position": c["th"], "velocity": c["om"],
                            "effort": c["tau"]}), t_ns),
            "/insole/heel": (layouts["/insole/heel"].pack(
                t_ns.size, {**stamps, "force_z": c["fsr"]}), t_ns),
            "/aan/controller": (layouts["/aan/controller"].pack(
                t_ns.size, {"d0": c["ph"], "d1": c["ref"], "d2": c["d"], "d3": c["walk"]}),
                t_ns),
        }
        verify_first(store, False, payload, ANKLE_TOPICS)
        group = "subject" if i < res.n_subjects else "control"
        sid = res.subject_ids[i % res.n_subjects]
        path = out / f"{group}-{sid}.{fmt}"
        write_payload(path, fmt, store, payload, ANKLE_TOPICS)
        paths.append(path)
        total += 3 * int(t_ns.size)
    return AnkleRecordSummary(paths=paths, walks=names, messages=total)

