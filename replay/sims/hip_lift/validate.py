"""Closed-loop validation of a hip-lift policy: the robot imitates, the gates judge, a report.

:func:`validate_hip_lift` runs the policy in the simulator (``"imitation"``: the robot follows
the policy's x_r for the tracked patient state under TDE impedance control) on ``episodes``
sessions of the patient, and — for the paper's comparison — the same patient unassisted and with
the simulated therapist (``"demonstration"``; the demo passes the recorded demonstrations
instead). Gates on the imitation (:data:`GATES`):

- ``no_scuffing``: the minimum mid-swing toe clearance of BOTH feet is above 0 in every swing;
- ``rope_force``: the rope tension stays within ``rope_force_limit_n`` in every cycle;
- ``robot_speed``: the robot's lift-axis speed stays within ``robot_speed_limit_m_s``;
- ``finite``: every simulated signal is finite.

:func:`write_report` writes ``report.json`` (``passed``, ``gates``, ``summary`` — the shape of
:func:`replay.sims.hip_lift.analysis.summary` — Table I, KS fractions, config, policy sha256),
``report.md`` (Table I, gates, KS) and ``fig4.png`` / ``fig5.png``.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gaitdata.errors import PolicyFormatError
from replay.sims.hip_lift.analysis import (
    SCENARIOS,
    fig4_plot,
    fig5_plot,
    ks_results,
    summary,
    table_i,
    table_i_markdown,
)
from replay.sims.hip_lift.batch import HipLiftBatch, HipLiftConfig, HipLiftRun, Policy

__all__ = ["GATES", "HipLiftGate", "HipLiftReport", "hip_lift_gates", "policy_function",
           "validate_hip_lift", "write_report"]

GATES = ("no_scuffing", "rope_force", "robot_speed", "finite")


@dataclass
class HipLiftGate:
    """One gate's verdict: worst value and its limit (SI), failing episodes."""

    name: str
    passed: bool
    detail: str
    worst: float
    limit: float
    failing_episodes: list[int] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        """JSON-able form."""
        return {"name": self.name, "passed": self.passed, "detail": self.detail,
                "worst": _num(self.worst), "limit": _num(self.limit),
                "failing_episodes": self.failing_episodes}


def _num(v: float) -> float | None:
    return float(v) if np.isfinite(v) else None


def hip_lift_gates(run: HipLiftRun, cfg: HipLiftConfig) -> list[HipLiftGate]:
    """The four gates (module docstring) evaluated on an imitation run."""
    mins = np.minimum(run.min_clearance_m["affected"], run.min_clearance_m["sound"])  # (E, C)
    worst_clear = float(np.nanmin(mins))
    bad = np.flatnonzero(~np.all(mins > 0.0, axis=1)).tolist()
    n_bad = int(np.sum(~(mins > 0.0)))
    gates = [HipLiftGate(
        "no_scuffing", not bad,
        f"{n_bad} of {mins.size} swings with a minimum mid-swing toe clearance <= 0 (worst "
        f"{1000 * worst_clear:.1f} mm)", worst_clear, 0.0, bad)]
    for name, arr, limit, unit, scale in (
        ("rope_force", run.peak_rope_force_n, cfg.rope_force_limit_n, "N", 1.0),
        ("robot_speed", run.peak_robot_speed_m_s, cfg.robot_speed_limit_m_s, "m/s", 1.0),
    ):
        worst = float(np.nanmax(arr))
        fail = np.flatnonzero(~np.all(arr <= limit, axis=1)).tolist()
        gates.append(HipLiftGate(name, not fail, f"peak {worst * scale:.3g} {unit}, limit "
                                 f"{limit:.3g} {unit}", worst, limit, fail))
    fin = np.flatnonzero(~np.all(run.finite, axis=1)).tolist()
    gates.append(HipLiftGate("finite", not fin, "all signals finite" if not fin else
                             f"non-finite signals in episodes {fin}", float(len(fin)), 0.0, fin))
    return gates


def policy_function(policy: Any) -> Policy:
    """A fitted learner (or an artifact path) as ``states (E, 2) -> x_r (E,)``."""
    if isinstance(policy, str | Path):
        import learners

        policy = learners.load(policy)
    n_in = getattr(policy, "n_features_in_", None)
    if n_in is not None and n_in != 2:
        raise PolicyFormatError(
            f"hip-lift: the policy takes {n_in} inputs; the hip-lift robot gives it the patient "
            "state [delta_toe_x_m, sound_toe_velocity_m_s] (2 inputs) — fit it with "
            "`gait fit gmr` on a hip-lift demonstration dataset"
        )

    def act(states: np.ndarray) -> np.ndarray:
        out = np.asarray(policy.predict(states), dtype=np.float64)
        return out.reshape(states.shape[0], -1)[:, 0]

    return act


