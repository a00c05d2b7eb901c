"""Ingest benchmark: bag -> LeRobot dataset against rosbags raw iteration and full deserialisation.

Generates (into a temporary folder, never committed) a prosthesis-like log — JointState 4 named
joints at 500 Hz, WrenchStamped 1 kHz, Imu 400 Hz, Float64MultiArray 100 Hz and TFMessage
(2 transforms) 100 Hz (2,100 msg/s; 1,000,000 messages is 7.9 min of recording) — as ROS 1,
ROS 2 sqlite3 and ROS 2 mcap, then measures side by side, each in a fresh subprocess (so peak RSS
is per measurement):

* ``raw``: rosbags iterating the raw message bytes (no decoding) — the floor of any reader;
* ``deser``: rosbags deserialising every message (what a per-message Python reader pays);
* ``ingest``: ``gaitdata.ingest`` end to end (read + align + write a finished dataset) with a
  mapping of 12 dimensions over all five topics, the variable-layout types included (JointState
  by name key, Float64MultiArray elements, a TFMessage transform);
* ``ingest x3``: the same file given three times (peak memory must not grow with the file count).

``--repeat N`` runs the four measurements N times, interleaved (the machine's load hits all of
them alike), and reports the median time and median peak RSS of each.

What each side is charged (the comparison is of wall-clock seconds, one file from the page cache):
the clock starts in a fresh interpreter, before either side's imports, and stops when the side is
done. ``raw`` pays importing rosbags, ``get_typestore``, opening the bag (metadata, connections,
the file's message definitions) and handing out every message of every topic in time order;
``ingest`` pays importing gaitdata (and pyarrow / pandas for the writer, which pyarrow imports on
its first conversion), validating the mapping against the file, the sources' sha256 (provenance),
reading and decoding the mapped topics (here: every message), sorting, aligning to 100 Hz,
writing data / episodes parquet, stats and metadata, and opening the finished dataset. Our side
runs three helper threads where they help (hashing, the writer's imports, sqlite page reading
ahead of the decoder), rosbags' reader runs in one; both run under the same load. Every phase
runs with bytecode caches (in a private prefix, warmed by one unmeasured round on a small log):
a sandbox exporting PYTHONDONTWRITEBYTECODE would otherwise make only our side compile its
modules from source in every run, which an installed package never does.

Usage: ``python bench/bench_ingest.py [--messages 1000000] [--formats ros1,sqlite3,mcap]
[--repeat 3]``. Targets (issue 18): ingest / raw >= 1.0 and ingest / deser >= 3 on every format.

Measured (``--messages 1000000 --repeat 3``, medians; 2-core machine shared with other jobs,
load average 5.6-7.0 during the run, so single runs scatter by up to 2x and the ratios move with
the load):

=======  ==========  ============  ============  =============  ============  ==========
format   raw msg/s   deser msg/s   ingest msg/s  ingest/deser   ingest/raw    RSS MB 1/3
=======  ==========  ============  ============  =============  ============  ==========
ros1     98,663      38,524        333,436       8.66x          3.38x         224 / 256
sqlite3  309,366     62,128        415,135       6.68x          1.34x         271 / 318
mcap     210,386     42,707        334,009       7.82x          1.59x         225 / 255
=======  ==========  ============  ============  =============  ============  ==========

Where one sqlite3 ingest's CPU goes (1M messages, CPU seconds of all threads: 1.7-1.8 in total,
against 1.9-2.0 for rosbags' raw iteration; before the page reader and the vectorised identity
watch, 2.8-3.2): imports ~0.5 (numpy, rosbags' type system; pyarrow and the pandas it imports,
in a thread), reading and parsing the leaf pages ~0.35-0.4 (a thread), decoding ~0.25 (was 0.9:
JointState ``position[1]`` and TFMessage ``transforms[1]`` went message by message through the
same-layout path), sha256 of the source ~0.17 (a thread), validation ~0.04, sort + align + write
+ finalise + open ~0.17.

Each phase also reports its CPU seconds (every thread, ``getrusage``) and the table the CPU ratio
raw / ingest: on a machine whose load average exceeds its cores several times, wall times
scatter by 2-3x between runs of the same phase while CPU seconds stay within ~15 %. Issue 31
(``--messages 1000000 --formats sqlite3 --repeat 3``, 2026-12-23 23:00-23:10 UTC, load average
16-20 on the 2 shared cores): wall raw 18.2 / 9.4 / 24.2 s, ingest 7.4 / 16.9 / 23.6 s (medians:
1.08x); CPU raw 2.50 / 2.78 / 2.45 s, ingest 2.21 / 1.95 / 1.94 s (medians: 1.28x, target 1.5x
not met). Of the ingest's ~2 CPU seconds, ~0.4 were importing pandas, which pyarrow imports on
the first ``pa.array`` of the writer (its pandas shim checks every input for pandas types).
Since the writer builds its arrays from numpy buffers (no pandas) and the page parse runs in 2
MB slices (2026-12-24 01:38-01:50 UTC, all formats, ``--repeat 3``, load average 5.4-8.4): CPU
raw / ingest 5.13x (ROS 1), 1.32x (sqlite3: ingest 1.52-1.56 s, raw 1.97-2.15 s; target 1.5x
not met), 3.34x (MCAP); wall ingest / raw 5.44x, 1.28x, 3.81x (bench/RESULTS.md).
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
            "foot_x": {
                "topic": "/tf",
                "field": "transforms[1].transform.translation.x",
                "unit": "m",
            },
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

        # the copies of ``ingest x3`` are the same content on purpose (memory must stay flat)
        ds = ingest(
            [str(p) for p in paths], mapping=MAPPING, out=out, progress=False,
            allow_duplicate=len(paths) > 1,
        )
        count = -1 if ds.num_frames <= 0 else 0
    seconds = time.perf_counter() - t0
    use = resource.getrusage(resource.RUSAGE_SELF)  # every thread, interpreter start included
    return {"seconds": seconds, "count": float(count), "maxrss_mb": _maxrss_mb(),
            "cpu_s": use.ru_utime + use.ru_stime}


def _env(tmp: Path) -> dict[str, str]:
    """The phases' environment: bytecode caches on, in a private prefix (a sandbox exporting
    PYTHONDONTWRITEBYTECODE would make every phase compile the project's modules from source,
    which an installed package never does; rosbags' own caches would not be affected)."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPYCACHEPREFIX"] = str(tmp / "pycache")
    return env


