"""Benchmark: every simulator's throughput in one table, on one core, in one run.

Rows (CPU time of one thread, ``time.process_time``: the one-core figure on a shared machine; on
an idle core wall time is the same), each the median of ``--rounds`` interleaved rounds (every
simulator once per round, so load changes hit all rows alike):

- ``knee-fsm`` — gait cycles/s of :class:`KneeFSMBatch` (``--batch`` subjects, safe-range
  impedances);
- ``ankle-aan`` — strides/s of :class:`WidthRunner` (``--batch`` walkers, 1°–19° widths);
- ``force-field`` — trials/s of :class:`ForceFieldBatch` (``--batch`` subjects, λ = 0.5);
- ``hip-lift`` — gait cycles/s of :class:`HipLiftBatch` (10 and ``--batch`` episodes, each mode;
  the compiled loop, warmed up first);
- ``transtibial`` — env steps/s of one :class:`TranstibialEnv` (MuJoCo, random actions) next to
  gymnasium's ``Walker2d-v5`` (the same physics engine: the floor) and the ratio.

DESIGN.md's target for the gait simulators is ≥ 5,000 simulated cycles/s on one core.

    .venv/bin/python bench/bench_sims.py [--batch 100] [--rounds 3]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from collections.abc import Callable
from datetime import UTC, datetime

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
from threadpoolctl import threadpool_limits

TARGET = 5000.0


def _cpu(fn: Callable[[], object]) -> float:
    t0 = time.process_time()
    fn()
    return time.process_time() - t0


def knee(batch: int) -> tuple[str, float, Callable[[], float]]:
    from replay.systems.knee_fsm.physics import SAFE_RANGE, KneeFSMBatch

    rng = np.random.default_rng(0)
    imp = rng.uniform(SAFE_RANGE[:, 0], SAFE_RANGE[:, 1], size=(batch, 12))
    sim = KneeFSMBatch(batch, seed=0)
    sim.run(imp, 1)
    cycles = 50
    return "gait cycles/s", batch * cycles, lambda: _cpu(lambda: sim.run(imp, cycles))


def ankle(batch: int) -> tuple[str, float, Callable[[], float]]:
    from replay.systems.ankle_aan.physics import WidthRunner

    d = np.radians(np.linspace(1.0, 19.0, batch))
    strides = 10

    def once() -> float:
        runner = WidthRunner(batch, seed=0, baseline_s=20.0)
        return _cpu(lambda: runner.run(d, strides))

    return "strides/s", batch * strides, once


def force_field(batch: int) -> tuple[str, float, Callable[[], float]]:
    from replay.systems.force_field.physics import ForceFieldBatch, Subjects

    subjects = Subjects.sample(batch, 0)
    lam = np.full(batch, 0.5)
    trials = 3

    def once() -> float:
        sim = ForceFieldBatch(subjects, seed=0)
        return _cpu(lambda: [sim.run_trial(lam) for _ in range(trials)])

    return "trials/s", batch * trials, once


def hip_lift(episodes: int, mode: str) -> tuple[str, float, Callable[[], float]]:
    from replay.systems.hip_lift import HipLiftBatch, HipLiftConfig
    from replay.systems.hip_lift.robot import RobotParams, forward

    home_y = float(forward(RobotParams(), np.array([[-0.6, 1.9]]))[0, 1])

    def policy(s: np.ndarray) -> np.ndarray:
        return np.asarray(home_y + 0.04 + 0.3 * np.tanh(s[:, 0]) + 0.02 * s[:, 1])

    cycles = 5
    b = HipLiftBatch(episodes, seed=0, config=HipLiftConfig(cycles=cycles))
    b.run(mode, policy if mode == "imitation" else None)  # compile / load the kernel
    return ("gait cycles/s", episodes * cycles,
            lambda: _cpu(lambda: b.run(mode, policy if mode == "imitation" else None)))


def _env_rate(make: Callable[[], object], steps: int) -> Callable[[], float]:
    env = make()

    def once() -> float:
        env.reset(seed=0)  # type: ignore[attr-defined]
        space = env.action_space  # type: ignore[attr-defined]
        space.seed(0)
        acts = [space.sample() for _ in range(steps)]

        def go() -> None:
            for a in acts:
                _, _, term, trunc, _ = env.step(a)  # type: ignore[attr-defined]
                if term or trunc:
                    env.reset()  # type: ignore[attr-defined]

        return _cpu(go)

    return once


def transtibial() -> tuple[str, float, Callable[[], float]]:
    from replay.systems.transtibial.env import TranstibialEnv

    steps = 2000
    return "env steps/s", steps, _env_rate(TranstibialEnv, steps)


def walker2d() -> tuple[str, float, Callable[[], float]]:
    import gymnasium as gym

    steps = 2000
    return "env steps/s", steps, _env_rate(lambda: gym.make("Walker2d-v5"), steps)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--batch", type=int, default=100)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    e = args.batch
    rows: dict[str, tuple[str, float, Callable[[], float]]] = {
        f"knee-fsm ({e} subjects)": knee(e),
        f"ankle-aan ({e} walkers)": ankle(e),
        f"force-field ({e} subjects)": force_field(e),
    }
    for mode in ("unassisted", "demonstration", "imitation"):
        for n in (10, e):
            rows[f"hip-lift {mode} ({n} ep.)"] = hip_lift(n, mode)
    rows["transtibial (1 env)"] = transtibial()
    rows["gymnasium Walker2d-v5 (1 env)"] = walker2d()
    times: dict[str, list[float]] = {k: [] for k in rows}
    with threadpool_limits(1):
        for _ in range(args.rounds):
            for k, (_, _, once) in rows.items():
                times[k].append(once())
    cpu = platform.processor() or platform.machine()
    print(f"{datetime.now(UTC):%Y-%m-%d %H:%M} UTC, {platform.node()}, {cpu}, {os.cpu_count()} "
          f"cores, load average {os.getloadavg()[0]:.1f}; CPU time of one thread, median of "
          f"{args.rounds} interleaved rounds")
    print(f"{'simulator':<36}{'unit':<15}{'rate':>10}{'vs 5,000':>10}   range (slowest–fastest)")
    rate: dict[str, float] = {}
    for k, (unit, work, _) in rows.items():
        rate[k] = work / statistics.median(times[k])
        vs = f"{rate[k] / TARGET:.2f}×" if unit in ("gait cycles/s", "strides/s") else ""
        lo, hi = work / max(times[k]), work / min(times[k])
        print(f"{k:<36}{unit:<15}{rate[k]:>10,.0f}{vs:>10}   {lo:,.0f}–{hi:,.0f}")
    tt, wk = rate["transtibial (1 env)"], rate["gymnasium Walker2d-v5 (1 env)"]
    print(f"transtibial / Walker2d-v5: {tt / wk:.2f}×")


if __name__ == "__main__":
    main()
