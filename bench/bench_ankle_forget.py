"""Measurement (issue 14): does a critic that forgets shorten the lag of d behind Ū_c?

A diagnostic, not a feature: the learner is unchanged. The critic here is ADHDP's with an L2
penalty on its weight matrices (not the biases) added to eq. 8's E_c,

    E_c = ½ δ² + ½ λ (‖W1‖² + ‖w2‖²),

so each critic iteration shrinks W1 and w2 by (1 − lr_critic·λ) before the paper's step (weight
decay; Krogh & Hertz, NIPS 1991). The prior it forgets towards is a critic flat in (S, d) at its
output bias: weights that recent strides do not hold decay with a time constant of
1 / (critic_iters · lr_critic · λ) strides (λ = 0.2: 10 strides, the time Ū_c takes to climb
from ζ_1 = 10 back to ζ_2 = 20 at β^u = 1 per stride), so the high Ṽ at wide d learned around a
fall of Ū_c should fade while d sits at the floor. λ = 0 is the learner as it is (checked: seed 0
gives the demo's summary exactly).

Each run is the path of ``gait demo ankle-aan --seed S``: the initial
``ADHDP(seed=S, **setting)`` saved and passed to ``replay.validate(artifact, make("ankle-aan",
{}), episodes=8, seed=S)``. One JSON line per run (lag median and quartiles, r_peak median,
climb-backs ≥ 10 strides of n and the longest, |e_p| B/P, p_ep, control B/P, tier cap hits,
every gate passed). ``--curve`` prints instead the critic's Ṽ(S(k), d) over d (medians over the
learning and control walkers) at the strides where Ū_c regains 20 after a fall and over all
strides at Ū_c = 20, and the actor's d before a fall of Ū_c and two strides after.

    .venv/bin/python bench/bench_ankle_forget.py --decay 0 0.2 --seeds 0 1 2 3   # ~35 s per run
    .venv/bin/python bench/bench_ankle_forget.py --decay 0.2 --seeds 0 --curve

Measured (λ = 0.2 chosen from the time constant above before any run; 0.05 and 0.02 on seeds
0–3 only, to see whether a slower forgetting keeps the tracking; then λ = 0.2 on seeds 11–14,
fixed beforehand). Every run passed every gate, p_ep = 0.00078, control B → P unchanged.
lag_strides median, r_peak median, climb-backs ≥ 10 strides / n, longest:

    λ      seeds 0, 1, 2, 3                           seeds 11, 12, 13, 14
    0      lag 10.5, 4, 13.5, 11.5; r .34 .33 .27 .23  lag 6, 9, 14.5, 4;  r .25 .24 .26 .27
           6/32 112, 6/28 56, 5/24 19, 6/41 58         1/30 10, 9/30 50, 6/34 24, 4/29 43
    0.2    lag 14, 16, 18, 22;  r .10 .11 .10 .11      lag 22, 23, 18, 23; r .18 .10 .08 .10
           1/8 11, 1/20 17, 2/17 115, 1/15 24          0/10 4, 3/13 43, 0/3 3, 2/20 38
    0.05   lag 19, 22, 16, 21;  r .15 .15 .07 .17
    0.02   lag 24, 22, 27, 24.5; r .17 .10 .10 .09

With the decay the critic goes flat in d (seed 0, Ṽ over d = 1…20° at Ū_c = 20: 11.2 → 23.6
without it, 15.6 at every width with λ = 0.2, 15.7 → 16.9 with λ = 0.02), so eq. 12's gradient
through ∂Ṽ/∂d vanishes and d stays near 2° (falls of Ū_c: d 5.3° → 1.5° two strides later
without the decay, 2.1° → 2.0° with it; 72 falls against 15): the lag of an uncorrelated pair
(r_peak ≈ 0.1; a median near 20 of the 0–40 window). The d-dependence that makes d follow Ū_c
is not held by recent strides even over ~100 strides; it is the memory this decay removes.
Not adopted.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import tempfile
import time
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

import learners
import replay
from replay.simulators import make
from replay.systems.ankle_aan.problem import ACTION_NAMES, STATE_NAMES, STATE_SCALE, STATE_UNITS

CURVE_D_DEG = (1.0, 2.0, 4.0, 8.0, 12.0, 16.0, 20.0)
_CURVES: dict[int, list[tuple[float, float, Any]]] = {}


class ForgettingADHDP(learners.ADHDP):
    """ADHDP whose critic step carries the L2 penalty ``decay`` (λ, value units); the rest of
    the stride (tier law, actor) is :meth:`learners.ADHDP._stride` unchanged."""

    decay = 0.0
    curve = False
    explore_d_deg = 0.0

    def explore_action(self, x: Any) -> float:
        # --explore-d-deg SD: Gaussian noise of SD degrees on d itself (clipped to [d_min, ρ])
        # instead of the learner's noise on the actor's pre-sigmoid output
        if self.explore_d_deg == 0.0:
            return super().explore_action(x)
        d = float(self.predict(np.asarray(x, dtype=np.float64))[0])
        d += math.radians(self.explore_d_deg) * float(self.rng_.normal())
        return min(max(d, self.d_min), self.rho)

    def _critic_step(self, xs: Any, ut: float, target: float, shrink: float = 1.0) -> float:
        # each critic iteration shrinks W1 and w2 by (1 − lr_critic·λ) before the paper's step
        return super()._critic_step(xs, ut, target, shrink * (1.0 - self.lr_critic * self.decay))

    def _stride(self, xv: Any, uv: float, c: float, xn: Any) -> None:
        super()._stride(xv, uv, c, xn)
        if self.curve:
            ds = np.radians(CURVE_D_DEG)
            v = self.value(np.tile(np.asarray(xn), (ds.size, 1)), ds)
            _CURVES.setdefault(id(self), []).append(
                (self.history_["uc"][-1], self.history_["d"][-1], v))


def run(decay: float, seed: int, *, curve: bool = False) -> dict[str, Any]:
    ForgettingADHDP.decay, ForgettingADHDP.curve = decay, curve
    _CURVES.clear()
    t0 = time.perf_counter()
    pol = ForgettingADHDP(seed=seed).initialize(
        list(STATE_NAMES), ACTION_NAMES[0], list(STATE_SCALE), state_units=list(STATE_UNITS),
        action_unit="rad")
    with tempfile.TemporaryDirectory() as tmp:
        # validate loads a saved artifact as learners.ADHDP: hand it the subclass in memory
        pol.save(os.path.join(tmp, "adhdp-initial"))
        rep = replay.validate(pol, make("ankle-aan", {}), episodes=8, seed=seed)
    summ = rep.summary() or {}
    ex = rep.simulator.extras(rep) or {}
    cb = np.asarray(ex.get("climb_back_strides", []), dtype=np.int64)
    ld = ex.get("lag_distribution", {})
    return {
        "decay": decay, "seed": seed, "passed": bool(rep.passed),
        "lag": summ["lag_strides"], "lag_q25": ld.get("q25"), "lag_q75": ld.get("q75"),
        "r_peak": ld.get("r_peak_median"),
        "climb_backs_ge10": int((cb >= 10).sum()), "climb_backs": int(cb.size),
        "climb_back_max": int(cb.max()) if cb.size else None,
        "ep_B": summ["ep_B_mean"], "ep_P": summ["ep_P_mean"], "p_ep": summ["p_ep"],
        "control_B": summ["control_ep_B_mean"], "control_P": summ["control_ep_P_mean"],
        "tier_cap_hits": summ["tier_cap_hits"], "seconds": round(time.perf_counter() - t0),
    }


def print_curves() -> None:
    at_regain, at_hi, before, after = [], [], [], []
    for rows in _CURVES.values():
        uc = np.array([r[0] for r in rows])
        d = np.degrees([r[1] for r in rows])
        v = np.array([r[2] for r in rows])
        at_hi.append(v[uc >= 20.0])
        low = False
        for k in range(uc.size):
            if uc[k] <= 10.0:
                low = True
            elif uc[k] >= 20.0 and low:
                low = False
                at_regain.append(v[k])
            if 1 <= k < uc.size - 2 and uc[k] <= 10.0 and uc[k - 1] >= 20.0:
                before.append(d[k - 1])
                after.append(d[k + 2])
    fmt = " ".join(f"{x:5.1f}" for x in CURVE_D_DEG)
    print(f"d (deg)                     {fmt}")
    if at_regain:
        med = " ".join(f"{x:5.1f}" for x in np.median(np.vstack(at_regain), axis=0))
        print(f"V at Uc regaining 20 (n {len(at_regain):3d}) {med}")
    med = " ".join(f"{x:5.1f}" for x in np.median(np.vstack(at_hi), axis=0))
    print(f"V over strides at Uc = 20   {med}")
    if before:
        print(f"falls of Uc: {len(before)}; actor's d before {np.median(before):.1f} deg, "
              f"two strides after {np.median(after):.1f} deg (medians)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--decay", type=float, nargs="+", default=[0.0, 0.2])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3])
    ap.add_argument("--curve", action="store_true")
    ap.add_argument("--explore-d-deg", type=float, default=0.0,
                    help="exploration noise sd on d in degrees (0: the learner's own)")
    args = ap.parse_args()
    ForgettingADHDP.explore_d_deg = args.explore_d_deg
    for lam in args.decay:
        for seed in args.seeds:
            row = run(lam, seed, curve=args.curve)
            print(json.dumps(row), flush=True)
            if args.curve:
                print_curves()


if __name__ == "__main__":
    main()
