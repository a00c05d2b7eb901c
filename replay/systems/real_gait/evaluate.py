"""Open-loop validation on held-out cycles: leave-one-cycle-out within a lab and train-on-one-lab,
test-on-the-other, for three predictors of the same side's signals.

- ``bc``: behaviour cloning (:class:`learners.bc.BehaviourCloning`, papers/
  il-vs-rl-transtibial-prosthesis-mujoco.txt, Sec. III-E: an MLP minimising the squared error to
  the expert's ankle torque): ankle moment (N·m/kg) from the hip, knee and ankle angles and
  velocities of the same side, frame by frame.
- ``gmr``: Gaussian mixture regression over gait phase (:class:`learners.gmr.GMR`,
  papers/therapist-taught-gmm-gmr-foot-drop.txt, Sec. II-B: a GMM of ξ = [phase, angles],
  conditioned on the phase for the conditional expectation and covariance): hip, knee, ankle
  angles (rad) with their variance per phase.
- ``phase_mean``: a reference, not a learner — the training cycles' mean ankle moment at the same
  phase (2 % bins, linear interpolation). A BC that does not beat it has learnt nothing the phase
  alone does not give.

Errors are ``predicted − measured`` on every held-out sample. Intervals are 95 % percentile
bootstrap intervals over held-out *cycles* (the cycles are resampled with replacement, so the
correlation of samples within a cycle is respected), with a fixed seed.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from replay.systems.real_gait.sources import JOINTS, Cycle, WinterBands

__all__ = [
    "BC_CONFIG",
    "GMR_CONFIG",
    "PHASE_BINS",
    "Held",
    "bootstrap_mean",
    "coverage_summary",
    "fit_bc",
    "fit_gmr",
    "held_out",
    "mae_summary",
    "normative_summary",
]

Array = NDArray[np.float64]
PHASE_BINS = 10
"""Per-phase metrics: 10 bins of 10 % of the cycle (from heel strike)."""

BC_CONFIG: dict[str, Any] = {"hidden_sizes": (64, 64), "activation": "tanh",
                             "learning_rate": 3e-3, "epochs": 60, "batch_size": 128,
                             "weight_decay": 0.0, "validation_split": 0.0}
"""Fixed before the first run (seed given separately)."""
GMR_CONFIG: dict[str, Any] = {"n_components": 9}
"""The paper's 9 components."""

STATE_NAMES = ["hip_angle_rad", "knee_angle_rad", "ankle_angle_rad",
               "hip_velocity_rad_s", "knee_velocity_rad_s", "ankle_velocity_rad_s"]
ACTION_NAME = "ankle_moment_nm_per_kg"
ANGLE_NAMES = [f"{j}_angle_rad" for j in JOINTS]


def fit_bc(train: Sequence[Cycle], *, seed: int, epochs: int | None = None) -> Any:
    """BC on the training cycles' frames (state (n, 6) -> ankle moment (n, 1))."""
    from gaitdata.frames import Frames
    from learners.bc import BehaviourCloning

    cfg = dict(BC_CONFIG)
    if epochs is not None:
        cfg["epochs"] = epochs
    x = np.vstack([c.state for c in train])
    y = np.concatenate([c.ankle_moment_nm_per_kg for c in train])[:, None]
    ep = np.concatenate([np.full(c.n, i, dtype=np.int64) for i, c in enumerate(train)])
    units: list[str | None] = ["rad", "rad", "rad", "rad/s", "rad/s", "rad/s"]
    fr = Frames(x, y, list(STATE_NAMES), [ACTION_NAME], units, ["N·m/kg"], episode=ep,
                frame_index=np.zeros(len(ep), dtype=np.int64))
    return BehaviourCloning(seed=seed, **cfg).fit(fr)


def fit_gmr(train: Sequence[Cycle], *, seed: int, n_components: int | None = None) -> Any:
    """GMR of the three angles (n, 3) over the gait phase (n, 1)."""
    from gaitdata.frames import Frames
    from learners.gmr import GMR

    k = GMR_CONFIG["n_components"] if n_components is None else n_components
    x = np.concatenate([c.phase for c in train])[:, None]
    y = np.vstack([c.angles_rad for c in train])
    rad: list[str | None] = ["rad", "rad", "rad"]
    fr = Frames(x, y, ["gait_phase"], list(ANGLE_NAMES), ["1"], rad)
    return GMR(n_components=k, seed=seed).fit(fr)


