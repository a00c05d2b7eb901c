"""Benchmark of the ankle-aan simulator: simulated strides per second on one core, side by side
with the knee FSM simulator's cycles per second (the same machine, the same run).

Target (DESIGN.md): >= 5,000 simulated gait cycles/s on one core, vectorised over subjects. The
ankle walker is stepped at the controller rate (100 Hz, ~110 samples per stride, with the
oscillator estimator, the foot sensor and eq. 1 per sample); the knee simulator integrates whole
cycles. Also times one ADHDP ``partial_fit`` (the per-stride learning cost).

    .venv/bin/python bench/bench_ankle_aan.py [--quick]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

import learners
from replay.systems.ankle_aan.physics import WidthRunner
from replay.systems.knee_fsm.physics import SAFE_RANGE, KneeFSMBatch

TARGET = 5000.0


def ankle_rate(walkers: int, strides: int) -> float:
    """CPU strides/s of :class:`WidthRunner` with ``walkers`` walkers."""
    runner = WidthRunner(walkers, seed=0, baseline_s=20.0)
    d = np.radians(np.linspace(1.0, 19.0, walkers))
    t0 = time.process_time()
    out = runner.run(d, strides)
    dt = time.process_time() - t0
    return float(np.isfinite(out.cost).sum()) / dt


def knee_rate(batch: int, cycles: int) -> float:
    """CPU cycles/s of :class:`KneeFSMBatch` with ``batch`` subjects."""
    rng = np.random.default_rng(0)
    imp = rng.uniform(SAFE_RANGE[:, 0], SAFE_RANGE[:, 1], size=(batch, 12))
    sim = KneeFSMBatch(batch, seed=0)
    sim.run(imp, 1)
    t0 = time.process_time()
    sim.run(imp, cycles)
    return batch * cycles / (time.process_time() - t0)


def adhdp_step_us(n: int = 2000) -> float:
    """CPU µs per ADHDP partial_fit (5 critic + 5 actor iterations)."""
    m = learners.ADHDP().initialize(["e_phi", "e_p_rad", "e_rms_rad"], x_scale=[0.05] * 3)
    rng = np.random.default_rng(0)
    x = rng.normal(0, 0.03, (n + 1, 3))
    c = rng.uniform(0, 40, n)
    t0 = time.process_time()
    for k in range(n):
        m.partial_fit(x[k], 0.1, float(c[k]), x[k + 1])
    return (time.process_time() - t0) / n * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    walkers, strides = (32, 10) if args.quick else (256, 20)
    a = ankle_rate(walkers, strides)
    k = knee_rate(walkers, 50 if args.quick else 200)
    print(f"ankle-aan: {a:,.0f} strides/s ({walkers} walkers x {strides} strides, CPU time)")
    print(f"knee-fsm : {k:,.0f} cycles/s ({walkers} subjects, CPU time)")
    print(f"ratio ankle/knee: {a / k:.3f}; target {TARGET:,.0f}/s: "
          f"{'met' if a >= TARGET else 'NOT met'}")
    print(f"ADHDP partial_fit: {adhdp_step_us():.0f} µs per stride")


if __name__ == "__main__":
    main()
