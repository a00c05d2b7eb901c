"""Benchmark: hip-lift simulator throughput (simulated gait cycles per second), side by side.

The anchor is DESIGN.md's simulator target (≥ 5,000 simulated gait cycles/s on one core,
vectorised). The hip-lift core integrates the robot (2-DoF TDE impedance control), rope and
patient at 500 Hz in one Python loop over control steps, vectorised over episodes, so throughput
grows with the batch size; printed per mode and batch size.

    .venv/bin/python bench/bench_hip_lift.py [--cycles 5] [--episodes 10 100 1000]
"""

from __future__ import annotations

import argparse
import time

from threadpoolctl import threadpool_limits

from replay.systems.hip_lift import HipLiftBatch, HipLiftConfig


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--cycles", type=int, default=5)
    ap.add_argument("--episodes", type=int, nargs="+", default=[10, 100, 1000])
    args = ap.parse_args()
    target = 5000.0
    print(f"{'mode':<14}{'episodes':>9}{'seconds':>10}{'cycles/s':>11}{'vs target':>11}")
    for mode in ("unassisted", "demonstration"):
        for e in args.episodes:
            b = HipLiftBatch(e, seed=0, config=HipLiftConfig(cycles=args.cycles))
            with threadpool_limits(1):
                t0 = time.perf_counter()
                b.run(mode)
                dt = time.perf_counter() - t0
            rate = e * args.cycles / dt
            print(f"{mode:<14}{e:>9}{dt:>10.2f}{rate:>11.0f}{rate / target:>10.2f}×")


if __name__ == "__main__":
    main()