def _run_phase(
    kind: str, fmt: str, paths: list[Path], out: Path, env: dict[str, str]
) -> dict[str, float]:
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
    res = subprocess.run(cmd, capture_output=True, text=True, check=False, env=env)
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


KEYS = ("joint", "wrench", "imu", "impedance", "tf")
KINDS = ("raw", "deser", "ingest", "ingest x3")


def _median(runs: list[dict[str, float]]) -> dict[str, float]:
    """Per key, the median over the runs."""
    import statistics

    return {k: float(statistics.median(r[k] for r in runs)) for k in runs[0]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--messages", type=int, default=1_000_000, help="messages per bag (default 1e6)"
    )
    ap.add_argument("--formats", default="ros1,sqlite3,mcap")
    ap.add_argument("--repeat", type=int, default=1, help="runs per measurement (median)")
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

    duration_s = args.messages / 2100.0
    formats = [f.strip() for f in args.formats.split(",") if f.strip()]
    print(
        f"benchmark log: {args.messages:,} messages ({duration_s / 60:.1f} min at 2,100 msg/s), "
        f"formats {formats}, median of {args.repeat} run(s)"
    )
    rows: list[tuple[str, dict[str, dict[str, float]], int]] = []
    with tempfile.TemporaryDirectory(prefix="gaitdata-bench-") as tmp_s:
        tmp = Path(tmp_s)
        env = _env(tmp)
        for fmt in formats:  # warm-up: every phase once on a small log (fills the caches)
            small = tmp / (f"warm_{fmt}.bag" if fmt == "ros1" else f"warm_{fmt}")
            write_bag(small, fmt, duration_s=2.0, fast=True, max_messages=4000, keys=KEYS)
            for kind in KINDS:
                _run_phase(kind.split()[0], fmt, [small], tmp / "out", env)
                shutil.rmtree(tmp / "out", ignore_errors=True)
        for fmt in formats:
            path = tmp / (f"log_{fmt}.bag" if fmt == "ros1" else f"log_{fmt}")
            t0 = time.perf_counter()
            write_bag(
                path, fmt, duration_s=duration_s, fast=True, max_messages=args.messages, keys=KEYS
            )
            size = sum(f.stat().st_size for f in ([path] if path.is_file() else path.iterdir()))
            print(f"  wrote {fmt}: {size / 1e6:.1f} MB in {time.perf_counter() - t0:.1f} s")
            copies = _copies(path, 3)
            runs: dict[str, list[dict[str, float]]] = {k: [] for k in KINDS}
            for _ in range(args.repeat):
                for kind in KINDS:
                    srcs = copies if kind == "ingest x3" else [path]
                    runs[kind].append(_run_phase(kind.split()[0], fmt, srcs, tmp / "out", env))
                    if (tmp / "out").exists():
                        shutil.rmtree(tmp / "out")
            res = {k: _median(v) for k, v in runs.items()}
            n = int(res["raw"]["count"])
            rows.append((fmt, res, n))
            times = {k: "/".join(f"{r['seconds']:.2f}" for r in v) for k, v in runs.items()}
            print(f"  {fmt} seconds per run: " + ", ".join(f"{k} {t}" for k, t in times.items()))
            cpus = {k: "/".join(f"{r['cpu_s']:.2f}" for r in v) for k, v in runs.items()}
            print(f"  {fmt} CPU seconds per run (all threads): "
                  + ", ".join(f"{k} {t}" for k, t in cpus.items()))
            for p in tmp.glob(f"{path.stem}*"):
                if p.is_dir():
                    shutil.rmtree(p)
                else:
                    p.unlink()
    print()
    head = f"{'format':8} {'messages':>9} | {'raw msg/s':>10} {'deser msg/s':>11} "
    head += f"{'ingest msg/s':>12} | "
    head += f"{'ingest/deser':>12} {'ingest/raw':>10} {'CPU raw/ingest':>14} | "
    head += f"{'RSS MB 1 file':>13} {'3 files':>8}"
    print(head)
    print("-" * len(head))
    for fmt, res, n in rows:
        rate = {k: (n * (3 if k == "ingest x3" else 1)) / v["seconds"] for k, v in res.items()}
        print(
            f"{fmt:8} {n:>9,} | {rate['raw']:>10,.0f} {rate['deser']:>11,.0f} "
            f"{rate['ingest']:>12,.0f} | "
            f"{rate['ingest'] / rate['deser']:>11.2f}x {rate['ingest'] / rate['raw']:>9.2f}x "
            f"{res['raw']['cpu_s'] / res['ingest']['cpu_s']:>13.2f}x | "
            f"{res['ingest']['maxrss_mb']:>13.0f} {res['ingest x3']['maxrss_mb']:>8.0f}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
