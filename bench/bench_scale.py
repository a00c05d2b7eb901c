"""Scale-out benchmark: 32 bags ingested on a dask LocalCluster (1, 2 workers) and the local pool.

Generates (into a temporary folder, never committed) one prosthesis-like ROS 2 MCAP log —
JointState 4 joints at 500 Hz, WrenchStamped 1 kHz, Imu 400 Hz, Float64MultiArray 100 Hz (2,000
msg/s) — and 31 hard-linked copies under other names (32 sources, the same work each), then
ingests them with the mapping of bench_ingest.py (11 dimensions over all four topics), side by
side, each in a fresh interpreter (so peak RSS is per measurement):

* ``local``:  ``gaitdata.ingest(workers=1)`` — one process, the anchor;
* ``pool-2``: ``gaitdata.ingest(workers=2)`` — the local process pool;
* ``dask-1``: ``gaitdata.ingest(cluster=client)`` on a LocalCluster of 1 worker process;
* ``dask-2``: the same with 2 worker processes (one thread each).

Each mode runs ``--rounds`` times, the modes interleaved (the machine is shared: medians over
rounds, every round printed). Per run: wall time of the ingest (cluster start-up, and a first
small ingest that warms the workers' imports as on a long-running cluster, reported apart),
files/s, messages/s, peak RSS (VmHWM) and CPU time of the coordinator and of each worker, and the
coordinator's state per episode (bytes of the episodes-table row + per-episode stats it holds,
measured on the result). Then the ratios dask-2 / dask-1 and dask-2 / local, and a memory probe:
peak RSS of reading + aligning one bag of ``--probe-s`` seconds and of twice that, for the
per-worker memory of one-hour bags
(bench/capacity_plan.md uses these numbers).

Usage: ``python bench/bench_scale.py [--bags 32] [--seconds 15] [--probe-s 60] [--json FILE]``.
The target (issue 16): 2 workers faster than 1 on 2 cores; equal datasets (the tests check that).
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "gaitdata"))
sys.path.insert(0, str(REPO / "bench"))
sys.path.insert(0, str(REPO))
if "--code" in sys.argv:  # a phase of --baseline: import gaitdata from that checkout
    sys.path.insert(0, sys.argv[sys.argv.index("--code") + 1])

MSG_PER_S = 2000
MODES = ("local", "pool-2", "dask-1", "dask-2")
BASE = "@base"  # suffix of a mode run with --baseline's code


def _mapping() -> dict[str, Any]:
    """bench_ingest.py's mapping without its /tf dimension (these bags have no /tf): the 11
    dimensions over the four topics the capacity plan was measured with."""
    import copy

    from bench_ingest import MAPPING

    m = copy.deepcopy(MAPPING)
    for dims in m["features"].values():
        for name in [k for k, d in dims.items() if d.get("topic") == "/tf"]:
            del dims[name]
    return m


def _vm_hwm_mb() -> float:
    """Peak resident memory of this process (MB), from /proc (ru_maxrss survives exec)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024.0
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _coordinator_bytes_per_episode(out: Path) -> float:
    """What the coordinator holds per episode: its episodes-table row (bounds, stats lists) and
    metadata, pickled (the live objects are of the same order)."""
    from gaitdata.lerobot import Dataset

    ds = Dataset.open(out)
    rows = ds._episodes_table.to_pylist()
    meta = [ds.episode_metadata(i) for i in range(ds.num_episodes)]
    return len(pickle.dumps((rows, meta))) / max(1, ds.num_episodes)


def _instrument_worker() -> bool:
    """On a worker: count the thread CPU of the files' own work — read + align
    (``process_file``), hashing (``hashed_info``), writing (``write_file_episodes``) — and the
    reads, so that the rest of the worker's CPU is the cluster's machinery (tasks, messages,
    event loop, monitors), measured inside the worker, not against another process."""
    import gaitdata.pipeline.cluster as pc
    import gaitdata.pipeline.files as pf
    import gaitdata.pipeline.hashing as ph

    pc.__dict__["_BENCH_WORK"] = {"cpu_s": 0.0, "reads": 0}

    def wrap(owner: Any, name: str, counts_read: bool) -> None:
        f = getattr(owner, name)
        f = getattr(f, "_bench_original", f)

        def timed(*a: Any, **k: Any) -> Any:
            c0 = time.thread_time()
            try:
                return f(*a, **k)
            finally:
                w = pc.__dict__["_BENCH_WORK"]
                w["cpu_s"] += time.thread_time() - c0
                w["reads"] += int(counts_read)

        timed._bench_original = f  # type: ignore[attr-defined]
        setattr(owner, name, timed)

    wrap(pf, "process_file", True)
    wrap(pf, "write_file_episodes", False)
    wrap(ph, "hashed_info", False)
    return True