def phase_mean(train: Sequence[Cycle]) -> Callable[[Array], Array]:
    """The training cycles' mean ankle moment per 2 % phase bin, interpolated (periodic)."""
    edges = np.linspace(0.0, 1.0, 51)
    ph = np.concatenate([c.phase for c in train])
    y = np.concatenate([c.ankle_moment_nm_per_kg for c in train])
    idx = np.clip(np.digitize(ph, edges) - 1, 0, 49)
    means = np.array([y[idx == b].mean() for b in range(50)])
    centres = (edges[:-1] + edges[1:]) / 2

    def predict(phase: Array) -> Array:
        out: Array = np.interp(phase, centres, means, period=1.0)
        return out

    return predict


@dataclass
class Held:
    """Predictions on held-out cycles: per cycle the measured and predicted signals.

    ``bc`` / ``ref``: (n,) ankle moment of BC and the phase-mean reference; ``gmr_mean`` /
    ``gmr_sd``: (n, 3) angles (rad)."""

    cycles: list[Cycle]
    bc: list[Array]
    ref: list[Array]
    gmr_mean: list[Array]
    gmr_sd: list[Array]


def _predict(cyc: Cycle, bc: Any, gmr: Any, ref: Callable[[Array], Array]
             ) -> tuple[Array, Array, Array, Array]:
    mu, cov = gmr.predict(cyc.phase[:, None], return_cov=True)
    sd = np.sqrt(np.clip(np.diagonal(cov, axis1=1, axis2=2), 0.0, None))
    return (np.asarray(bc.predict(cyc.state), dtype=np.float64).reshape(-1),
            ref(cyc.phase), np.asarray(mu, dtype=np.float64), sd)


def held_out(train_sets: Sequence[Sequence[Cycle]], test_sets: Sequence[Sequence[Cycle]], *,
             seed: int, epochs: int | None = None, n_components: int | None = None) -> Held:
    """Fit on each ``train_sets[i]``, predict every cycle of ``test_sets[i]``; pooled."""
    out = Held([], [], [], [], [])
    for train, test in zip(train_sets, test_sets, strict=True):
        bc = fit_bc(train, seed=seed, epochs=epochs)
        gmr = fit_gmr(train, seed=seed, n_components=n_components)
        ref = phase_mean(train)
        for cyc in test:
            b, r, mu, sd = _predict(cyc, bc, gmr, ref)
            out.cycles.append(cyc)
            out.bc.append(b)
            out.ref.append(r)
            out.gmr_mean.append(mu)
            out.gmr_sd.append(sd)
    return out


def bootstrap_mean(sums: Array, counts: Array, rng: np.random.Generator, n_boot: int
                   ) -> dict[str, Any]:
    """Pooled mean ``Σ sums / Σ counts`` over cycles and its 95 % percentile interval, the
    cycles resampled with replacement ``n_boot`` times."""
    total = float(sums.sum() / counts.sum())
    k = len(sums)
    pick = rng.integers(0, k, size=(n_boot, k))
    boots = sums[pick].sum(axis=1) / counts[pick].sum(axis=1)
    lo, hi = np.percentile(boots, [2.5, 97.5])
    return {"value": total, "ci95": [float(lo), float(hi)], "n_cycles": k,
            "n_samples": int(counts.sum())}


