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

Speed: fixed-layout messages are serialised columnar with numpy (:mod:`replay.bags`): one
message is serialised by the rosbags typestore with sentinel values, the sentinels' byte offsets
are located, and every message's bytes are filled in an (n, size) uint8 array (checked against
the typestore's own serialiser for the first message of every topic).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from replay.bags import (
    DEFAULT_START_NS,
    FORMATS,
    Layout,
    Payload,
    float64_array_layout,
    layout,
    stamp_fields,
    typestore,
    verify_first,
    write_payload,
)
from replay.systems.knee_fsm.physics import SAFE_RANGE, KneeFSMBatch, SimConfig
from replay.systems.knee_fsm.protocol import BehaviourPolicy

__all__ = ["FORMATS", "RecordSummary", "record_sessions"]

TOPICS: dict[str, str] = {
    "/knee/joint_states": "sensor_msgs/msg/JointState",
    "/load_cell": "geometry_msgs/msg/WrenchStamped",
    "/impedance": "std_msgs/msg/Float64MultiArray",
    "/fsm/state": "std_msgs/msg/Int32",
}
LOAD_RATE_HZ = 1000.0
IMPEDANCE_REPUBLISH_HZ = 10.0
FSM_RATE_HZ = 50.0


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
# Columnar serialisation of the four topics' fixed-layout messages (replay.bags).


def _layouts(store: Any, ros1: bool) -> dict[str, Layout]:
    """Templates for the four topics' message types in ``store`` (a rosbags typestore)."""
    t = store.types
    ser: Callable[[object, str], bytes]
    ser = store.serialize_ros1 if ros1 else store.serialize_cdr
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

    def int32(f: list[float], i: list[int]) -> object:
        return t["std_msgs/msg/Int32"](data=i[0])

    sec_fields = {"sec": "<i4" if not ros1 else "<u4", "nanosec": "<u4"}
    out = {
        "/knee/joint_states": layout(
            joint,
            {**sec_fields, "position": "<f8", "velocity": "<f8", "effort": "<f8"},
            lambda m: ser(m, "sensor_msgs/msg/JointState"),
        ),
        "/load_cell": layout(
            wrench,
            {**sec_fields, "force_z": "<f8"},
            lambda m: ser(m, "geometry_msgs/msg/WrenchStamped"),
        ),
        "/fsm/state": layout(int32, {"data": "<i4"}, lambda m: ser(m, "std_msgs/msg/Int32")),
    }
    # Float64MultiArray: 12 consecutive doubles
    out["/impedance"] = float64_array_layout(store, 12, ros1)
    return out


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
    ros1 = fmt == "bag"
    store = typestore(fmt)
    layouts = _layouts(store, ros1)
    payload: Payload = {}
    for topic, values in merged.items():
        t_ns = values["t"]
        vals = dict(values)
        if topic in ("/knee/joint_states", "/load_cell"):
            vals.update(stamp_fields(t_ns))
        rows = layouts[topic].pack(len(t_ns), vals)
        payload[topic] = (rows, t_ns)
    verify_first(store, ros1, payload, TOPICS)
    write_payload(out, fmt, store, payload, TOPICS)
