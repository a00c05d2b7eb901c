"""Benchmark: hip-lift simulator throughput (simulated gait cycles per second), old vs new.

The anchor is DESIGN.md's simulator target (≥ 5,000 simulated gait cycles/s on one core,
vectorised). ``old`` is the path before the compiled loop, kept verbatim in
``tests/hip_lift_today.py`` (numpy over episodes, one Python loop over the 500 Hz control steps);
``new`` is ``HipLiftBatch.run`` (the numba kernel of :mod:`replay.systems.hip_lift.loop`, after one
warm-up run that compiles or loads it from the disk cache; the compile time is printed once).
``numpy`` is the new path with the pure-numpy fallback loop. Runs are paired and interleaved (old,
new, numpy, old, ...) on one thread, timed in CPU seconds; the table shows medians of ``--repeats``
runs and the ratio new / old of the medians. Same seed, same trajectories
(``tests/replay/systems/hip_lift/ test_hip_lift_speed.py``).

    .venv/bin/python bench/bench_hip_lift.py [--cycles 5] [--episodes 10 100 1000] [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from replay.systems.hip_lift import HipLiftBatch, HipLiftConfig
from replay.systems.hip_lift.physics import MODES
from replay.systems.hip_lift.robot import RobotParams, forward

sys.path.append(str(Path(__file__).resolve().parents[1] / "tests"))  # after the package
from hip_lift_today import simulate_today

TARGET = 5000.0
HOME_Y = float(forward(RobotParams(), np.array([[-0.6, 1.9]]))[0, 1])


def _policy(states: np.ndarray) -> np.ndarray:
    """Imitation: a smooth function of the patient state (the cost of a GMR is not the sim's)."""
    return np.asarray(HOME_Y + 0.04 + 0.3 * np.tanh(states[:, 0]) + 0.02 * states[:, 1])


def _time(fn: object) -> float:
    """CPU seconds of one call (one thread: the core's time, robust to the shared machine's
    queueing; wall time on an idle core is the same)."""
    t0 = time.process_time()
    fn()  # type: ignore[operator]
    return time.process_time() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--cycles", type=int, default=5)
    ap.add_argument("--episodes", type=int, nargs="+", default=[10, 100, 1000])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--old-repeats", type=int, default=3, help="repeats of the slow old path")
    args = ap.parse_args()
    with threadpool_limits(1):
        t_compile = _time(lambda: HipLiftBatch(2, config=HipLiftConfig(cycles=1)).run("unassisted"))
        print(f"first run incl. compiling or loading the kernel: {t_compile:.2f} s")
        print(f"{'mode':<14}{'episodes':>9}{'old c/s':>10}{'new c/s':>10}{'numpy c/s':>11}"
              f"{'new/old':>9}{'new/target':>12}   range over the repeats (c/s)")
        for mode in MODES[:3]:  # the old path has no baseline mode
            pol = _policy if mode == "imitation" else None
            for e in args.episodes:
                cfg = HipLiftConfig(cycles=args.cycles)
                times: dict[str, list[float]] = {"old": [], "new": [], "numpy": []}
                for i in range(args.repeats):
                    if i < args.old_repeats:
                        ref = HipLiftBatch(e, seed=0, config=cfg)
                        rng = np.random.default_rng(np.random.SeedSequence(0, spawn_key=(
                            MODES.index(mode), 0)))
                        times["old"].append(_time(
                            lambda: simulate_today(ref, mode, pol, args.cycles, rng)))  # noqa: B023
                    for be in ("numba", "numpy"):
                        if be == "numpy" and i >= args.old_repeats:
                            continue
                        b = HipLiftBatch(e, seed=0, config=cfg, backend=be)
                        times["new" if be == "numba" else "numpy"].append(
                            _time(lambda: b.run(mode, pol)))  # noqa: B023
                rate = {k: e * args.cycles / statistics.median(v) for k, v in times.items()}
                span = {k: (e * args.cycles / max(v), e * args.cycles / min(v))
                        for k, v in times.items()}
                print(f"{mode:<14}{e:>9}{rate['old']:>10.0f}{rate['new']:>10.0f}"
                      f"{rate['numpy']:>11.0f}{rate['new'] / rate['old']:>8.1f}×"
                      f"{rate['new'] / TARGET:>11.2f}×   new {span['new'][0]:.0f}–"
                      f"{span['new'][1]:.0f}, old {span['old'][0]:.0f}–{span['old'][1]:.0f}",
                      flush=True)

if __name__ == "__main__":
    main()
