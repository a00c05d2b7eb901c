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

:func:`write_stride_dataset` writes the training sessions as a LeRobot v3.0 dataset with ONE FRAME
PER STRIDE (not per control step): one episode per learning walker and training trial, frame k =
stride k: ``observation.state`` = S(k) = [e_φ (1), e_p (rad), e_rms (rad)] measured over the
stride, ``action`` = d_k (rad, the width applied during the stride), ``cost`` = r(k) of eq. 6
(%²/deg²), all float64. ``fps`` is :data:`STRIDE_FPS` = 1, so ``timestamp`` counts strides, not
seconds. :func:`stride_tuples` (the ``ankle-aan.tuples`` hook, so ``gait fit adhdp DATASET`` and
``gait tuples DATASET`` read it) rebuilds exactly ``ProtocolResult.tuples()``: x = S(k−1),
u = d_k, cost = r(k), x' = S(k) within each episode.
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

__all__ = [
    "ANKLE_TOPICS",
    "STRIDE_FPS",
    "AnkleRecordSummary",
    "record_protocol",
    "stride_tuples",
    "write_stride_dataset",
]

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



STRIDE_FPS = 1
"""Frames per second of the stride dataset: one frame per stride, ``timestamp`` = stride number."""


def write_stride_dataset(res: ProtocolResult, root: str | os.PathLike[str], *,
                         group: str = "learning") -> Any:
    """The training strides of ``res`` (the ``group`` walkers) as a LeRobot dataset at ``root``,
    one frame per stride (see the module docstring); returns the opened
    :class:`~gaitdata.lerobot.Dataset`. Trials without strides are left out."""
    from gaitdata.lerobot import DatasetWriter, Feature
    from replay.systems.ankle_aan.problem import ACTION_NAMES, STATE_NAMES, STATE_UNITS

    features = {
        "observation.state": Feature("float64", (3,), names=list(STATE_NAMES),
                                     extra={"unit": list(STATE_UNITS)}),
        "action": Feature("float64", (1,), names=list(ACTION_NAMES), extra={"unit": ["rad"]}),
        "cost": Feature("float64", (1,), names=["stride_cost"], extra={"unit": ["%^2/deg^2"]}),
    }
    meta = {"problem": "ankle-aan", "frame": "one frame per stride (timestamp = stride number)",
            "group": group, "subjects": list(res.subject_ids),
            "license": "apache-2.0", "source_license": "simulated (gaitdata ankle-aan simulator)"}
    n = res.n_subjects
    with DatasetWriter(root, fps=STRIDE_FPS, features=features, robot_type="ankle_orthosis",
                       gaitdata_meta=meta) as w:
        for t in res.trials:
            if not t.startswith("T"):
                continue
            rows = res.strides[t][:n] if group == "learning" else res.strides[t][n:]
            for j, r in enumerate(rows):
                if r.shape[0] == 0:
                    continue
                w.add_episode(
                    {"observation.state": r[:, :3], "action": r[:, 4:5], "cost": r[:, 3]},
                    task=f"assisted walking, training trial {t}",
                    metadata={"trial": t, "walker": j if group == "learning" else n + j,
                              "subject": int(res.subject_ids[j % n]), "group": group})
    from gaitdata.lerobot import Dataset

    return Dataset.open(root)


def stride_tuples(ds: Any, cfg: Any = None, *, cycles: Any = None) -> Any:
    """The ``ankle-aan.tuples`` hook: tuples (x = S(k−1), u = d_k, cost = r(k), x' = S(k)) of a
    stride dataset (:func:`write_stride_dataset`) as a :class:`~gaitdata.tuples.TupleSet`;
    ``cfg`` and ``cycles`` are not used (a frame is already a stride)."""
    from gaitdata.lerobot import dataset_sha256
    from gaitdata.tuples import TupleSet
    from replay.systems.ankle_aan.problem import ACTION_NAMES, STATE_NAMES, STATE_UNITS

    need = {"observation.state": list(STATE_NAMES), "action": list(ACTION_NAMES),
            "cost": ["stride_cost"]}
    bad = [f"{ds.root}: feature {k!r} with dimensions {v} is missing (found "
           f"{ds.dim_names(k) if k in ds.features else 'none'}); expected an ankle-aan stride "
           "dataset (replay.systems.ankle_aan.record.write_stride_dataset)"
           for k, v in need.items() if k not in ds.features or ds.dim_names(k) != v]
    if bad:
        raise ConfigError(bad)
    x = ds.to_numpy("observation.state").astype(np.float64)
    u = ds.to_numpy("action").reshape(-1, 1).astype(np.float64)
    c = ds.to_numpy("cost").reshape(-1).astype(np.float64)
    ep = ds.to_numpy("episode_index").reshape(-1)
    same = ep[1:] == ep[:-1]  # pairs (k-1, k) inside one episode
    if not same.any():
        raise ConfigError(f"{ds.root}: no episode has two strides; no tuples to build")
    return TupleSet(x=x[:-1][same], u=u[1:][same], x_next=x[1:][same],
                    state_names=list(STATE_NAMES), action_names=list(ACTION_NAMES),
                    episode=ep[1:][same].astype(np.int64), cost=c[1:][same],
                    state_units=list(STATE_UNITS), action_units=["rad"],
                    provenance={"dataset": str(ds.root), "dataset_sha256": dataset_sha256(ds.root),
                                "frame": "one frame per stride"})
