"""Benchmark of the knee FSM simulator: simulated gait cycles per second on one core.

Target (DESIGN.md): >= 5,000 simulated gait cycles/s on one core, vectorised over subjects.
Also prints the single-subject rate (the Env's case) and the bag-writing rate of
``record_sessions`` (the demo's 2 sessions x 35 updates x 7 cycles) for each format.

    .venv/bin/python bench/bench_sim.py [--quick]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

from replay.systems.knee_fsm.physics import SAFE_RANGE, KneeFSMBatch
from replay.systems.knee_fsm.record import record_sessions

TARGET_CYCLES_PER_S = 5000.0


def cycles_per_second(batch: int, cycles: int, repeats: int = 3) -> tuple[float, float]:
    """(wall, CPU) cycles/s: best of ``repeats`` runs of ``cycles`` cycles of ``batch`` subjects.

    The CPU-time rate (``time.process_time``) is the one-core figure on a shared machine; the
    wall-clock rate equals it on an idle core.
    """
    rng = np.random.default_rng(0)
    imp = rng.uniform(SAFE_RANGE[:, 0], SAFE_RANGE[:, 1], size=(batch, 12))
    sim = KneeFSMBatch(batch, seed=0)
    sim.run(imp, 1)  # warm up
    wall = cpu = float("inf")
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        sim.run(imp, cycles)
        wall = min(wall, time.perf_counter() - t0)
        cpu = min(cpu, time.process_time() - c0)
    return batch * cycles / wall, batch * cycles / cpu


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--quick", action="store_true", help="smaller runs (CI smoke)")
    args = ap.parse_args(argv)
    cycles = 2 if args.quick else 4
    print("knee FSM simulator: simulated gait cycles per second (one process, numpy)")
    rates = {}
    for batch in (1, 256, 1024) if not args.quick else (1, 256):
        wall, cpu = cycles_per_second(batch, cycles)
        rates[batch] = cpu
        print(f"  batch {batch:5d}: {wall:10.0f} cycles/s wall, {cpu:10.0f} cycles/s CPU time")
    best = max(rates.values())
    ok = best >= TARGET_CYCLES_PER_S
    print(
        f"  best {best:.0f} cycles/s (CPU time) vs target {TARGET_CYCLES_PER_S:.0f}: "
        f"ratio {best / TARGET_CYCLES_PER_S:.2f} {'OK' if ok else 'BELOW TARGET'}"
    )
    updates = 5 if args.quick else 35
    print(f"record_sessions: 2 sessions x {updates} updates x 7 cycles")
    with tempfile.TemporaryDirectory() as tmp:
        for fmt, name in (("mcap", "s.mcap"), ("db3", "s.db3"), ("bag", "s.bag")):
            t0 = time.perf_counter()
            s = record_sessions(Path(tmp) / name, sessions=2, fmt=fmt, updates=updates)
            dt = time.perf_counter() - t0
            n = sum(s.messages.values())
            print(
                f"  {fmt:5s}: {dt:6.2f} s, {n} messages, {n / dt:9.0f} messages/s, "
                f"{s.duration_s:.0f} s of walking"
            )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
