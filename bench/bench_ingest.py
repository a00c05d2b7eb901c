"""Ingest benchmark: bag -> LeRobot dataset against rosbags raw iteration and full deserialisation.

Generates (into a temporary folder, never committed) a prosthesis-like log — JointState 4 joints at
500 Hz, WrenchStamped 1 kHz, Imu 400 Hz, Float64MultiArray 100 Hz (2,000 msg/s; 1,000,000 messages
is 8.3 min of recording) — as ROS 1, ROS 2 sqlite3 and ROS 2 mcap, then measures side by side,
each in a fresh subprocess (so peak RSS is per measurement):

* ``raw``: rosbags iterating the raw message bytes (no decoding) — the floor of any reader;
* ``deser``: rosbags deserialising every message (what a per-message Python reader pays);
* ``ingest``: ``gaitdata.ingest`` end to end (read + align + write a finished dataset) with a
  mapping of 11 dimensions over all four topics;
* ``ingest x3``: the same file given three times (peak memory must not grow with the file count).

Usage: ``python bench/bench_ingest.py [--messages 1000000] [--formats ros1,sqlite3,mcap]``.
The target (issue 3) is ingest msg/s > deser msg/s on every format.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "gaitdata"))
sys.path.insert(0, str(REPO))

MAPPING: dict[str, Any] = {
    "fps": 100,
    "task": "benchmark walking",
    "robot_type": "knee_prosthesis",
    "clock": "header",
    "features": {
        "observation.state": {
            "knee_angle": {
                "topic": "/knee/joint_states",
                "field": "position",
                "key": "knee",
                "unit": "rad",
            },
            "knee_velocity": {
                "topic": "/knee/joint_states",
                "field": "velocity",
                "key": "knee",
                "unit": "rad/s",
            },
            "ankle_angle": {"topic": "/knee/joint_states", "field": "position[1]", "unit": "rad"},
            "load_z": {
                "topic": "/load_cell",
                "field": "wrench.force.z",
                "scale": -1.0,
                "unit": "N",
            },
            "load_x": {"topic": "/load_cell", "field": "wrench.force.x", "unit": "N"},
            "gyro_y": {"topic": "/imu", "field": "angular_velocity.y", "unit": "rad/s"},
            "acc_x": {"topic": "/imu", "field": "linear_acceleration.x", "unit": "m/s^2"},
            "acc_z": {"topic": "/imu", "field": "linear_acceleration.z", "unit": "m/s^2"},
        },
        "action": {
            "stiffness": {"topic": "/impedance", "field": "data[0]", "interp": "hold"},
            "damping": {"topic": "/impedance", "field": "data[1]", "interp": "hold"},
            "theta_eq": {"topic": "/impedance", "field": "data[2]", "interp": "hold"},
        },
    },
}


def _maxrss_mb() -> float:
    """Peak resident memory of this process (MB). Linux keeps ``ru_maxrss`` across ``exec`` (a
    child would report its parent's peak), so ``VmHWM`` of /proc is used where it exists."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _phase(kind: str, fmt: str, paths: list[Path], out: Path) -> dict[str, float]:
    """One measurement, run in a fresh interpreter."""
    t0 = time.perf_counter()
    count = 0
    if kind in ("raw", "deser"):
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore

        store = get_typestore(Stores.ROS2_HUMBLE)
        for p in paths:
            with AnyReader([p], default_typestore=store) as reader:
                if kind == "raw":
                    for _c, _t, _raw in reader.messages():
                        count += 1
                else:
                    for c, _t, raw in reader.messages():
                        reader.deserialize(raw, c.msgtype)
                        count += 1
    else:
        from gaitdata.pipeline import ingest

        ds = ingest([str(p) for p in paths], mapping=MAPPING, out=out, progress=False)
        count = -1 if ds.num_frames <= 0 else 0
    return {"seconds": time.perf_counter() - t0, "count": float(count), "maxrss_mb": _maxrss_mb()}


def _run_phase(kind: str, fmt: str, paths: list[Path], out: Path) -> dict[str, float]:
    cmd = [
        sys.executable,
        __file__,
        "--phase",
        kind,
        "--fmt",
        fmt,
        "--out",
        str(out),
        *map(str, paths),
    ]
    res = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if res.returncode != 0:
        raise SystemExit(f"phase {kind} {fmt} failed:\n{res.stderr}")
    result: dict[str, float] = json.loads(res.stdout.strip().splitlines()[-1])
    return result


def _copies(path: Path, k: int) -> list[Path]:
    """``k`` distinct paths with the same content (hard links: no extra disk)."""
    out = [path]
    for i in range(1, k):
        dst = path.with_name(f"{path.stem}_copy{i}{path.suffix}")
        if path.is_dir():
            dst.mkdir()
            for f in path.iterdir():
                os.link(f, dst / f.name)
        else:
            os.link(path, dst)
        out.append(dst)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--messages", type=int, default=1_000_000, help="messages per bag (default 1e6)"
    )
    ap.add_argument("--formats", default="ros1,sqlite3,mcap")
    ap.add_argument("--phase", help=argparse.SUPPRESS)
    ap.add_argument("--fmt", help=argparse.SUPPRESS)
    ap.add_argument("--out", help=argparse.SUPPRESS)
    ap.add_argument("paths", nargs="*", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.phase:
        print(
            json.dumps(_phase(args.phase, args.fmt, [Path(p) for p in args.paths], Path(args.out)))
        )
        return 0

    from bagfactory import write_bag

    duration_s = args.messages / 2000.0
    formats = [f.strip() for f in args.formats.split(",") if f.strip()]
    print(
        f"benchmark log: {args.messages:,} messages ({duration_s / 60:.1f} min at 2,000 msg/s), "
        f"formats {formats}"
    )
    rows: list[tuple[str, dict[str, dict[str, float]], int]] = []
    with tempfile.TemporaryDirectory(prefix="gaitdata-bench-") as tmp_s:
        tmp = Path(tmp_s)
        for fmt in formats:
            path = tmp / (f"log_{fmt}.bag" if fmt == "ros1" else f"log_{fmt}")
            t0 = time.perf_counter()
            write_bag(path, fmt, duration_s=duration_s, fast=True, max_messages=args.messages)
            size = sum(f.stat().st_size for f in ([path] if path.is_file() else path.iterdir()))
            print(f"  wrote {fmt}: {size / 1e6:.1f} MB in {time.perf_counter() - t0:.1f} s")
            res = {
                "raw": _run_phase("raw", fmt, [path], tmp / "o"),
                "deser": _run_phase("deser", fmt, [path], tmp / "o"),
                "ingest": _run_phase("ingest", fmt, [path], tmp / f"out_{fmt}"),
                "ingest x3": _run_phase("ingest", fmt, _copies(path, 3), tmp / f"out3_{fmt}"),
            }
            n = int(res["raw"]["count"])
            rows.append((fmt, res, n))
            for p in tmp.glob("out*"):
                shutil.rmtree(p)
            for p in tmp.glob(f"{path.stem}*"):
                if p.is_dir():
                    shutil.rmtree(p)
                else:
                    p.unlink()
    print()
    head = f"{'format':8} {'messages':>9} | {'raw msg/s':>10} {'deser msg/s':>11} "
    head += f"{'ingest msg/s':>12} | "
    head += f"{'ingest/deser':>12} {'ingest/raw':>10} | {'RSS MB 1 file':>13} {'3 files':>8}"
    print(head)
    print("-" * len(head))
    for fmt, res, n in rows:
        rate = {k: (n * (3 if k == "ingest x3" else 1)) / v["seconds"] for k, v in res.items()}
        print(
            f"{fmt:8} {n:>9,} | {rate['raw']:>10,.0f} {rate['deser']:>11,.0f} "
            f"{rate['ingest']:>12,.0f} | "
            f"{rate['ingest'] / rate['deser']:>11.2f}x {rate['ingest'] / rate['raw']:>9.2f}x | "
            f"{res['ingest']['maxrss_mb']:>13.0f} {res['ingest x3']['maxrss_mb']:>8.0f}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
