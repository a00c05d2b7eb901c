"""The study's report: summary (report.json), Markdown and the cohort figure.

``summary(study)``: ``groups.{bo,greedy}`` and ``between_groups`` are cohort 0 of the default
population (one study of the paper's size); ``cohorts`` every cohort of it (a list, ≥ 5 by
default) and ``cohort_distribution`` their spread; ``pooled`` all cohorts together;
``control`` the same for the λ-independent population; ``cause`` the measures the BO-vs-greedy
result is attributed with (docs/systems/force-field.md); ``people`` one row per person, cohort
and population; ``paper`` the paper's numbers.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from replay.systems.force_field.protocol import GroupResult
from replay.systems.force_field.report import PAPER
from replay.systems.force_field.study import (
    GROUPS,
    StudyResult,
    between_groups,
    group_stats,
    wilson,
)

__all__ = ["PAPER_P", "cohort_plot", "markdown", "summary"]

PAPER_P: dict[str, float] = {"p_te_pre": 0.959, "p_eg_pre": 0.376, "p_te_post": 0.005,
                             "p_eg_post": 0.048, "paired_training_p_te_max": 0.001,
                             "paired_training_p_eg_max": 0.001, "within_greedy_p_te": 0.005,
                             "within_greedy_p_eg": 0.088, "within_bo_p_te": 0.005,
                             "within_bo_p_eg": 0.0005}
"""The paper's p-values (sec. 4; "p = 0.000" for the BO group's EG read as < 0.001, shown as
0.0005; "p < 0.001" for the paired tests as their upper bound)."""


def _pooled(cohorts: list[dict[str, GroupResult]], name: str) -> GroupResult:
    parts = [c[name] for c in cohorts]

    def cat(attr: str) -> Any:
        return np.concatenate([getattr(p, attr) for p in parts])

    p0 = parts[0]
    return GroupResult(
        optimizer=p0.optimizer, subject_ids=cat("subject_ids"), lam=cat("lam"), eg_j=cat("eg_j"),
        te_m=cat("te_m"), j=cat("j"), engagement=cat("engagement"), pre_eg_j=cat("pre_eg_j"),
        pre_te_m=cat("pre_te_m"), post_eg_j=cat("post_eg_j"), post_te_m=cat("post_te_m"),
        skill_pre=cat("skill_pre"), skill_post=cat("skill_post"),
        recommended=cat("recommended"), grid=p0.grid, expected_j=cat("expected_j"),
        expected_j_se=cat("expected_j_se"), true_opt=cat("true_opt"), regret=cat("regret"),
        states=[s for p in parts for s in p.states],
    )


def _spread(values: list[float]) -> dict[str, float]:
    a = np.asarray(values, dtype=np.float64)
    return {"median": float(np.median(a)), "min": float(a.min()), "max": float(a.max()),
            "mean": float(a.mean())}


def _population(study: StudyResult, pop: str, n_initial: int) -> dict[str, Any]:
    cohorts = study.results[pop]
    seed = study.seed
    rows = []
    for c, res in enumerate(cohorts):
        stats = {g: group_stats(res[g], study.challenge, seed=seed + 10 * c,
                                n_initial=n_initial) for g in GROUPS}
        bt = between_groups(res["bo"], res["greedy"], n_initial=n_initial)
        rows.append({
            "cohort": c,
            "subject_ids": {g: res[g].subject_ids.tolist() for g in GROUPS},
            "te_change_pct": {g: stats[g]["te_change_pct"] for g in GROUPS},
            "eg_change_pct": {g: stats[g]["eg_change_pct"] for g in GROUPS},
            "te_change_ci95": {g: stats[g]["te_change_ci95"] for g in GROUPS},
            "eg_change_ci95": {g: stats[g]["eg_change_ci95"] for g in GROUPS},
            "regret_mean": {g: stats[g]["regret_mean"] for g in GROUPS},
            "p_te_post": bt["p_te_post"], "p_eg_post": bt["p_eg_post"],
            "p_te_pre": bt["p_te_pre"], "p_eg_pre": bt["p_eg_pre"],
            "paired_training_p_te": bt["paired_training"]["p_te"],
            "paired_training_p_eg": bt["paired_training"]["p_eg"],
        })
    n = len(rows)
    te_diff = [r["te_change_pct"]["bo"] - r["te_change_pct"]["greedy"] for r in rows]
    eg_diff = [r["eg_change_pct"]["bo"] - r["eg_change_pct"]["greedy"] for r in rows]
    bo_better_te = sum(d < 0 for d in te_diff)
    bo_sig_te = sum(r["p_te_post"] < 0.05 and d < 0 for r, d in zip(rows, te_diff, strict=True))
    gr_sig_te = sum(r["p_te_post"] < 0.05 and d > 0 for r, d in zip(rows, te_diff, strict=True))
    bo_sig_eg = sum(r["p_eg_post"] < 0.05 and d < 0 for r, d in zip(rows, eg_diff, strict=True))
    dist = {
        "n_cohorts": n,
        "te_change_pct": {g: _spread([r["te_change_pct"][g] for r in rows]) for g in GROUPS},
        "eg_change_pct": {g: _spread([r["eg_change_pct"][g] for r in rows]) for g in GROUPS},
        "te_change_bo_minus_greedy_pct": _spread(te_diff),
        "eg_change_bo_minus_greedy_pct": _spread(eg_diff),
        "bo_larger_te_drop": {"k": bo_better_te, "n": n, "ci95": list(wilson(bo_better_te, n))},
        "bo_significantly_lower_te_post": {"k": bo_sig_te, "n": n,
                                           "ci95": list(wilson(bo_sig_te, n))},
        "greedy_significantly_lower_te_post": {"k": gr_sig_te, "n": n,
                                               "ci95": list(wilson(gr_sig_te, n))},
        "bo_significantly_lower_eg_post": {"k": bo_sig_eg, "n": n,
                                           "ci95": list(wilson(bo_sig_eg, n))},
    }
    pooled = {g: _pooled(cohorts, g) for g in GROUPS}
    pooled_stats = {g: group_stats(pooled[g], study.challenge, seed=seed + 7,
                                   n_initial=n_initial) for g in GROUPS}
    first = {g: group_stats(cohorts[0][g], study.challenge, seed=seed, n_initial=n_initial)
             for g in GROUPS}
    return {
        "groups": first,
        "between_groups": between_groups(cohorts[0]["bo"], cohorts[0]["greedy"],
                                         n_initial=n_initial),
        "cohorts": rows,
        "cohort_distribution": dist,
        "pooled": {"groups": pooled_stats,
                   "between_groups": between_groups(pooled["bo"], pooled["greedy"],
                                                    n_initial=n_initial)},
        "_pooled_results": pooled,
    }


def _cause(study: StudyResult, pops: Mapping[str, dict[str, Any]]) -> dict[str, Any]:
    """Across all people of a population: regret vs outcome and engagement vs outcome."""
    from scipy.stats import spearmanr

    out: dict[str, Any] = {}
    for pop, doc in pops.items():
        pooled: dict[str, GroupResult] = doc["_pooled_results"]
        te_ch = np.concatenate([100 * (g.post_te_m - g.pre_te_m) / g.pre_te_m
                                for g in pooled.values()])
        eng = np.concatenate([g.engagement.mean(1) for g in pooled.values()])
        reg = np.concatenate([g.regret for g in pooled.values()])
        row: dict[str, Any] = {
            "n_people": int(te_ch.size),
            "spearman_te_change_vs_engagement": float(spearmanr(eng, te_ch).statistic),
        }
        if np.all(np.isfinite(reg)):
            row["spearman_te_change_vs_regret"] = float(spearmanr(reg, te_ch).statistic)
        row["groups"] = {
            g: {k: doc["pooled"]["groups"][g][k] for k in (
                "engagement_mean", "skill_gain_mean", "regret_mean", "lambda_mean",
                "lambda_to_challenge_mean", "lambda_to_challenge_optimised_mean",
                "j_optimum_to_challenge_mean")}
            for g in GROUPS}
        out[pop] = row
    return out


def summary(study: StudyResult, *, meta: Mapping[str, Any], n_initial: int) -> dict[str, Any]:
    """report.json's ``summary`` (module docstring)."""
    pops = {pop: _population(study, pop, n_initial) for pop in study.results}
    main = pops["inverted_u"]
    in_both = [int(i) for c in study.cohorts
               for i in set(c["bo"].tolist()) & set(c["greedy"].tolist())]
    people = []
    for pop, cohorts in study.results.items():
        for c, res in enumerate(cohorts):
            for g, r in res.items():
                for i, sid in enumerate(r.subject_ids.tolist()):
                    people.append({
                        "population": pop, "cohort": c, "group": g, "subject": sid,
                        "challenge": study.challenge[sid],
                        "te_pre_mm": float(r.pre_te_m[i] * 1e3),
                        "te_post_mm": float(r.post_te_m[i] * 1e3),
                        "eg_pre_j": float(r.pre_eg_j[i]), "eg_post_j": float(r.post_eg_j[i]),
                        "engagement_mean": float(r.engagement[i].mean()),
                        "skill_gain": float(r.skill_post[i] - r.skill_pre[i]),
                        "regret": _num(float(r.regret[i])),
                        "true_opt": _num(float(r.true_opt[i])),
                        "lambda": r.lam[i].tolist(),
                    })
    doc: dict[str, Any] = {
        "protocol": dict(meta),
        "people": people,
        "groups": main["groups"],
        "between_groups": main["between_groups"],
        "cohorts": main["cohorts"],
        "cohort_distribution": main["cohort_distribution"],
        "pooled": main["pooled"],
        "subjects_in_both_groups": in_both,
        "cause": _cause(study, pops),
        "paper": {"groups": PAPER, "p_values": PAPER_P, "n_per_group": 10},
    }
    if "control" in pops:
        ctl = pops["control"]
        doc["control"] = {k: v for k, v in ctl.items() if not k.startswith("_")}
        doc["control"]["population"] = "lambda_dependence = 0: engagement independent of λ"
    return doc