def _worker_work() -> dict[str, float]:
    import gaitdata.pipeline.cluster as pc

    return {**pc.__dict__.get("_BENCH_WORK", {}), "process_cpu_s": time.process_time()}


def _phase(mode: str, paths: list[str], out: Path) -> dict[str, Any]:
    """One measurement, run in a fresh interpreter."""
    import gaitdata
    from gaitdata.pipeline import ingest

    MAPPING = _mapping()

    res: dict[str, Any] = {"mode": mode, "code": str(Path(gaitdata.__file__).parents[1])}
    mode = mode.removesuffix(BASE)
    loop_cpu = _time_loops(res)
    if mode.startswith("dask-"):
        from gaitdata.cluster import connect

        n = int(mode.split("-")[1])
        t0 = time.perf_counter()
        with connect(f"local:{n}") as session:
            res["startup_s"] = time.perf_counter() - t0
            # a long-running cluster's workers have imported the readers and writers: warm them
            # with a first small ingest (timed apart) before the measured one
            t0 = time.perf_counter()
            ingest(paths[: 2 * n], mapping=MAPPING, out=out.with_name(out.name + "_warm"),
                   progress=False, cluster=session.client,
                   allow_duplicate=True)
            res["warm_up_s"] = time.perf_counter() - t0
            shutil.rmtree(out.with_name(out.name + "_warm"))
            loop_cpu.clear()
            session.client.run(_instrument_worker)
            w0 = session.client.run(time.process_time)
            c0 = time.process_time()
            t1 = time.perf_counter()
            ds = ingest(paths, mapping=MAPPING, out=out, progress=False, cluster=session.client,
                        allow_duplicate=True)
            res["seconds"] = time.perf_counter() - t1
            res["coordinator_cpu_s"] = time.process_time() - c0
            w1 = session.client.run(time.process_time)
            res["worker_cpu_s"] = sorted(w1[k] - w0[k] for k in w0)
            work = session.client.run(_worker_work)
            res["worker_work_cpu_s"] = sum(v.get("cpu_s", 0.0) for v in work.values())
            res["worker_reads"] = int(sum(v.get("reads", 0) for v in work.values()))
            res["worker_rss_mb"] = sorted(session.client.run(_vm_hwm_mb).values())
    else:
        import resource

        workers = 2 if mode == "pool-2" else 1
        t0 = time.perf_counter()  # the same warm-up (a pool starts its processes per ingest)
        ingest(paths[:2], mapping=MAPPING, out=out.with_name(out.name + "_warm"), progress=False,
               workers=workers, allow_duplicate=True)
        res["warm_up_s"] = time.perf_counter() - t0
        shutil.rmtree(out.with_name(out.name + "_warm"))
        loop_cpu.clear()
        c0 = time.process_time()
        t1 = time.perf_counter()
        ds = ingest(paths, mapping=MAPPING, out=out, progress=False, workers=workers,
                    allow_duplicate=True)
        res["seconds"] = time.perf_counter() - t1
        res["coordinator_cpu_s"] = time.process_time() - c0
        if mode == "pool-2":  # the largest pool child (the pool has exited)
            kids = resource.getrusage(resource.RUSAGE_CHILDREN)
            res["worker_rss_mb"] = [kids.ru_maxrss / 1024]
            res["worker_cpu_s"] = [kids.ru_utime + kids.ru_stime]  # all children, both pools
    res["loop_cpu_s"] = sum(loop_cpu)
    # the serial validation pass the local path pays too (timed again, warm, the same work)
    from gaitdata.pipeline import load_mapping
    from gaitdata.pipeline.files import validate_sources

    c0 = time.process_time()
    validate_sources([Path(p) for p in paths], load_mapping(MAPPING), None)
    res["validate_cpu_s"] = time.process_time() - c0
    res["episodes"] = ds.num_episodes
    res["frames"] = ds.num_frames
    res["coordinator_rss_mb"] = _vm_hwm_mb()
    res["coordinator_bytes_per_episode"] = _coordinator_bytes_per_episode(out)
    return res


