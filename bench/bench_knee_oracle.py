"""Feasibility of the knee protocol's band: an oracle over the impedance, per episode of the sweep.

For every episode of ``bench_knee_sweep.py`` (the same seeds, initial impedances and simulated
people: the training subject 0 repeated, and unseen ids 100…129) this asks whether ANY impedance
reachable by the protocol puts every phase inside the paper's band, and whether holding it keeps
the band under the simulator's per-cycle variability:

1. *reachable*: inside the safe range and within 10 Table I steps of the episode's initial
   impedance (what 10 updates can reach), per parameter;
2. *search* on the noise-free person (``SimConfig(noise=0)``, 3 cycles, the last one scored):
   random search over the reachable box, then rounds of Gaussian refinement around the best, for
   the setting of smallest merit ``max_j (|e_j| + margin·σ_j) / tol_j`` over the 8 errors
   (``margin`` 0: the plain worst error as a fraction of its tolerance; ``σ_j`` the measured
   per-update sd of the 4-cycle mean error at the nominal impedance);
3. *hold*: that setting from update 0 to 40 (4 cycles per update) with the episode's own
   per-cycle noise (the simulator seed :func:`replay.validate` derives from the sweep seed), and
   the convergence gate's test (every dim inside ±2° / ±2 % at updates 10…40).

The hold count bounds what a policy that settles on one impedance can reach: an episode the
oracle's setting fails is lost to the simulator's per-cycle variability, not to the policy.

    PYTHONPATH=. .venv/bin/python bench/bench_knee_oracle.py [--seed 4242] [--margin 0]
        [--episodes 30] [--json OUT.json]

Not run by the test suite (a few minutes on a shared core).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
from numpy.typing import NDArray

from replay.simulated import seed_children
from replay.systems.knee_fsm.physics import KneeFSMBatch, SimConfig
from replay.systems.knee_fsm.problem import (
    KNEE_FSM,
    NOMINAL_IMPEDANCE,
    SAFE_RANGE,
    all_action_bounds,
)

Array = NDArray[np.float64]
TOL = np.asarray(KNEE_FSM.tolerance, dtype=np.float64)
UNSEEN_FIRST_ID = 100
REACH_UPDATES = 10
HOLD_FROM = 10
TOTAL_UPDATES = 40


def noise_free_errors(subject: int, settings: Array, cycles: int = 3) -> Array:
    """(B, 8) errors of the last of ``cycles`` noise-free cycles of ``subject`` per setting row."""
    sim = KneeFSMBatch(
        len(settings), seed=0, config=SimConfig(noise=0.0), subjects=[subject] * len(settings)
    )
    return np.asarray(sim.run(settings, cycles).errors[:, -1], dtype=np.float64)


def update_sd(subjects: list[int], seed: int, updates: int = 20) -> Array:
    """(8,) per-update sd of the 4-cycle mean errors at the nominal impedance (mean over people)."""
    sim = KneeFSMBatch(len(subjects), seed=seed, subjects=subjects)
    c = sim.config.cycles_per_update
    st = np.stack([sim.run(NOMINAL_IMPEDANCE, c).errors.mean(axis=1) for _ in range(updates)], 1)
    return np.asarray(np.nanmean(np.nanstd(st, axis=1), axis=0), dtype=np.float64)


def search(
    subject: int,
    lo: Array,
    hi: Array,
    sd: Array,
    margin: float,
    rng: np.random.Generator,
    *,
    n0: int = 800,
    rounds: int = 5,
    pop: int = 200,
) -> tuple[Array, float, float, Array]:
    """Best setting in the box [lo, hi]: (setting, merit, plain merit, noise-free errors (8,))."""

    def merit(e: Array) -> Array:
        m = np.max((np.abs(e) + margin * sd) / TOL, axis=1)
        return np.where(np.isfinite(m), m, np.inf)

    cand = rng.uniform(lo, hi, size=(n0, lo.size))
    m = merit(noise_free_errors(subject, cand))
    order = np.argsort(m)[:20]
    best, best_m = cand[order], m[order]
    width = 0.15 * (hi - lo)
    for _ in range(rounds):
        parents = best[rng.integers(0, len(best), pop)]
        kids = np.clip(parents + rng.normal(size=parents.shape) * width, lo, hi)
        mk = merit(noise_free_errors(subject, kids))
        pool, pool_m = np.vstack([best, kids]), np.concatenate([best_m, mk])
        order = np.argsort(pool_m)[:20]
        best, best_m = pool[order], pool_m[order]
        width = 0.6 * width
    e = noise_free_errors(subject, best[:1])[0]
    return best[0], float(best_m[0]), float(np.max(np.abs(e) / TOL)), e


def oracle(seed: int, episodes: int, margin: float) -> dict[str, Any]:
    """Both cohorts of the sweep at ``seed``: per-episode merit and the hold outcome."""
    sim_seed, init_seed = seed_children(seed)
    init = KNEE_FSM.initial_settings(episodes, np.random.default_rng(init_seed), 1.0)
    step = all_action_bounds()[:, 1]
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(17,)))
    out: dict[str, Any] = {}
    for name, subjects in (
        ("training_subject", [0] * episodes),
        ("unseen_subjects", list(range(UNSEEN_FIRST_ID, UNSEEN_FIRST_ID + episodes))),
    ):
        t0 = time.perf_counter()
        sd = update_sd(subjects, seed)
        best = np.empty((episodes, 12))
        merits, plain = np.empty(episodes), np.empty(episodes)
        for e in range(episodes):
            lo = np.maximum(SAFE_RANGE[:, 0], init[e] - REACH_UPDATES * step)
            hi = np.minimum(SAFE_RANGE[:, 1], init[e] + REACH_UPDATES * step)
            best[e], merits[e], plain[e], _ = search(subjects[e], lo, hi, sd, margin, rng)
        sim = KneeFSMBatch(episodes, seed=sim_seed, subjects=subjects)
        c = sim.config.cycles_per_update
        st = np.stack(
            [sim.run(best, c).errors.mean(axis=1) for _ in range(TOTAL_UPDATES + 1)], axis=1
        )
        inside = np.abs(st[:, HOLD_FROM:]) <= TOL  # (E, 31, 8)
        hold = inside.all(axis=(1, 2))
        dims = [KNEE_FSM.state[j].name for j in range(8)]
        out[name] = {
            "hold_passed": int(hold.sum()),
            "episodes": episodes,
            "merit_max": float(merits.max()),
            "merit_median": float(np.median(merits)),
            "plain_merit_max": float(plain.max()),
            "reachable_in_band_noise_free": int((plain <= 1.0).sum()),
            "update_sd": {d: float(v) for d, v in zip(dims, sd, strict=True)},
            "hold_failures": {
                int(e): [dims[j] for j in np.flatnonzero(~inside[e].all(axis=0))]
                for e in np.flatnonzero(~hold)
            },
            "elapsed_s": time.perf_counter() - t0,
        }
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--seed", type=int, default=4242)
    ap.add_argument("--episodes", type=int, default=30)
    ap.add_argument("--margin", type=float, default=0.0, help="noise margin in per-update sd")
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    res = oracle(a.seed, a.episodes, a.margin)
    for name, r in res.items():
        print(
            f"{name} (seed {a.seed}, margin {a.margin:g} sd): noise-free, a reachable setting "
            f"inside the band for {r['reachable_in_band_noise_free']}/{r['episodes']} (worst "
            f"|error|/tol {r['plain_merit_max']:.2f}); held under the per-cycle noise it passes "
            f"{r['hold_passed']}/{r['episodes']} ({r['elapsed_s']:.0f} s)"
        )
        sd = r["update_sd"]
        print(
            "  per-update sd: "
            + ", ".join(
                f"{k} {v * (180 / np.pi) if k.endswith('_rad') else 100 * v:.2f}"
                f"{'°' if k.endswith('_rad') else ' %'}"
                for k, v in sd.items()
            )
        )
        for e, dims in r["hold_failures"].items():
            print(f"  hold fails: episode {e}: {', '.join(dims)}")
    if a.json:
        a.json.write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
