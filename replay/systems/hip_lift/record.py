"""Simulated hip-lift sessions written as real ROS bags (ROS 2 mcap / sqlite3, ROS 1).

:func:`record_sessions` runs ``sessions`` sessions of one simulated patient (the paper: five
demonstrations of ten gait cycles each) in one mode — ``"demonstration"`` (the therapist moves the
robot, K_d = 0), ``"imitation"`` (a policy drives it) or ``"unassisted"`` — and writes them into
ONE bag, consecutive, separated by ``gap_s`` (5 s) of silence so that the recipe's
``episode_gap_s`` = 1 s makes each session an episode. The affected (foot-drop) side is the left.

Topics (header stamps = simulation time from ``start_ns``; log time = stamp + 0.2 ms); frames:
``treadmill`` (x forward, z up, the hip's mean position at x = 0) and ``robot_base`` (the planar
robot's plane; y is the lift axis that the pulley turns into the harness's vertical):

- ``/markers/toe_left``, ``/markers/toe_right`` geometry_msgs/PointStamped at the tracker rate
  (``camera_hz``, 100 Hz): point.x forward (m), point.z toe height above the belt (m), with the
  tracker noise;
- ``/robot/ee_pose`` geometry_msgs/PoseStamped at ``record_hz`` (100 Hz; the robot is
  controlled at 500 Hz): position.x the held axis, position.y the lift axis x_r (m), orientation
  identity;
- ``/robot/joint_states`` sensor_msgs/JointState at ``record_hz``: ["joint_1", "joint_2"],
  position (rad), velocity (rad/s);
- ``/force_sensor`` geometry_msgs/WrenchStamped at ``record_hz``: wrench.force.y the lift-axis
  force on the end effector f_p (N; the therapist's hand minus the rope tension).
"""

from __future__ import annotations

import os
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
    layout,
    stamp_fields,
    typestore,
    verify_first,
    write_payload,
)
from replay.systems.hip_lift.physics import MODES, HipLiftBatch, HipLiftConfig, HipLiftRun, Policy

__all__ = ["TOPICS", "HipLiftRecordSummary", "record_sessions"]

TOPICS: dict[str, str] = {
    "/markers/toe_left": "geometry_msgs/msg/PointStamped",
    "/markers/toe_right": "geometry_msgs/msg/PointStamped",
    "/robot/ee_pose": "geometry_msgs/msg/PoseStamped",
    "/robot/joint_states": "sensor_msgs/msg/JointState",
    "/force_sensor": "geometry_msgs/msg/WrenchStamped",
}


