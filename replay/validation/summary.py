"""Intervals of a closed-loop report: pass rates per gate and overall, bootstrap intervals on every
per-episode metric, and the requirement trace.

- pass rates: ``k`` of ``n`` episodes passed a gate (every gate, for ``overall``), with a
  Clopper–Pearson (default) or Wilson interval at ``confidence``
  (:func:`gaitdata.stats.rate_interval`);
- per-episode metrics: the episode's updates to converge (episodes that never converge left out
  of its mean, counted beside it), its final ``|state|`` per state dimension (display units), and
  its margin fraction per gate (:mod:`replay.validation.trace`); each with the seeded
  percentile-bootstrap interval of its mean over episodes (``default_rng(seed)``, 2000 resamples).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gaitdata.stats import bootstrap_interval, rate_interval
from replay.validation.trace import Requirement, requirement_trace

__all__ = ["episode_metrics", "pass_rates", "report_requirements", "report_statistics"]


def pass_rates(report: Any, confidence: float = 0.95,
               method: str = "clopper-pearson") -> dict[str, Any]:
    """``{"overall": {...}, "gates": {name: {...}}}``: passed, episodes, rate and interval."""
    n = report.trajectories.n_episodes
    ok = report.episode_passed()

    def one(k: int) -> dict[str, Any]:
        iv = rate_interval(k, n, confidence, method)
        return {"passed": k, "episodes": n, "rate": iv.estimate, "interval": iv.to_dict()}

    return {
        "overall": one(int(sum(ok))),
        "gates": {g.name: one(n - len(g.failed_episodes())) for g in report.gates},
    }


def report_requirements(report: Any) -> list[Requirement]:
    """The requirement trace of a :class:`~replay.simulated.ValidationReport`."""
    from gaitdata import registry

    own = dict(registry.hook(report.spec.name, "report_captions") or {})
    notes = {str(k).split(".", 1)[1]: str(v) for k, v in own.items()
             if str(k).startswith("gate.")}
    sim_gates = report.simulator.gates(dict(report.config.get("gates", {}).get("sim") or {}))
    return requirement_trace(report.trajectories, report.spec, report.gates, sim_gates,
                             report.config.get("gates"), notes)


def episode_metrics(report: Any, reqs: list[Requirement] | None = None) -> dict[str, Any]:
    """Per-episode metrics by name: ``{"values": [E], "unit": str}`` (see the module doc)."""
    t = report.trajectories
    spec = report.spec
    out: dict[str, Any] = {}
    if spec.tolerance is not None:
        conv = report.updates_to_converge().astype(np.float64)
        out["updates_to_converge"] = {
            "values": np.where(conv >= 0, conv, np.nan).tolist(), "unit": "updates",
        }
    for j, d in enumerate(spec.state):
        out[f"final_abs_{d.name}"] = {
            "values": np.abs(d.to_display(t.state[:, -1, j])).tolist(), "unit": d.shown_unit,
        }
    for r in reqs if reqs is not None else report_requirements(report):
        if any(np.isfinite(v) for v in r.episode_margin_fraction):
            out[f"margin_fraction_{r.name}"] = {
                "values": list(r.episode_margin_fraction), "unit": "1",
            }
    return out


def report_statistics(report: Any, confidence: float = 0.95, method: str = "clopper-pearson",
                      n_boot: int = 2000, seed: int | None = None) -> dict[str, Any]:
    """``pass_rates``, ``metric_intervals`` and ``requirements`` of a closed-loop report."""
    reqs = report_requirements(report)
    s = int(report.seeds.get("seed", 0)) if seed is None else int(seed)
    metrics = {}
    for name, m in episode_metrics(report, reqs).items():
        v = np.asarray(m["values"], dtype=np.float64)
        iv = bootstrap_interval(v, confidence=confidence, n_boot=n_boot, seed=s)
        metrics[name] = {
            "unit": m["unit"],
            "mean": iv.to_dict(),
            "episodes_measured": int(np.isfinite(v).sum()),
            "values": [float(x) if np.isfinite(x) else None for x in v],
        }
    return {
        "pass_rates": pass_rates(report, confidence, method),
        "metric_intervals": metrics,
        "metric_intervals_method": {"method": "percentile bootstrap of the mean over episodes",
                                    "resamples": n_boot, "seed": s, "confidence": confidence},
        "requirements": [r.to_dict() for r in reqs],
    }
