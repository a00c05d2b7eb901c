"""Several simulated patients × seeds × patient models: Table I with intervals.

``python -m replay.systems.hip_lift.study [--patients 0 1 2] [--seeds 0 1] [--models
cooperative bws]`` runs ``gait demo hip-lift`` (:func:`.demo.run_hip_lift_demo`, full size unless
``--sessions`` / ``--cycles`` / ``--samples-per-cycle`` say otherwise) once per simulated
patient (``population_seed`` = the patient: subject 0 of that population), training seed and
patient model (:data:`.physics.PATIENTS`), and pools per configuration ("defaults" / "paper",
see :data:`.demo.PAPER_SETTINGS`) and scenario:

- affected-foot swings scuffing (minimum mid-swing clearance ≤ 0): k / n with a 95 % Wilson
  interval (swings of one session are not independent: the interval is optimistic);
- affected and sound max toe clearance: the mean over runs of each run's Table I mean, with a 95 %
  Student-t interval over runs (one value per patient × seed).

Prints a Markdown table; ``--json PATH`` also writes the rows (atomically).
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gaitdata.stats.intervals import wilson
from replay.systems.hip_lift.physics import HipLiftRun
from replay.systems.hip_lift.report import SCENARIOS, table_i

__all__ = ["run_study", "study_rows"]


def _t_interval(v: Sequence[float]) -> tuple[float, float, float]:
    """(mean, low, high): the 95 % Student-t interval of the mean of ``v`` (nan bounds if n < 2)."""
    from scipy import stats

    a = np.asarray(v, dtype=np.float64)
    m = float(a.mean())
    if a.size < 2:
        return m, float("nan"), float("nan")
    h = float(stats.t.ppf(0.975, a.size - 1) * a.std(ddof=1) / math.sqrt(a.size))
    return m, m - h, m + h


def _cells(runs: Mapping[str, HipLiftRun]) -> dict[str, dict[str, float]]:
    tab = table_i(runs)
    out = {}
    for sc, run in runs.items():
        mins = run.min_clearance_m["affected"].reshape(-1)
        out[sc] = {"scuffed": float(np.sum(mins <= 0.0)), "swings": float(mins.size),
                   "affected_mm": tab[sc]["affected"]["mean_mm"],
                   "sound_mm": tab[sc]["sound"]["mean_mm"]}
    return out


def run_study(patients: Sequence[int], seeds: Sequence[int], models: Sequence[str],
              demo_options: Mapping[str, int] | None = None,
              log: Any = print) -> list[dict[str, Any]]:
    """One record per (model, patient, seed, configuration, scenario): the cells of
    :func:`_cells` (scuffed / swings of the affected foot, Table I means in mm)."""
    from replay.systems.hip_lift.demo import run_hip_lift_demo

    rec: list[dict[str, Any]] = []
    for model in models:
        for p in patients:
            for s in seeds:
                with tempfile.TemporaryDirectory() as tmp:
                    o = dict(demo_options or {})
                    res = run_hip_lift_demo(
                        Path(tmp) / "d", seed=s, log=lambda _m: None,
                        sim_options={"patient": model, "population_seed": p},
                        sessions=o.get("sessions", 5), cycles=o.get("cycles", 10),
                        samples_per_cycle=o.get("samples_per_cycle", 5000))
                ex = res.report.trajectories.extras
                for conf, runs in (("defaults", ex["runs"]), ("paper", ex["paper_runs"])):
                    for sc, cell in _cells(runs).items():
                        rec.append({"model": model, "patient": p, "seed": s,
                                    "configuration": conf, "scenario": sc, **cell})
                log(f"{model} patient {p} seed {s}: {sum(res.timings_s.values()):.0f} s")
    return rec


def study_rows(rec: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Pool :func:`run_study`'s records per (model, configuration, scenario) with intervals."""
    keys = sorted({(r["model"], r["configuration"], r["scenario"]) for r in rec},
                  key=lambda k: (k[0], k[1] != "paper", SCENARIOS.index(k[2])))
    rows = []
    for model, conf, sc in keys:
        sel = [r for r in rec if (r["model"], r["configuration"], r["scenario"]) == (model, conf,
                                                                                      sc)]
        k, n = int(sum(r["scuffed"] for r in sel)), int(sum(r["swings"] for r in sel))
        ci = wilson(k, n)
        rows.append({"model": model, "configuration": conf, "scenario": sc, "runs": len(sel),
                     "scuffed": k, "swings": n, "scuff_ci": [ci.low, ci.high],
                     "affected_mm": _t_interval([r["affected_mm"] for r in sel]),
                     "sound_mm": _t_interval([r["sound_mm"] for r in sel])})
    return rows


def markdown(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The pooled rows as a Markdown table."""
    def mm(t: Sequence[float]) -> str:
        return f"{t[0]:.1f} [{t[1]:.1f}, {t[2]:.1f}]"

    lines = ["| patient model | settings | scenario | runs | affected swings scuffing (95 % CI) "
             "| affected max clearance, mm (95 % CI) | sound, mm (95 % CI) |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        lo, hi = r["scuff_ci"]
        lines.append(f"| {r['model']} | {r['configuration']} | {r['scenario']} | {r['runs']} | "
                     f"{r['scuffed']} / {r['swings']} ({lo:.2f}–{hi:.2f}) | "
                     f"{mm(r['affected_mm'])} | {mm(r['sound_mm'])} |")
    return lines


def main(argv: Sequence[str] | None = None) -> int:
    """The command line of the module docstring."""
    import torch

    from gaitdata.util import atomic_write

    torch.set_num_threads(1)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    ap.add_argument("--patients", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--models", nargs="+", default=["cooperative", "bws"])
    ap.add_argument("--sessions", type=int, default=5)
    ap.add_argument("--cycles", type=int, default=10)
    ap.add_argument("--samples-per-cycle", type=int, default=5000)
    ap.add_argument("--json", type=Path, default=None)
    a = ap.parse_args(argv)
    rec = run_study(a.patients, a.seeds, a.models,
                    {"sessions": a.sessions, "cycles": a.cycles,
                     "samples_per_cycle": a.samples_per_cycle})
    rows = study_rows(rec)
    print("\n".join(markdown(rows)))
    if a.json is not None:
        text = json.dumps({"records": rec, "rows": rows}, indent=1)
        atomic_write(a.json, lambda p: p.write_text(text))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