@dataclass
class HipLiftRecordSummary:
    """What :func:`record_sessions` wrote (and the run behind it)."""

    path: Path
    fmt: str
    mode: str
    sessions: int
    cycles: int
    subject: int
    seed: int
    messages: dict[str, int]
    session_start_ns: list[int]
    duration_s: float
    run: HipLiftRun = field(repr=False)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (``gait simulate --json``)."""
        return {"path": str(self.path), "format": self.fmt, "mode": self.mode,
                "sessions": self.sessions, "cycles": self.cycles, "subject": self.subject,
                "seed": self.seed, "messages": self.messages,
                "session_start_ns": self.session_start_ns, "duration_s": self.duration_s}

    def lines(self) -> list[str]:
        """What ``gait simulate`` prints."""
        return [f"wrote {self.path} ({self.fmt}): {self.sessions} {self.mode} session(s) of "
                f"patient {self.subject}, {self.cycles} cycles each, {self.duration_s:.1f} s"
                ] + [f"  {t}: {n} messages" for t, n in self.messages.items()]


def _layouts(store: Any, ros1: bool) -> dict[str, Layout]:
    t = store.types
    ser = store.serialize_ros1 if ros1 else store.serialize_cdr
    time_t = t["builtin_interfaces/msg/Time"]

    def header(i: list[int], frame: str) -> object:
        stamp = time_t(sec=i[0], nanosec=i[1])
        if ros1:
            return t["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id=frame)
        return t["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)

    v3, pt = t["geometry_msgs/msg/Vector3"], t["geometry_msgs/msg/Point"]

    def point(f: list[float], i: list[int]) -> object:
        return t["geometry_msgs/msg/PointStamped"](
            header=header(i, "treadmill"), point=pt(x=f[0], y=0.0, z=f[1]))

    def pose(f: list[float], i: list[int]) -> object:
        q = t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)
        return t["geometry_msgs/msg/PoseStamped"](
            header=header(i, "robot_base"),
            pose=t["geometry_msgs/msg/Pose"](position=pt(x=f[0], y=f[1], z=0.0), orientation=q))

    def joints(f: list[float], i: list[int]) -> object:
        return t["sensor_msgs/msg/JointState"](
            header=header(i, "robot_base"), name=["joint_1", "joint_2"],
            position=np.array([f[0], f[1]]), velocity=np.array([f[2], f[3]]),
            effort=np.array([], dtype=np.float64))

    def wrench(f: list[float], i: list[int]) -> object:
        return t["geometry_msgs/msg/WrenchStamped"](
            header=header(i, "robot_base"),
            wrench=t["geometry_msgs/msg/Wrench"](force=v3(x=0.0, y=f[0], z=0.0),
                                                 torque=v3(x=0.0, y=0.0, z=0.0)))

    sec = {"sec": "<u4" if ros1 else "<i4", "nanosec": "<u4"}
    return {
        "/markers/toe_left": layout(point, {**sec, "x": "<f8", "z": "<f8"},
                                    lambda m: ser(m, TOPICS["/markers/toe_left"])),
        "/markers/toe_right": layout(point, {**sec, "x": "<f8", "z": "<f8"},
                                     lambda m: ser(m, TOPICS["/markers/toe_right"])),
        "/robot/ee_pose": layout(pose, {**sec, "x": "<f8", "y": "<f8"},
                                 lambda m: ser(m, TOPICS["/robot/ee_pose"])),
        "/robot/joint_states": layout(
            joints, {**sec, "p1": "<f8", "p2": "<f8", "v1": "<f8", "v2": "<f8"},
            lambda m: ser(m, TOPICS["/robot/joint_states"])),
        "/force_sensor": layout(wrench, {**sec, "fy": "<f8"},
                                lambda m: ser(m, TOPICS["/force_sensor"])),
    }


def record_sessions(
    path: str | os.PathLike[str],
    *,
    sessions: int = 5,
    mode: str = "demonstration",
    fmt: str = "mcap",
    seed: int = 0,
    cycles: int | None = None,
    subject: int = 0,
    config: HipLiftConfig | None = None,
    policy: Policy | None = None,
    gap_s: float = 5.0,
    start_ns: int = DEFAULT_START_NS,
) -> HipLiftRecordSummary:
    """Simulate ``sessions`` sessions of patient ``subject`` in ``mode`` and write ONE bag.

    See the module docstring for topics and rates; output path rules as
    :func:`replay.bags.write_payload`. :class:`ConfigError` for bad arguments or an existing output
    path.
    """
    out = Path(path)
    problems = []
    if fmt not in FORMATS:
        problems.append(f"record format {fmt!r}: expected one of {', '.join(FORMATS)}")
    if mode not in MODES:
        problems.append(f"record mode {mode!r}: expected one of {', '.join(MODES)}")
    if sessions < 1:
        problems.append(f"record sessions={sessions}: expected >= 1")
    if not gap_s > 1.0:
        problems.append(f"record gap_s={gap_s}: expected > 1 s (the recipe's episode_gap_s)")
    if mode == "imitation" and policy is None:
        problems.append("record mode 'imitation' needs a policy")
    if out.exists():
        problems.append(f"{out}: exists already; choose a new output path or remove it first")
    if problems:
        raise ConfigError(problems)
    batch = HipLiftBatch(sessions, seed=seed, config=config, subjects=[subject] * sessions)
    run = batch.run(mode, policy, cycles=cycles)
    tr = run.trace
    cols: dict[str, list[dict[str, NDArray[Any]]]] = {k: [] for k in TOPICS}
    starts: list[int] = []
    offset = int(start_ns)
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(subject, 11)))
    noise = batch.config.marker_noise_m
    for s in range(sessions):
        starts.append(offset)
        t_rec = offset + np.round(tr["t_s"][s] * 1e9).astype(np.int64)
        t_cam_s = tr["camera_t_s"][s]
        t_cam = offset + np.round(t_cam_s * 1e9).astype(np.int64)
        for topic, xkey, ykey in (("/markers/toe_left", "camera_toe_affected_x_m",
                                   "toe_affected_y_m"),
                                  ("/markers/toe_right", "camera_toe_sound_x_m", "toe_sound_y_m")):
            z = np.interp(t_cam_s, tr["t_s"][s], tr[ykey][s])
            z = z + noise * rng.standard_normal(z.shape)
            cols[topic].append({"t": t_cam, "x": tr[xkey][s], "z": z})
        cols["/robot/ee_pose"].append({"t": t_rec, "x": tr["robot_x_m"][s],
                                       "y": tr["robot_y_m"][s]})
        cols["/robot/joint_states"].append({
            "t": t_rec, "p1": tr["joint1_rad"][s], "p2": tr["joint2_rad"][s],
            "v1": tr["joint1_rad_s"][s], "v2": tr["joint2_rad_s"][s]})
        cols["/force_sensor"].append({"t": t_rec, "fy": tr["force_sensor_n"][s]})
        offset = int(t_rec[-1]) + round(gap_s * 1e9)
    merged = {k: {f: np.concatenate([c[f] for c in v]) for f in v[0]} for k, v in cols.items()}

    ros1 = fmt == "bag"
    store = typestore(fmt)
    layouts = _layouts(store, ros1)
    payload: Payload = {}
    for topic, values in merged.items():
        vals = dict(values)
        vals.update(stamp_fields(values["t"]))
        payload[topic] = (layouts[topic].pack(len(values["t"]), vals), values["t"])
    verify_first(store, ros1, payload, TOPICS)
    write_payload(out, fmt, store, payload, TOPICS)
    return HipLiftRecordSummary(
        path=out, fmt=fmt, mode=mode, sessions=sessions, cycles=run.heel_strike_s.shape[1] - 1,
        subject=subject, seed=seed, messages={k: len(v["t"]) for k, v in merged.items()},
        session_start_ns=starts, duration_s=(offset - starts[0]) / 1e9 - gap_s, run=run,
    )