def _abs_err_summary(err: list[Array], phases: list[Array], rng: np.random.Generator,
                     n_boot: int) -> dict[str, Any]:
    sums = np.array([np.abs(e).sum() for e in err])
    counts = np.array([float(e.size) for e in err])
    per_phase = []
    for b in range(PHASE_BINS):
        s, c = [], []
        for e, ph in zip(err, phases, strict=True):
            rows = (ph >= b / PHASE_BINS) & (ph < (b + 1) / PHASE_BINS)
            s.append(np.abs(e[rows]).sum())
            c.append(float(rows.sum()))
        cs = np.array(c)
        keep = cs > 0
        entry = bootstrap_mean(np.array(s)[keep], cs[keep], rng, n_boot)
        entry["phase_pct"] = [100 * b // PHASE_BINS, 100 * (b + 1) // PHASE_BINS]
        per_phase.append(entry)
    return {"mae": bootstrap_mean(sums, counts, rng, n_boot), "per_phase": per_phase}


def mae_summary(h: Held, *, seed: int, n_boot: int) -> dict[str, Any]:
    """Per learner, per joint: held-out MAE (SI) with its interval, overall and per phase bin."""
    rng = np.random.default_rng(seed)
    phases = [c.phase for c in h.cycles]
    meas = [c.ankle_moment_nm_per_kg for c in h.cycles]
    out: dict[str, Any] = {
        "bc": {ACTION_NAME: _abs_err_summary([p - m for p, m in zip(h.bc, meas, strict=True)],
                                             phases, rng, n_boot)},
        "phase_mean": {ACTION_NAME: _abs_err_summary(
            [p - m for p, m in zip(h.ref, meas, strict=True)], phases, rng, n_boot)},
        "gmr": {},
    }
    for j, name in enumerate(ANGLE_NAMES):
        err = [mu[:, j] - c.angles_rad[:, j] for mu, c in zip(h.gmr_mean, h.cycles, strict=True)]
        out["gmr"][name] = _abs_err_summary(err, phases, rng, n_boot)
    return out


def coverage_summary(h: Held, *, seed: int, n_boot: int) -> dict[str, Any]:
    """Per joint: the share of held-out samples inside the GMR's mean ± 2σ, with its interval
    (a Gaussian predictive band holds 95.4 % when the model's variance is right)."""
    rng = np.random.default_rng(seed)
    out: dict[str, Any] = {}
    for j, name in enumerate(ANGLE_NAMES):
        inside = [(np.abs(c.angles_rad[:, j] - mu[:, j]) <= 2 * sd[:, j]).astype(np.float64)
                  for c, mu, sd in zip(h.cycles, h.gmr_mean, h.gmr_sd, strict=True)]
        out[name] = bootstrap_mean(np.array([i.sum() for i in inside]),
                                   np.array([float(i.size) for i in inside]), rng, n_boot)
        out[name]["nominal"] = 0.9545
    return out


def normative_summary(cycles: Sequence[Cycle], w: WinterBands, *, seed: int, n_boot: int,
                      gmr: Any | None = None) -> dict[str, Any]:
    """Against Winter's natural-cadence mean ± SD (one SD band, his inter-subject spread):
    per joint the share of the cycles' samples (resampled at Winter's 2 % grid, 0–98 %) inside
    the band, with its interval; the RMS difference of the cycles' mean curve from Winter's mean;
    the mean of the cycles' own SD across the cycle beside Winter's mean SD; the same for the
    ankle moment; with ``gmr``, the GMR's mean σ beside them."""
    rng = np.random.default_rng(seed)
    grid = w.phase[:-1]
    out: dict[str, Any] = {}

    def one(curves: Array, mean: Array, sd: Array) -> dict[str, Any]:
        inside = (np.abs(curves - mean[None, :]) <= sd[None, :]).astype(np.float64)
        d = curves.mean(axis=0) - mean
        res = {
            "inside_1sd": bootstrap_mean(inside.sum(axis=1), np.full(len(curves), grid.size),
                                         rng, n_boot),
            "rms_mean_difference": float(np.sqrt(np.mean(d**2))),
            "own_sd_mean": float(curves.std(axis=0, ddof=1).mean()),
            "winter_sd_mean": float(sd.mean()),
        }
        return res

    for j, name in enumerate(ANGLE_NAMES):
        curves = np.array([np.interp(grid, c.phase, c.angles_rad[:, j]) for c in cycles])
        out[name] = one(curves, w.angle_mean_rad[:-1, j], w.angle_sd_rad[:-1, j])
        if gmr is not None:
            _, cov = gmr.predict(grid[:, None], return_cov=True)
            out[name]["gmr_sd_mean"] = float(np.sqrt(cov[:, j, j]).mean())
    curves = np.array([np.interp(grid, c.phase, c.ankle_moment_nm_per_kg) for c in cycles])
    out[ACTION_NAME] = one(curves, w.moment_mean[:-1, 2], w.moment_sd[:-1, 2])
    return out