def _time_loops(res: dict[str, Any]) -> list[float]:
    """Wrap the ingest's per-file loop to time its CPU (this process, all threads), into the
    returned list: locally the reads, aligns, writes and hashes (``process_files`` +
    ``write_files`` + the wait for ``hash_sources`` of gaitdata.pipeline.run); on a cluster the
    coordinator's loop (``ingest_files``: scheduling, the in-process scheduler's work, adopting
    the parts) while the workers do the files."""
    import gaitdata.pipeline.cluster as pc
    import gaitdata.pipeline.run as pr

    spent: list[float] = []
    process_files, write_files, ingest_files = pr.process_files, pr.write_files, pc.ingest_files

    def timed_process(*a: Any, **k: Any) -> Any:
        it = process_files(*a, **k)
        c0 = time.process_time()
        first = next(it)  # read before write_files starts (its CPU is outside write_files)
        spent.append(time.process_time() - c0)
        yield first
        yield from it

    def timed(fn: Any) -> Any:
        def run(*a: Any, **k: Any) -> Any:
            c0 = time.process_time()
            try:
                return fn(*a, **k)
            finally:
                spent.append(time.process_time() - c0)
        return run

    hash_sources = pr.hash_sources

    class _TimedResult:  # the local path waits for its hashing thread outside both loops
        def __init__(self, fut: Any) -> None:
            self._fut = fut

        def result(self) -> Any:
            c0 = time.process_time()
            try:
                return self._fut.result()
            finally:
                spent.append(time.process_time() - c0)

    pr.hash_sources = lambda *a, **k: _TimedResult(hash_sources(*a, **k))  # type: ignore[assignment]
    pr.process_files = timed_process  # type: ignore[assignment]
    pr.write_files = timed(write_files)
    pc.ingest_files = timed(ingest_files)
    return spent


def _probe(path: str) -> dict[str, Any]:
    """Peak RSS of reading + aligning one file (what a worker holds per file in flight)."""
    from gaitdata.pipeline import load_mapping, process_file

    MAPPING = _mapping()

    before = _vm_hwm_mb()
    t0 = time.perf_counter()
    r = process_file(path, load_mapping(MAPPING))
    return {"seconds": time.perf_counter() - t0, "rss_mb": _vm_hwm_mb(), "import_rss_mb": before,
            "frames": sum(ep.n_frames for ep in r.episodes)}


def _run(args: list[str], code: str | None = None) -> dict[str, Any]:
    env = {**os.environ, "PYTHONPATH": code or str(REPO)}
    extra = ["--code", code] if code else []
    res = subprocess.run([sys.executable, __file__, *extra, *args], capture_output=True,
                         text=True, check=False, env=env)
    if res.returncode != 0:
        raise SystemExit(f"phase {args[:2]} failed:\n{res.stderr[-3000:]}")
    out: dict[str, Any] = json.loads(res.stdout.strip().splitlines()[-1])
    return out


def _per_file_costs(rounds: dict[str, list[dict[str, Any]]], n_files: int) -> dict[str, Any]:
    """What a dask mode costs per file beyond the in-process ingest, on each side, per round
    (the local run of the same round is the reference: the same load):

    workers:     (CPU of all workers during the ingest - CPU of the local per-file loop: read,
                 align, write, and the sha256 the workers also compute) / n
    coordinator: CPU of the coordinator's per-file loop on the cluster (``ingest_files``:
                 submitting, the LocalCluster's scheduler, which runs in this process, adopting
                 the parts) / n — its validation pass and finalise are the local path's too
    """
    out: dict[str, Any] = {}
    for mode, rs in rounds.items():
        if not mode.startswith("dask-"):
            continue
        w, c = [], []
        for r, loc in zip(rs, rounds["local"], strict=True):
            w.append(1e3 * (sum(r["worker_cpu_s"]) - loc["loop_cpu_s"]) / n_files)
            c.append(1e3 * r["loop_cpu_s"] / n_files)
        m = [1e3 * (sum(r["worker_cpu_s"]) - r["worker_work_cpu_s"]) / n_files
             for r in rs if "worker_work_cpu_s" in r]
        if m:
            out[mode + " machinery"] = {"ms": statistics.median(m), "ms_min": min(m),
                                        "ms_max": max(m), "ms_all": m,
                                        "reads": [r["worker_reads"] for r in rs]}
        out[mode] = {"workers_ms": statistics.median(w), "workers_ms_min": min(w),
                     "workers_ms_max": max(w), "coordinator_ms": statistics.median(c),
                     "coordinator_ms_min": min(c), "coordinator_ms_max": max(c),
                     "workers_ms_all": w, "coordinator_ms_all": c}
    return out