def _num(x: float) -> float | None:
    return x if np.isfinite(x) else None


def _p(p: float | None) -> str:
    return "–" if p is None else f"{p:.3g}"


def _ci(v: list[float]) -> str:
    return f"[{v[0]:+.1f}, {v[1]:+.1f}]"


def _pop_lines(title: str, doc: Mapping[str, Any], paper: bool) -> list[str]:
    lines = [f"### {title}", "",
             "| group | TE pre (mm) | TE post (mm) | TE change (95 % CI) | paper | EG pre (J) "
             "| EG post (J) | EG change (95 % CI) | paper | p TE (W) | p EG (W) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for which, groups in (("cohort 0", doc["groups"]), ("all cohorts", doc["pooled"]["groups"])):
        for g in GROUPS:
            s = groups[g]
            pt = f"{PAPER[g]['te_change_pct']:+.2f} %" if paper else "–"
            pe = f"{PAPER[g]['eg_change_pct']:+.2f} %" if paper else "–"
            lines.append(
                f"| {g} ({which}, n = {s['n_subjects']}) | {s['te_pre_mm']:.2f} ± "
                f"{s['te_pre_sd_mm']:.2f} | {s['te_post_mm']:.2f} ± {s['te_post_sd_mm']:.2f} "
                f"| {s['te_change_pct']:+.1f} % {_ci(s['te_change_ci95'])} | {pt} "
                f"| {s['eg_pre_j']:.2f} ± {s['eg_pre_sd_j']:.2f} | {s['eg_post_j']:.2f} ± "
                f"{s['eg_post_sd_j']:.2f} | {s['eg_change_pct']:+.1f} % "
                f"{_ci(s['eg_change_ci95'])} | {pe} | {_p(s['wilcoxon_p_te'])} "
                f"| {_p(s['wilcoxon_p_eg'])} |")
    lines += ["", "| between groups | p TE pre | p EG pre | p TE post | p EG post "
              "| paired TE (7–21) | paired EG (7–21) |", "|---|---|---|---|---|---|---|"]
    for which, bt in (("cohort 0", doc["between_groups"]),
                      ("all cohorts", doc["pooled"]["between_groups"])):
        pt = bt["paired_training"]
        lines.append(f"| {which} | {_p(bt['p_te_pre'])} | {_p(bt['p_eg_pre'])} "
                     f"| {_p(bt['p_te_post'])} | {_p(bt['p_eg_post'])} | {_p(pt['p_te'])} "
                     f"| {_p(pt['p_eg'])} |")
    if paper:
        pp = PAPER_P
        lines.append(f"| paper | {pp['p_te_pre']} | {pp['p_eg_pre']} | {pp['p_te_post']} "
                     f"| {pp['p_eg_post']} | < 0.001 | < 0.001 |")
    d = doc["cohort_distribution"]
    td = d["te_change_bo_minus_greedy_pct"]

    def kn(key: str) -> str:
        x = d[key]
        return f"{x['k']}/{x['n']} (95 % CI {x['ci95'][0]:.2f}–{x['ci95'][1]:.2f})"

    lines += [
        "",
        f"Over {d['n_cohorts']} cohorts: TE change BO − greedy median {td['median']:+.1f} points "
        f"(range {td['min']:+.1f} to {td['max']:+.1f}); BO the larger TE drop in "
        f"{kn('bo_larger_te_drop')}; BO significantly lower TE after training (rank-sum p < "
        f"0.05) in {kn('bo_significantly_lower_te_post')}, greedy in "
        f"{kn('greedy_significantly_lower_te_post')}; BO significantly lower EG in "
        f"{kn('bo_significantly_lower_eg_post')}.",
        "",
        "| cohort | TE change BO | TE change greedy | EG change BO | EG change greedy "
        "| p TE post | p EG post | regret BO (J) | regret greedy (J) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in doc["cohorts"]:
        rg = r["regret_mean"]
        lines.append(
            f"| {r['cohort']} | {r['te_change_pct']['bo']:+.1f} % "
            f"| {r['te_change_pct']['greedy']:+.1f} % | {r['eg_change_pct']['bo']:+.1f} % "
            f"| {r['eg_change_pct']['greedy']:+.1f} % | {_p(r['p_te_post'])} "
            f"| {_p(r['p_eg_post'])} | {_p(rg['bo'])} | {_p(rg['greedy'])} |")
    return [*lines, ""]


def markdown(doc: Mapping[str, Any]) -> list[str]:
    """report.md's lines from :func:`summary`'s document."""
    p = doc["protocol"]
    lines = [
        "# gait demo force-field: BO against greedy, two groups of different people",
        "",
        f"papers/bayesian-optimization-aan-upper-limb.txt, sec. 3.3. {p['n_cohorts']} cohorts, "
        f"each {p['n_per_group']} + {p['n_per_group']} different simulated people drawn from "
        f"one population (seed {p['seed']}, fixed before the run); familiarisation "
        f"({p['familiarisation']} transparent trial), TR1 ({p['transparent_trials']} "
        f"transparent trials), {p['n_initial']} + {p['n_optimised']} training trials, TR2; "
        f"J = EG − β·TE, β = {p['beta_j_per_m']:g} J/m. Subjects in both groups: "
        f"{len(doc['subjects_in_both_groups'])}. W: Wilcoxon signed-rank TR1 vs TR2 (within a "
        "group); between groups the Mann-Whitney rank-sum test; paired: t-test of the group-mean "
        "TE / EG over trials 7–21.",
        "",
    ]
    lines += _pop_lines("Default population (engagement an inverted U in λ)", doc, paper=True)
    if "control" in doc:
        lines += _pop_lines("Control population (engagement independent of λ)", doc["control"],
                            paper=False)
    lines += ["### Cause measures (all cohorts)", "",
              "| population | group | mean engagement | skill gain | regret (J) | mean λ "
              "| mean abs(λ − λ_c) trials 7–21 | abs(λ_J* − λ_c) |",
              "|---|---|---|---|---|---|---|---|"]
    for pop, row in doc["cause"].items():
        for g, s in row["groups"].items():
            lines.append(
                f"| {pop} | {g} | {s['engagement_mean']:.3f} | {s['skill_gain_mean']:.4f} "
                f"| {_p(s['regret_mean'])} | {s['lambda_mean']:.3f} "
                f"| {s['lambda_to_challenge_optimised_mean']:.3f} "
                f"| {_p(s['j_optimum_to_challenge_mean'])} |")
    lines.append("")
    for pop, row in doc["cause"].items():
        extra = (f", vs regret {row['spearman_te_change_vs_regret']:+.2f}"
                 if "spearman_te_change_vs_regret" in row else "")
        lines.append(f"- {pop}: Spearman ρ of a person's TE change with their mean engagement "
                     f"{row['spearman_te_change_vs_engagement']:+.2f}{extra} "
                     f"(n = {row['n_people']})")
    lines += ["", "Figures: fig7_pre_post.png, fig8_training.png (cohort 0, as the paper's "
              "Fig. 7 and 8), regret.png, gp_posterior.png, cohorts.png.", ""]
    return lines


def cohort_plot(doc: Mapping[str, Any], path: Path) -> Path:
    """TE and EG change per cohort and group, both populations, the paper's values dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from gaitdata.util import atomic_write

    pops = [("default", doc)] + ([("control", doc["control"])] if "control" in doc else [])
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    colours = {"bo": "tab:blue", "greedy": "tab:orange"}
    for ax, key in zip(axes, ("te_change_pct", "eg_change_pct"), strict=True):
        for k, (_pop, d) in enumerate(pops):
            for j, g in enumerate(GROUPS):
                x = 2 * k + j
                ys = [r[key][g] for r in d["cohorts"]]
                ax.scatter(np.full(len(ys), x) + np.linspace(-0.15, 0.15, len(ys)), ys,
                           color=colours[g], s=18, label=g if k == 0 else None)
        for g in GROUPS:
            ax.axhline(PAPER[g][key], color=colours[g], ls="--", lw=1)
        ax.set_xticks(range(2 * len(pops)),
                      [f"{pop}\n{g}" for pop, _ in pops for g in GROUPS])
        ax.set_ylabel(f"{key.split('_')[0].upper()} change TR1→TR2 (%)")
        ax.grid(True, axis="y", alpha=0.3)
    axes[0].legend(title="dashed: paper")
    axes[0].set_title("(a) trajectory error change per cohort")
    axes[1].set_title("(b) EG change per cohort")
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=100), suffix=".png")
    plt.close(fig)
    return path
