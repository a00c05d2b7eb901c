"""``gait demo force-field``: BO against greedy in two groups of different simulated people.

papers/bayesian-optimization-aan-upper-limb.txt, sec. 3.3, on the ``force-field`` simulator
(:mod:`.study`): ``cohorts`` (default 5) independent cohorts of 10 + 10 different people drawn
from one population (seed fixed before the run), familiarisation, TR1, 6 + 15 training trials,
TR2; the same cohorts again in the control population whose engagement does not depend on λ.
Writes ``report.json`` (``summary``: groups.{bo,greedy}, between_groups, cohorts,
cohort_distribution, pooled, control, cause, paper), ``report.md`` and the figures (the paper's
Fig. 7 and 8 for cohort 0, regret, GP posterior, cohorts.png) into ``OUT``.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from gaitdata.errors import ConfigError

__all__ = ["QUICK", "force_field_demo"]

QUICK: dict[str, Any] = {"v_ref_m_s": 0.1, "n_initial": 3, "n_optimised": 2,
                         "transparent_trials": 1, "grid_points": 5, "grid_repeats": 1}
"""``--quick``: a 5× faster pace (6 s trials), 3 + 2 training trials, a coarse optimum grid, the
paper's two figures only (Fig. 7, 8) and cohorts.png."""

_FULL: dict[str, Any] = {"grid_points": 10, "grid_repeats": 6}
"""The demo's optimum grid (the replay's default 19 × 24 would be 20 000 trials here)."""


def force_field_demo(
    out: Path, *, seed: int, quick: bool, options: dict[str, Any], log: Callable[[str], None]
) -> int:
    """Run the study into ``out``; ``options``: ``cohorts`` (default 5), ``subjects`` (per group,
    default 10; 2 with ``--quick``), ``control`` (run the control population, default true) and
    any ``force-field`` simulator option. Returns 0 when every gate passed, 1 otherwise."""
    from gaitdata.util import atomic_write, to_jsonable
    from replay.systems.force_field import report as rep
    from replay.systems.force_field import study_report
    from replay.systems.force_field.simulator import ForceFieldSimulator
    from replay.systems.force_field.study import POPULATIONS, run_study

    opts = dict(options)
    cohorts = opts.pop("cohorts", 5)
    subjects = opts.pop("subjects", 2 if quick else 10)
    control = opts.pop("control", True)
    for name, v in (("cohorts", cohorts), ("subjects", subjects)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ConfigError(f"gait demo force-field: {name} must be an integer >= 1, got {v!r}")
    if subjects < 2:
        raise ConfigError("gait demo force-field: subjects must be >= 2 per group (the tests "
                          f"need two people), got {subjects}")
    if not isinstance(control, bool):
        raise ConfigError(f"gait demo force-field: control must be true or false, got {control!r}")
    sim = ForceFieldSimulator({**_FULL, **(QUICK if quick else {}), **opts})
    proto = sim.protocol
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    pops = POPULATIONS if control else {"inverted_u": POPULATIONS["inverted_u"]}
    log(f"[1/3] study: {cohorts} cohorts × ({subjects} BO + {subjects} greedy) people, "
        f"populations {', '.join(pops)}; seed {seed} ({'quick' if quick else 'full'}) ...")
    t0 = time.perf_counter()
    study = run_study(seed, n_cohorts=cohorts, n_per_group=subjects, config=sim.sim_config,
                      proto=proto, populations=pops,
                      progress=lambda m: log(f"      {m}") if m.startswith("population") else None)
    log(f"      done in {time.perf_counter() - t0:.0f} s")
    meta = {**sim.meta(subjects, seed), "n_per_group": subjects, "n_cohorts": cohorts,
            "familiarisation": 1, "n_optimised": proto.n_optimised, "quick": quick,
            "populations": dict(pops)}
    summary = study_report.summary(study, meta=meta, n_initial=proto.n_initial)
    gates = []
    for pop, res in study.results.items():
        flat = {f"{c}/{g}": grp for c, r in enumerate(res) for g, grp in r.items()}
        for gate in sim.protocol_gates(flat):
            d = gate.to_dict()
            d["population"] = pop
            gates.append(d)
    passed = all(g["passed"] for g in gates) and not summary["subjects_in_both_groups"]
    doc = {"demo": "force-field", "sim": "force-field",
           "paper": "bayesian-optimization-aan-upper-limb.txt", "passed": passed,
           "gates": gates, "summary": summary}
    log(f"[2/3] figures -> {out}")
    files = rep.plots(study.results["inverted_u"][0], out, n_initial=proto.n_initial,
                      paper_only=quick)
    study_report.cohort_plot(summary, out / "cohorts.png")
    text = json.dumps(to_jsonable(doc), indent=1, allow_nan=False)
    atomic_write(out / "report.json", lambda p: p.write_text(text + "\n"))
    md = "\n".join([*study_report.markdown(summary), "## Gates", "",
                    *[f"- {g['population']}: {g['name']}: "
                      f"{'passed' if g['passed'] else 'FAILED'}" for g in gates], ""])
    atomic_write(out / "report.md", lambda p: p.write_text(md))
    log(f"[3/3] report: report.json, report.md, {', '.join(sorted(p.name for p in files.values()))}"
        ", cohorts.png")
    g, b = summary["groups"], summary["between_groups"]
    log(f"  cohort 0: TE {g['bo']['te_change_pct']:+.1f} % BO vs "
        f"{g['greedy']['te_change_pct']:+.1f} % greedy (paper −34.59 / −16.65), p post "
        f"{b['p_te_post']:.3g}; EG {g['bo']['eg_change_pct']:+.1f} % vs "
        f"{g['greedy']['eg_change_pct']:+.1f} % (paper −9.71 / −4.56), p post "
        f"{b['p_eg_post']:.3g}")
    d = summary["cohort_distribution"]["bo_larger_te_drop"]
    log(f"  BO the larger TE drop in {d['k']}/{d['n']} cohorts")
    return 0 if passed else 1
