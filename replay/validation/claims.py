"""Two claims on top of closed-loop validation: a sequential pass-rate claim and a paired
comparison of two policies.

- :func:`sequential_claim`: episodes in batches until Wald's SPRT
  (:class:`gaitdata.stats.SPRT`) decides whether the pass rate (every gate, per episode) exceeds
  the target; batch ``b`` (0-based) runs with seed ``seed + b`` on simulated people
  ``b·size … (b + 1)·size − 1`` (or the one ``--subject`` for all), so no episode repeats another.
- :func:`paired_comparison`: baseline and candidate validated with the same arguments — the same
  seed, hence the same simulated people, initial settings and simulator noise streams — and compared
  episode by episode: per gate and overall the paired pass-rate difference (candidate − baseline)
  with its bootstrap interval and McNemar's exact p, per metric the paired mean difference with its
  interval and the Wilcoxon signed-rank p, and the non-inferiority decision on the overall rate.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from gaitdata.stats import SPRT, paired_metric, paired_rate
from replay.validation.summary import episode_metrics

__all__ = ["paired_comparison", "sequential_claim"]


def sequential_claim(
    run_batch: Callable[[int, int, int], Any],
    sprt: SPRT,
    batch_size: int,
    *,
    confidence: float = 0.95,
    method: str = "clopper-pearson",
) -> dict[str, Any]:
    """Run ``run_batch(batch_index, first_episode, size)`` (a closed-loop
    :class:`~replay.simulated.ValidationReport`) until the SPRT decides; the claim as a dict:
    ``decision``, ``episodes``, ``passed``, ``interval``, ``design``, ``history``, ``batches``."""
    batches: list[dict[str, Any]] = []

    def batch(start: int, size: int) -> list[bool]:
        rep = run_batch(len(batches), start, size)
        ok = rep.episode_passed()
        failed: dict[str, int] = {}
        for g in rep.gates:
            if g.failed_episodes():
                failed[g.name] = len(g.failed_episodes())
        batches.append({
            "batch": len(batches),
            "first_episode": start,
            "episodes": size,
            "passed": int(sum(ok)),
            "seed": rep.seeds["seed"],
            "subjects": rep.config.get("subjects"),
            "failed_gates": failed,
        })
        return [bool(v) for v in ok]

    dec = sprt.run(batch, batch_size, confidence=confidence, method=method)
    out = dec.to_dict()
    out["batch_size"] = batch_size
    out["batches"] = batches
    out["errors"] = (
        f"P(pass | rate <= {sprt.target:g}) <= {sprt.alpha:g}; "
        f"P(fail | rate >= {sprt.p1:g}) <= {sprt.beta:g} (Wald's bounds)"
    )
    return out


def paired_comparison(base: Any, cand: Any, *, margin: float = 0.05, confidence: float = 0.95,
                      n_boot: int = 2000, seed: int = 0) -> dict[str, Any]:
    """Paired comparison of two closed-loop reports over the same episodes (see the module doc)."""
    n = base.trajectories.n_episodes
    if cand.trajectories.n_episodes != n:
        from gaitdata.errors import ConfigError

        raise ConfigError(
            f"paired comparison: baseline has {n} episodes, candidate "
            f"{cand.trajectories.n_episodes}; run both with the same arguments"
        )
    same_start = bool(np.array_equal(base.trajectories.settings[:, 0],
                                     cand.trajectories.settings[:, 0]))
    kw: dict[str, Any] = {"confidence": confidence, "n_boot": n_boot, "seed": seed}
    overall = paired_rate(np.asarray(base.episode_passed(), float),
                          np.asarray(cand.episode_passed(), float), margin=margin, **kw)

    def gate_ok(rep: Any, name: str) -> np.ndarray:
        bad = rep.gate(name).failed_episodes() if rep.has_gate(name) else set()
        return np.array([0.0 if e in bad else 1.0 for e in range(n)])

    names = [g.name for g in base.gates if cand.has_gate(g.name)]
    gates = {g: paired_rate(gate_ok(base, g), gate_ok(cand, g), margin=margin, **kw).to_dict()
             for g in names}
    mb, mc = episode_metrics(base), episode_metrics(cand)
    metrics = {}
    for k in mb:
        if k in mc:
            pm = paired_metric(mb[k]["values"], mc[k]["values"], **kw)
            metrics[k] = {"unit": mb[k]["unit"], **pm.to_dict()}
    d = overall.difference
    verdict = (
        f"candidate not worse than baseline at margin {margin:g}: pass-rate difference "
        f"{d.estimate:+.3f} [{d.low:+.3f}, {d.high:+.3f}]"
        if overall.not_worse
        else f"candidate may be worse than baseline by more than {margin:g}: pass-rate "
        f"difference {d.estimate:+.3f} [{d.low:+.3f}, {d.high:+.3f}]"
    )
    return {
        "kind": "paired_comparison",
        "not_worse": overall.not_worse,
        "verdict": verdict,
        "episodes": n,
        "same_initial_settings": same_start,
        "same_subjects": base.config.get("subjects") == cand.config.get("subjects"),
        "seeds": base.seeds,
        "baseline": base.policy,
        "candidate": cand.policy,
        "overall": overall.to_dict(),
        "gates": gates,
        "metrics": metrics,
        "bootstrap": {"resamples": n_boot, "seed": seed, "confidence": confidence,
                      "method": "paired percentile bootstrap over episodes"},
    }