def _copies(path: Path, k: int) -> list[Path]:
    """``k`` distinct bag folders with the same content (hard links: no extra disk)."""
    out = [path]
    for i in range(1, k):
        dst = path.with_name(f"{path.name}_{i:03d}")
        dst.mkdir()
        for f in path.iterdir():
            os.link(f, dst / f.name)
        out.append(dst)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bags", type=int, default=32)
    ap.add_argument("--seconds", type=float, default=15.0, help="recording length of each bag")
    ap.add_argument("--probe-s", type=float, default=60.0, help="memory probe bag length")
    ap.add_argument("--rounds", type=int, default=3, help="runs per mode, interleaved (median)")
    ap.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    ap.add_argument("--modes", default=",".join(MODES),
                    help=f"comma-separated subset of {', '.join(MODES)}")
    ap.add_argument("--baseline", metavar="DIR",
                    help="a checkout of older code: its dask modes run too, interleaved "
                    "(mode@base), for before/after ratios on the same load")
    ap.add_argument("--no-probe", action="store_true", help="skip the memory probe")
    ap.add_argument("--code", help=argparse.SUPPRESS)
    ap.add_argument("--phase", help=argparse.SUPPRESS)
    ap.add_argument("--out", help=argparse.SUPPRESS)
    ap.add_argument("paths", nargs="*", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.phase == "probe":
        print(json.dumps(_probe(args.paths[0])))
        return 0
    if args.phase:
        print(json.dumps(_phase(args.phase, args.paths, Path(args.out))))
        return 0

    from bagfactory import write_bag

    msgs = round(args.seconds * MSG_PER_S)
    print(f"{args.bags} MCAP bags of {args.seconds:g} s ({msgs:,} messages each, "
          f"{args.bags * msgs:,} in all); {os.cpu_count()} CPU(s); load average "
          f"{os.getloadavg()[0]:.1f} at the start")
    results: dict[str, Any] = {"bags": args.bags, "seconds_per_bag": args.seconds,
                               "messages_per_bag": msgs, "load_avg_start": os.getloadavg()[0]}
    with tempfile.TemporaryDirectory(prefix="gaitdata-scale-") as tmp_s:
        tmp = Path(tmp_s)
        bag = write_bag(tmp / "bag", "mcap", duration_s=args.seconds, fast=True)
        paths = [str(p) for p in _copies(bag, args.bags)]
        modes = [m for m in args.modes.split(",") if m]
        if args.baseline:
            modes += [m + BASE for m in modes if m.startswith("dask-")]
        rounds: dict[str, list[dict[str, Any]]] = {m: [] for m in modes}
        for i in range(args.rounds):
            print(f" round {i + 1}/{args.rounds} (load average {os.getloadavg()[0]:.1f})")
            for mode in modes:
                out = tmp / f"out_{mode}_{i}"
                code = args.baseline if mode.endswith(BASE) else None
                r = _run(["--phase", mode, "--out", str(out), *paths], code)
                shutil.rmtree(out)
                r["files_per_s"] = args.bags / r["seconds"]
                r["messages_per_s"] = args.bags * msgs / r["seconds"]
                rounds[mode].append(r)
                workers = ", ".join(f"{v:.0f}" for v in r.get("worker_rss_mb", [])) or "-"
                start = (f" (start-up {r['startup_s']:.1f} s, warm-up {r['warm_up_s']:.1f} s)"
                         if "startup_s" in r else f" (warm-up {r['warm_up_s']:.1f} s)")
                cpu = ", ".join(f"{v:.1f}" for v in r.get("worker_cpu_s", [])) or "-"
                print(f"  {mode:12s} {r['seconds']:6.2f} s{start}: {r['files_per_s']:5.2f} "
                      f"files/s, {r['messages_per_s'] / 1e3:6.1f} k msg/s; peak RSS coordinator "
                      f"{r['coordinator_rss_mb']:.0f} MB, per worker [{workers}] MB; coordinator "
                      f"{r['coordinator_bytes_per_episode']:.0f} B/episode; CPU coordinator "
                      f"{r['coordinator_cpu_s']:.1f} s, workers [{cpu}] s")
        runs = {m: {**min(rs, key=lambda r: abs(r["seconds"] - statistics.median(
            x["seconds"] for x in rs))), "seconds_all": [r["seconds"] for r in rs]}
            for m, rs in rounds.items()}
        results["runs"] = runs
        print("medians: " + ", ".join(
            f"{m} {r['seconds']:.2f} s ({r['messages_per_s'] / 1e3:.1f} k msg/s)"
            for m, r in runs.items()))
        def ratio(a: str, b: str) -> float | None:  # speed of a over b (b's time / a's)
            if a in runs and b in runs:
                return float(runs[b]["seconds"] / runs[a]["seconds"])
            return None

        pairs = [("dask-2", "dask-1"), ("dask-2", "local"), ("dask-2", "pool-2"),
                 ("pool-2", "local"), ("dask-2", "dask-2" + BASE), ("dask-1", "dask-1" + BASE),
                 ("dask-2" + BASE, "local")]
        ratios = {f"{a} / {b}": v for a, b in pairs if (v := ratio(a, b)) is not None}
        results["speed_ratios"] = ratios
        print("speed ratios of the medians (higher = first faster): "
              + ", ".join(f"{k} {v:.2f}×" for k, v in ratios.items()))
        per_round = {k: [rounds[b][i]["seconds"] / rounds[a][i]["seconds"]
                         for i in range(args.rounds)]
                     for a, b in pairs if a in rounds and b in rounds
                     for k in [f"{a} / {b}"]}
        results["speed_ratios_per_round"] = per_round
        for k, v in per_round.items():
            print(f"  {k} per round: " + ", ".join(f"{x:.2f}×" for x in v))
        if "local" in rounds:
            results["per_file_ms"] = _per_file_costs(rounds, args.bags)
            for m, c in results["per_file_ms"].items():
                if m.endswith(" machinery"):
                    print(f"  worker CPU per file outside the files' own work (read, align, "
                          f"hash, write), {m.removesuffix(' machinery')}: {c['ms']:.1f} ms "
                          f"[{c['ms_min']:.1f}, {c['ms_max']:.1f}]; files read per round "
                          f"{c['reads']} (of {args.bags})")
                    continue
                print(f"  cluster cost per file, {m}: workers {c['workers_ms']:.1f} ms "
                      f"[{c['workers_ms_min']:.1f}, {c['workers_ms_max']:.1f}], coordinator "
                      f"{c['coordinator_ms']:.1f} ms [{c['coordinator_ms_min']:.1f}, "
                      f"{c['coordinator_ms_max']:.1f}] (median [range] over rounds)")
        if args.no_probe:
            results["load_avg_end"] = os.getloadavg()[0]
            if args.json:
                Path(args.json).write_text(json.dumps(results, indent=2, default=str) + "\n")
            return 0
        probes = {}
        for s in (args.probe_s, 2 * args.probe_s):
            p = write_bag(tmp / f"probe_{s:g}", "mcap", duration_s=s, fast=True)
            probes[s] = _run(["--phase", "probe", str(p)])
            print(f"  memory probe: one {s:g} s bag read + aligned in "
                  f"{probes[s]['seconds']:.2f} s, peak RSS {probes[s]['rss_mb']:.0f} MB "
                  f"(after imports {probes[s]['import_rss_mb']:.0f} MB)")
        a, b = probes[args.probe_s], probes[2 * args.probe_s]
        slope = (b["rss_mb"] - a["rss_mb"]) / (args.probe_s / 60.0)  # MB per recorded minute
        hour = a["rss_mb"] + slope * (60.0 - args.probe_s / 60.0)
        results["probe"] = {"by_seconds": probes, "mb_per_recorded_minute": slope,
                            "one_hour_bag_rss_mb": hour}
        print(f"  -> {slope:.1f} MB per recorded minute; one 1-hour bag ≈ {hour:.0f} MB per "
              "worker thread (linear extrapolation)")
    results["load_avg_end"] = os.getloadavg()[0]
    print(f"load average at the end {results['load_avg_end']:.1f} (shared machine: noisy)")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2, default=str) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