@dataclass
class HipLiftReport:
    """Result of :func:`validate_hip_lift`."""

    runs: dict[str, HipLiftRun]
    gates: list[HipLiftGate]
    config: dict[str, Any]
    policy: dict[str, Any]
    extra_runs: dict[str, HipLiftRun] = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        """Every gate passed."""
        return all(g.passed for g in self.gates)

    def summary(self) -> dict[str, Any]:
        """The issue's summary shape (:func:`replay.sims.hip_lift.analysis.summary`)."""
        return summary(self.runs)

    def summary_lines(self) -> list[str]:
        """Human-readable lines: verdict, gates, Table I."""
        lines = [f"hip-lift validation: {'PASSED' if self.passed else 'FAILED'}"]
        lines += [f"  [{'ok' if g.passed else 'FAIL'}] {g.name}: {g.detail}" for g in self.gates]
        lines += table_i_markdown(self.runs, self.extra_runs)
        return lines


def validate_hip_lift(
    policy: Any,
    *,
    episodes: int = 5,
    seed: int = 1,
    config: HipLiftConfig | None = None,
    subject: int = 0,
    cycles: int | None = None,
    demonstration: HipLiftRun | None = None,
    compare: bool = True,
) -> HipLiftReport:
    """Imitation (+ unassisted and demonstration comparisons) and the gates; see the module doc."""
    cfg = config if config is not None else HipLiftConfig()
    act = policy_function(policy)
    batch = HipLiftBatch(episodes, seed=seed, config=cfg, subjects=[subject] * episodes)
    runs: dict[str, HipLiftRun] = {}
    if compare:
        runs["unassisted"] = batch.run("unassisted", cycles=cycles)
        runs["demonstration"] = (demonstration if demonstration is not None
                                 else batch.run("demonstration", cycles=cycles))
    runs["imitation"] = batch.run("imitation", act, cycles=cycles)
    cfg_json: dict[str, Any] = dataclasses.asdict(cfg)
    cfg_json.update({"episodes": episodes, "seed": seed, "subject": subject})
    return HipLiftReport(
        runs={k: runs[k] for k in SCENARIOS if k in runs},
        gates=hip_lift_gates(runs["imitation"], cfg), config=cfg_json,
        policy={"path": str(policy) if isinstance(policy, str | Path) else None},
    )


def write_report(rep: HipLiftReport, out_dir: str | Path, *, n: int = 5000) -> dict[str, Path]:
    """``report.json``, ``report.md``, ``fig4.png``, ``fig5.png`` under ``out_dir`` (atomic)."""
    from gaitdata.util import atomic_write, to_jsonable

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    allruns = {**rep.runs, **rep.extra_runs}
    ks = ks_results(rep.runs, n=n) if "imitation" in rep.runs else {}
    doc = {
        "system": "hip-lift",
        "passed": rep.passed,
        "gates": [g.to_json() for g in rep.gates],
        "summary": rep.summary(),
        "table_i": table_i(allruns),
        "ks_dissimilar_fraction": {k: v["dissimilar_fraction"] for k, v in ks.items()},
        "config": rep.config,
        "policy": rep.policy,
    }
    paths = {"json": out / "report.json", "markdown": out / "report.md",
             "fig4": out / "fig4.png", "fig5": out / "fig5.png"}
    text = json.dumps(to_jsonable(doc), indent=2, allow_nan=False)
    atomic_write(paths["json"], lambda p: p.write_text(text + "\n", encoding="utf-8"))
    md = ["# hip-lift validation", "", f"**{'PASSED' if rep.passed else 'FAILED'}**", "",
          "## Gates", ""]
    md += [f"- {'✅' if g.passed else '❌'} `{g.name}`: {g.detail}" for g in rep.gates]
    md += ["", "## Table I — maximum toe clearance per swing, mean ± SD", ""]
    md += table_i_markdown(rep.runs, rep.extra_runs)
    md += ["", "## Fig. 5 — Kolmogorov–Smirnov per normalised index (imitation, affected foot)",
           "", "| compared with | share of the cycle with h = 1 (dissimilar, p < 0.05) |",
           "|---|---|"]
    md += [f"| {k} | {100 * v['dissimilar_fraction']:.1f} % |" for k, v in ks.items()]
    md += ["", "![Fig. 4](fig4.png)", "", "![Fig. 5](fig5.png)", ""]
    atomic_write(paths["markdown"], lambda p: p.write_text("\n".join(md), encoding="utf-8"))
    atomic_write(paths["fig4"], lambda p: fig4_plot(rep.runs, p, n=n), suffix=".png")
    atomic_write(paths["fig5"], lambda p: fig5_plot(ks, p), suffix=".png")
    return paths
