"""Simulated data-collection sessions written as real ROS bags (ROS 2 mcap / sqlite3, ROS 1).

:func:`record_sessions` walks one simulated subject (or, with ``subjects``, one subject per
session) through ``sessions`` data-collection sessions (the paper collected its offline tuples in
two, from one person): each starts from its own initial impedance inside
:data:`.physics.SAFE_RANGE` (an acclimation block), then :class:`BehaviourPolicy`
updates the impedance ``updates`` times, each update taking effect at a heel strike and held for
``cycles_per_update`` cycles (7 by default: the paper averaged each tuple's states over 7 cycles).

ONE bag per call. The sessions are consecutive in that bag, separated by a silence of ``gap_s``
(5 s) on every topic, so ``episode_gap_s`` = 1 s in the recipe (datasets/knee-fsm-sim/mapping.toml)
splits them into one episode each. Topics (header stamps = simulation time from ``start_ns``; log
time = header stamp + 0.2 ms, a transport latency):

- ``/knee/joint_states`` sensor_msgs/JointState at every integration step (>= 500 Hz): name
  ["knee"], position [rad], velocity [rad/s], effort [N·m] (the applied prosthesis torque);
- ``/load_cell`` geometry_msgs/WrenchStamped at 1 kHz: wrench.force.z = −(vertical load) in N
  (compression negative, as a pylon load cell reads it), the other components 0;
- ``/impedance`` std_msgs/Float64MultiArray: the 12 parameters in
  :data:`.problem.ACTION_NAMES` order, SI, at the session start, at every update, and
  re-published at 10 Hz (so that a long hold is not mistaken for a recording gap);
- ``/fsm/state`` std_msgs/Int32: :data:`.problem.PHASE_STATE` code at every transition and at
  50 Hz.

Output: ``fmt="mcap"`` or ``"db3"`` with a path ending in ``.mcap`` / ``.db3`` writes a bare
storage file; any other path becomes a ROS 2 bag folder (metadata.yaml + storage file).
``fmt="bag"`` writes a ROS 1 bag file. Writing is atomic (temporary sibling, then rename).

Speed: fixed-layout messages are serialised columnar with numpy: one message is serialised by the
rosbags typestore with sentinel values, the sentinels' byte offsets are located, and every
message's bytes are filled in an (n, size) uint8 array (checked against the typestore's own
serialiser for the first message of every topic).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError, SourceError
from replay.systems.knee_fsm.behaviour import BehaviourPolicy
from replay.systems.knee_fsm.physics import SAFE_RANGE, KneeFSMBatch, SimConfig

__all__ = ["FORMATS", "RecordSummary", "record_sessions"]

FORMATS: tuple[str, ...] = ("mcap", "db3", "bag")
TOPICS: dict[str, str] = {
    "/knee/joint_states": "sensor_msgs/msg/JointState",
    "/load_cell": "geometry_msgs/msg/WrenchStamped",
    "/impedance": "std_msgs/msg/Float64MultiArray",
    "/fsm/state": "std_msgs/msg/Int32",
}
LOAD_RATE_HZ = 1000.0
IMPEDANCE_REPUBLISH_HZ = 10.0
FSM_RATE_HZ = 50.0
LATENCY_NS = 200_000
DEFAULT_START_NS = 1_700_000_000_000_000_000


@dataclass
class RecordSummary:
    """What :func:`record_sessions` wrote."""

    path: Path
    fmt: str
    sessions: int
    updates: int
    cycles_per_update: int
    subject: int
    seed: int
    messages: dict[str, int]
    session_start_ns: list[int]
    session_end_ns: list[int]
    duration_s: float
    impedance: list[NDArray[np.float64]] = field(repr=False)
    """Per session the schedule (updates + 1, 12) SI: the initial set, then after each update."""
    errors: list[NDArray[np.float64]] = field(repr=False)
    """Per session the per-block mean errors (updates + 1, 8)."""
    subjects: list[int] = field(default_factory=list)
    """The subject id of each session."""

    def to_dict(self) -> dict[str, Any]:
        """The JSON summary ``gait simulate --json`` prints."""
        return {
            "path": str(self.path),
            "format": self.fmt,
            "sessions": self.sessions,
            "updates": self.updates,
            "cycles_per_update": self.cycles_per_update,
            "subject": self.subject,
            "subjects": self.subjects or [self.subject] * self.sessions,
            "seed": self.seed,
            "messages": self.messages,
            "session_start_ns": self.session_start_ns,
            "session_end_ns": self.session_end_ns,
            "duration_s": self.duration_s,
        }

    def lines(self) -> list[str]:
        """What ``gait simulate`` prints."""
        ids = self.subjects or [self.subject]
        who = (
            f"subject {ids[0]}"
            if len(set(ids)) == 1
            else f"subjects {', '.join(str(i) for i in ids)}"
        )
        return [
            f"wrote {self.path} ({self.fmt}): {self.sessions} session(s) of {who}, "
            f"{self.updates} update(s) x {self.cycles_per_update} cycles, "
            f"{self.duration_s:.1f} s",
            *(f"  {topic}: {n} messages" for topic, n in self.messages.items()),
        ]


# ---------------------------------------------------------------------------------------------
# Columnar serialisation of fixed-layout messages.

_F64_SENTINELS = [float(v) for v in (1.1e-300, 2.2e-300, 3.3e-300, 4.4e-300, 5.5e-300, 6.6e-300)]
_I32_SENTINELS = [0x1A2B3C01, 0x1A2B3C02, 0x1A2B3C03]


class _Layout:
    """Byte template of one message type + offsets of its variable scalars."""

    def __init__(self, template: bytes, offsets: dict[str, tuple[int, str]]) -> None:
        self.template = np.frombuffer(template, dtype=np.uint8)
        self.size = len(template)
        self.offsets = offsets

    def pack(self, n: int, values: dict[str, NDArray[Any]]) -> NDArray[np.uint8]:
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


def _layout(
    make: Callable[[list[float], list[int]], object],
    fields: dict[str, str],
    serialize: Callable[[object], bytes],
) -> _Layout:
    """Serialise ``make(f64_sentinels, i32_sentinels)`` and locate each named sentinel."""
    msg = make(_F64_SENTINELS, _I32_SENTINELS)
    buf = bytes(serialize(msg))
    offsets: dict[str, tuple[int, str]] = {}
    fi = ii = 0
    for name, dt in fields.items():
        if dt == "<f8":
            offsets[name] = (_find(buf, np.float64(_F64_SENTINELS[fi]).tobytes(), name), dt)
            fi += 1
        else:
            offsets[name] = (_find(buf, np.array(_I32_SENTINELS[ii], dtype=dt).tobytes(), name), dt)
            ii += 1
    return _Layout(buf, offsets)


def _layouts(typestore: Any, ros1: bool) -> dict[str, _Layout]:
    """Templates for the four topics' message types in ``typestore``."""
    t = typestore.types
    ser: Callable[[object, str], bytes]
    ser = typestore.serialize_ros1 if ros1 else typestore.serialize_cdr
    Time = t["builtin_interfaces/msg/Time"]

    def header(i: list[int]) -> object:
        stamp = Time(sec=i[0], nanosec=i[1])
        if ros1:
            return t["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id="knee")
        return t["std_msgs/msg/Header"](stamp=stamp, frame_id="knee")

    def joint(f: list[float], i: list[int]) -> object:
        return t["sensor_msgs/msg/JointState"](
            header=header(i),
            name=["knee"],
            position=np.array([f[0]]),
            velocity=np.array([f[1]]),
            effort=np.array([f[2]]),
        )

    def wrench(f: list[float], i: list[int]) -> object:
        v3 = t["geometry_msgs/msg/Vector3"]
        return t["geometry_msgs/msg/WrenchStamped"](
            header=header(i),
            wrench=t["geometry_msgs/msg/Wrench"](
                force=v3(x=0.0, y=0.0, z=f[0]), torque=v3(x=0.0, y=0.0, z=0.0)
            ),
        )

    def multi(f: list[float], i: list[int]) -> object:
        layout = t["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0)
        data = np.array([f[k % 6] for k in range(12)])
        return t["std_msgs/msg/Float64MultiArray"](layout=layout, data=data)

    def int32(f: list[float], i: list[int]) -> object:
        return t["std_msgs/msg/Int32"](data=i[0])

    sec_fields = {"sec": "<i4" if not ros1 else "<u4", "nanosec": "<u4"}
    out = {
        "/knee/joint_states": _layout(
            joint,
            {**sec_fields, "position": "<f8", "velocity": "<f8", "effort": "<f8"},
            lambda m: ser(m, "sensor_msgs/msg/JointState"),
        ),
        "/load_cell": _layout(
            wrench,
            {**sec_fields, "force_z": "<f8"},
            lambda m: ser(m, "geometry_msgs/msg/WrenchStamped"),
        ),
        "/fsm/state": _layout(int32, {"data": "<i4"}, lambda m: ser(m, "std_msgs/msg/Int32")),
    }
    # Float64MultiArray: 12 consecutive doubles (the sentinel pattern repeats, so locate the block)
    probe = multi(_F64_SENTINELS, _I32_SENTINELS)
    buf = bytes(ser(probe, "std_msgs/msg/Float64MultiArray"))
    first = np.array([_F64_SENTINELS[k % 6] for k in range(12)]).tobytes()
    off = buf.find(first)
    if off < 0:
        raise SourceError("record: cannot locate Float64MultiArray.data in the serialised template")
    out["/impedance"] = _Layout(buf, {f"d{k}": (off + 8 * k, "<f8") for k in range(12)})
    return out


def _stamp_fields(t_ns: NDArray[np.int64]) -> dict[str, NDArray[Any]]:
    return {
        "sec": (t_ns // 1_000_000_000).astype(np.int64),
        "nanosec": (t_ns % 1_000_000_000).astype(np.int64),
    }


# ---------------------------------------------------------------------------------------------


def _simulate(
    sessions: int,
    updates: int,
    cycles_per_update: int,
    seed: int,
    subjects: Sequence[int],
    config: SimConfig,
) -> tuple[
    list[dict[str, NDArray[np.float64]]], list[NDArray[np.float64]], list[NDArray[np.float64]]
]:
    """Run the sessions (in one batch, session s walked by ``subjects[s]``) -> per-session
    high-rate arrays. Initial sets and behaviour seeds come from
    ``SeedSequence(seed, spawn_key=(subjects[0], 7))`` (one subject: as before subjects existed)."""
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(int(subjects[0]), 7)))
    imp = rng.uniform(SAFE_RANGE[:, 0], SAFE_RANGE[:, 1], size=(sessions, 12))
    sim = KneeFSMBatch(sessions, seed=seed, config=config, subjects=[int(v) for v in subjects])
    policies = [BehaviourPolicy(seed=int(rng.integers(0, 2**31 - 1))) for _ in range(sessions)]
    blocks: list[dict[str, NDArray[np.float64]]] = []
    schedules = [imp.copy()]
    errs: list[NDArray[np.float64]] = []
    for k in range(updates + 1):
        if k > 0:
            x = errs[-1]
            u = np.stack([policies[s].act(x[s], imp[s]) for s in range(sessions)])
            imp = imp + u
            schedules.append(imp.copy())
        res, rec = sim.run_recorded(imp, cycles_per_update)
        errs.append(res.errors.mean(axis=1))
        blocks.append(rec)
    per_session = []
    for s in range(sessions):
        d = {
            key: np.concatenate([blk[key][s] for blk in blocks])
            for key in blocks[0]
            if key != "heel_strike_s"
        }
        d["heel_strike_s"] = np.concatenate(
            [blocks[0]["heel_strike_s"][s, :1]] + [blk["heel_strike_s"][s, 1:] for blk in blocks]
        )
        d["update_s"] = np.array([blk["heel_strike_s"][s, 0] for blk in blocks])
        d["end_s"] = np.array([blocks[-1]["heel_strike_s"][s, -1]])
        per_session.append(d)
    sched = np.stack(schedules, axis=1)  # (S, updates + 1, 12)
    err = np.stack(errs, axis=1)
    return per_session, [sched[s] for s in range(sessions)], [err[s] for s in range(sessions)]


def record_sessions(
    path: str | os.PathLike[str],
    *,
    sessions: int = 2,
    fmt: str = "mcap",
    seed: int = 0,
    updates: int = 35,
    cycles_per_update: int = 7,
    subject: int = 0,
    subjects: Sequence[int] | None = None,
    config: SimConfig | None = None,
    gap_s: float = 5.0,
    start_ns: int = DEFAULT_START_NS,
) -> RecordSummary:
    """Simulate ``sessions`` data-collection sessions of one subject and write them as ONE ROS bag.

    ``subjects`` (one id per session) walks each session with its own simulated person (training
    data from several people); it overrides ``subject``.

    See the module docstring for topics, rates, layout and the output path rules. Returns a
    :class:`RecordSummary` (message counts, session time spans, the impedance schedules and the
    per-block mean errors the behaviour policy saw). Raises :class:`ConfigError` for bad arguments
    and an existing output path.
    """
    out = Path(path)
    problems = []
    if fmt not in FORMATS:
        problems.append(f"record format {fmt!r}: expected one of {', '.join(FORMATS)}")
    if sessions < 1:
        problems.append(f"record sessions={sessions}: expected >= 1")
    if updates < 0:
        problems.append(f"record updates={updates}: expected >= 0")
    if cycles_per_update < 1:
        problems.append(f"record cycles_per_update={cycles_per_update}: expected >= 1")
    if not gap_s > 1.0:
        problems.append(f"record gap_s={gap_s}: expected > 1 s (the recipe's episode_gap_s)")
    if out.exists():
        problems.append(f"{out}: exists already; choose a new output path or remove it first")
    ids = [int(subject)] * int(sessions) if subjects is None else list(subjects)
    if subjects is not None and (
        len(ids) != sessions
        or any(isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 0 for v in ids)
    ):
        problems.append(
            f"record subjects={list(ids)!r}: expected {sessions} non-negative subject ids, one per "
            "session"
        )
    if problems:
        raise ConfigError(problems)
    cfg = config if config is not None else SimConfig()

    per_session, schedules, errors = _simulate(
        sessions, updates, cycles_per_update, seed, ids, cfg
    )

    # --- assemble every topic's time stamps and values -------------------------------------------
    cols: dict[str, list[dict[str, NDArray[Any]]]] = {k: [] for k in TOPICS}
    session_start, session_end = [], []
    offset_ns = int(start_ns)
    for s, d in enumerate(per_session):
        t_s = d["t_s"]
        base = offset_ns
        session_start.append(base)
        t_ns = base + np.round(t_s * 1e9).astype(np.int64)
        cols["/knee/joint_states"].append(
            {
                "t": t_ns,
                "position": d["knee_rad"],
                "velocity": d["knee_vel_rad_s"],
                "effort": d["torque_nm"],
            }
        )
        end_s = float(d["end_s"][0])
        t_load = np.arange(0.0, end_s, 1.0 / LOAD_RATE_HZ)
        load = np.interp(t_load, t_s, d["load_n"])
        cols["/load_cell"].append(
            {"t": base + np.round(t_load * 1e9).astype(np.int64), "force_z": -load}
        )
        # impedance: session start + each update + 10 Hz republish of the value in force
        upd = d["update_s"]
        rep = np.arange(0.0, end_s, 1.0 / IMPEDANCE_REPUBLISH_HZ)
        t_imp = np.unique(np.concatenate([upd, rep]))
        which = np.searchsorted(upd, t_imp, side="right") - 1
        vals = schedules[s][np.clip(which, 0, len(upd) - 1)]
        col: dict[str, NDArray[Any]] = {"t": base + np.round(t_imp * 1e9).astype(np.int64)}
        col.update({f"d{k}": vals[:, k] for k in range(12)})
        cols["/impedance"].append(col)
        # FSM state: transitions + 50 Hz
        ph = d["fsm_state"].astype(np.int64)
        change = np.flatnonzero(np.diff(ph) != 0) + 1
        t_per = np.arange(0.0, end_s, 1.0 / FSM_RATE_HZ)
        t_fsm = np.unique(np.concatenate([t_s[:1], t_s[change], t_per]))
        idx = np.clip(np.searchsorted(t_s, t_fsm, side="right") - 1, 0, len(ph) - 1)
        cols["/fsm/state"].append(
            {"t": base + np.round(t_fsm * 1e9).astype(np.int64), "data": ph[idx]}
        )
        end_ns = base + round(end_s * 1e9)
        session_end.append(end_ns)
        offset_ns = end_ns + round(gap_s * 1e9)

    merged = {k: {f: np.concatenate([c[f] for c in v]) for f in v[0]} for k, v in cols.items()}
    _write(out, fmt, merged)
    return RecordSummary(
        path=out,
        fmt=fmt,
        sessions=sessions,
        updates=updates,
        cycles_per_update=cycles_per_update,
        subject=int(ids[0]),
        seed=seed,
        messages={k: len(v["t"]) for k, v in merged.items()},
        session_start_ns=session_start,
        session_end_ns=session_end,
        duration_s=(session_end[-1] - session_start[0]) / 1e9,
        impedance=schedules,
        errors=errors,
        subjects=[int(v) for v in ids],
    )


def _write(out: Path, fmt: str, merged: dict[str, dict[str, NDArray[Any]]]) -> None:
    """Serialise and write all messages in time order, atomically."""
    from rosbags.typesys import Stores, get_typestore

    ros1 = fmt == "bag"
    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    layouts = _layouts(store, ros1)
    payload: dict[str, tuple[NDArray[np.uint8], NDArray[np.int64]]] = {}
    for topic, values in merged.items():
        t_ns = values["t"]
        vals = dict(values)
        if topic in ("/knee/joint_states", "/load_cell"):
            vals.update(_stamp_fields(t_ns))
        rows = layouts[topic].pack(len(t_ns), vals)
        payload[topic] = (rows, t_ns)
    _verify_first(store, ros1, payload)
    write_payload(out, fmt, store, payload, TOPICS)


def write_payload(
    out: Path,
    fmt: str,
    store: Any,
    payload: dict[str, tuple[NDArray[np.uint8], NDArray[np.int64]]],
    types: dict[str, str],
) -> None:
    """Write serialised messages (topic -> (rows (n, size) uint8, t_ns)) as a bag, atomically.

    ``fmt`` and the output path rules as :func:`record_sessions`; ``types`` topic -> msg type.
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
    payload: dict[str, tuple[NDArray[np.uint8], NDArray[np.int64]]],
) -> tuple[list[str], NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    topics = list(payload)
    t_all = np.concatenate([payload[k][1] for k in topics])
    which = np.concatenate([np.full(len(payload[k][1]), i) for i, k in enumerate(topics)])
    local = np.concatenate([np.arange(len(payload[k][1])) for k in topics])
    order = np.lexsort((which, t_all))
    return topics, which[order], local[order], t_all[order]


def _emit(
    write: Callable[[Any, int, memoryview], None],
    conns: list[Any],
    payload: dict[str, tuple[NDArray[np.uint8], NDArray[np.int64]]],
) -> None:
    topics, which, local, t_all = _order(payload)
    views = [memoryview(payload[k][0].tobytes()) for k in topics]
    sizes = [payload[k][0].shape[1] for k in topics]
    for w, i, t in zip(which.tolist(), local.tolist(), t_all.tolist(), strict=True):
        size = sizes[w]
        write(conns[w], t + LATENCY_NS, views[w][i * size : (i + 1) * size])


def _write_ros2(
    bag_dir: Path,
    store: Any,
    payload: dict[str, tuple[NDArray[np.uint8], NDArray[np.int64]]],
    fmt: str,
    types: dict[str, str] = TOPICS,
) -> None:
    from rosbags.rosbag2 import StoragePlugin, Writer

    plugin = StoragePlugin.MCAP if fmt == "mcap" else StoragePlugin.SQLITE3
    with Writer(bag_dir, version=9, storage_plugin=plugin) as writer:
        conns = [writer.add_connection(k, types[k], typestore=store) for k in payload]
        _emit(writer.write, conns, payload)


def _write_ros1(
    path: Path, store: Any, payload: dict[str, tuple[NDArray[np.uint8], NDArray[np.int64]]],
    types: dict[str, str] = TOPICS,
) -> None:
    from rosbags.rosbag1 import Writer

    with Writer(path) as writer:
        conns = [writer.add_connection(k, types[k], typestore=store) for k in payload]
        _emit(writer.write, conns, payload)


def _verify_first(
    store: Any, ros1: bool, payload: dict[str, tuple[NDArray[np.uint8], NDArray[np.int64]]],
    types: dict[str, str] = TOPICS,
) -> None:
    """Each topic's first columnar message decodes to its stamp and re-serialises identically."""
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
