"""The force-field replay's report: the paper's measures per group, Markdown and figures.

- per trial and per group: J, EG, TE (and λ, engagement) means (the paper's Fig. 8, with the
  slopes of TE and EG over trials 7–21);
- pre/post-training TE and EG (transparent sessions), their change in % beside the paper's
  (BO: TE −34.59 %, EG −9.71 %; greedy: TE −16.65 %, EG −4.56 %; sec. 4) and the Wilcoxon
  signed-rank p-value per group (Fig. 7);
- the recommended λ against each subject's true optimum: regret in J and |λ_rec − λ*|;
- figures: ``fig7_pre_post.png``, ``fig8_training.png``, ``regret.png``,
  ``gp_posterior.png`` (Fig. 9: one BO subject's GP after 6, 13 and 20 trials).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from replay.systems.force_field.protocol import GroupResult

__all__ = ["PAPER", "markdown", "plots", "summary"]

PAPER: dict[str, dict[str, float]] = {
    "bo": {"te_change_pct": -34.59, "eg_change_pct": -9.71, "te_pre_mm": 5.81,
           "te_post_mm": 3.80, "eg_pre_j": 3.71, "eg_post_j": 3.34},
    "greedy": {"te_change_pct": -16.65, "eg_change_pct": -4.56, "te_pre_mm": 5.85,
               "te_post_mm": 4.87, "eg_pre_j": 3.86, "eg_post_j": 3.67},
}
"""The paper's group results (sec. 4; BO = experimental group, greedy = control group)."""

_NAMES = {"bo": "BO (PI)", "greedy": "greedy ±0.1", "random": "random"}


def _wilcoxon(a: NDArray[np.float64], b: NDArray[np.float64]) -> float | None:
    from scipy.stats import wilcoxon

    if a.size < 2 or np.allclose(a, b):
        return None
    return float(wilcoxon(a, b).pvalue)


def _num(x: float) -> float | None:
    """``x``, or None when it is NaN (no true-optimum grid: ``true_optimum = false``)."""
    return x if np.isfinite(x) else None


def _slope(y: NDArray[np.float64]) -> float:
    x = np.arange(y.size, dtype=np.float64)
    return float(np.polyfit(x, y, 1)[0]) if y.size >= 2 else float("nan")


def _group_summary(g: GroupResult, n_initial: int) -> dict[str, Any]:
    ch = g.change_pct()
    mm = 1e3
    late = slice(n_initial, None)
    return {
        "n_subjects": int(g.subject_ids.size),
        "te_pre_mm": float(g.pre_te_m.mean() * mm), "te_pre_sd_mm": float(g.pre_te_m.std() * mm),
        "te_post_mm": float(g.post_te_m.mean() * mm),
        "te_post_sd_mm": float(g.post_te_m.std() * mm),
        "eg_pre_j": float(g.pre_eg_j.mean()), "eg_pre_sd_j": float(g.pre_eg_j.std()),
        "eg_post_j": float(g.post_eg_j.mean()), "eg_post_sd_j": float(g.post_eg_j.std()),
        "te_change_pct": ch["te"], "eg_change_pct": ch["eg"],
        "wilcoxon_p_te": _wilcoxon(g.pre_te_m, g.post_te_m),
        "wilcoxon_p_eg": _wilcoxon(g.pre_eg_j, g.post_eg_j),
        "regret_mean": _num(float(g.regret.mean())),
        "regret_median": _num(float(np.median(g.regret))),
        "lambda_error_mean": _num(float(np.abs(g.recommended - g.true_opt).mean())),
        "true_curve_se_mean": (float(np.nanmean(g.expected_j_se))
                               if np.isfinite(g.expected_j_se).any() else None),
        "j_mean": float(g.j.mean()), "engagement_mean": float(g.engagement.mean()),
        "skill_gain_mean": float((g.skill_post - g.skill_pre).mean()),
        "te_slope_mm_per_trial_7_21": _slope(g.te_m[:, late].mean(0) * mm),
        "eg_slope_j_per_trial_7_21": _slope(g.eg_j[:, late].mean(0)),
        "per_trial": {
            "lambda": g.lam.mean(0).tolist(), "j": g.j.mean(0).tolist(),
            "eg_j": g.eg_j.mean(0).tolist(), "te_mm": (g.te_m.mean(0) * mm).tolist(),
            "engagement": g.engagement.mean(0).tolist(),
        },
    }


def summary(groups: Mapping[str, GroupResult], *, n_initial: int,
            meta: Mapping[str, Any]) -> dict[str, Any]:
    """JSON-able summary (report.json's "summary"): protocol, groups, the paper, subjects."""
    subjects = []
    for name, g in groups.items():
        for i, sid in enumerate(g.subject_ids):
            subjects.append({
                "group": name, "subject": int(sid), "true_opt": _num(float(g.true_opt[i])),
                "recommended": float(g.recommended[i]), "regret": _num(float(g.regret[i])),
                "te_pre_mm": float(g.pre_te_m[i] * 1e3), "te_post_mm": float(g.post_te_m[i] * 1e3),
                "eg_pre_j": float(g.pre_eg_j[i]), "eg_post_j": float(g.post_eg_j[i]),
                "lambda": g.lam[i].tolist(), "j": g.j[i].tolist(),
            })
    return {
        "protocol": dict(meta),
        "groups": {name: _group_summary(g, n_initial) for name, g in groups.items()},
        "paper": PAPER,
        "subjects": subjects,
    }


def _fmt_p(p: float | None) -> str:
    return "–" if p is None else f"{p:.3g}"


def markdown(doc: Mapping[str, Any]) -> list[str]:
    """The report's Markdown section from :func:`summary`'s document."""
    proto = doc["protocol"]
    lines = [
        "## Force-field training (papers/bayesian-optimization-aan-upper-limb.txt)",
        "",
        f"{proto['n_subjects']} simulated subjects per group (twins: the same population in "
        f"every group), {proto['transparent_trials']} transparent trials before (TR1) and after "
        f"(TR2), {proto['n_training']} training trials; J = EG − β·TE with β = "
        f"{proto['beta_j_per_m']:g} J/m; seed {proto['seed']}.",
        "",
        "| group | TE pre (mm) | TE post (mm) | TE change | paper | EG pre (J) | EG post (J) "
        "| EG change | paper | p (TE) | p (EG) | regret (J) | abs(λ_rec − λ*) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, g in doc["groups"].items():
        paper = doc["paper"].get(name)
        pt = f"{paper['te_change_pct']:+.1f} %" if paper else "–"
        pe = f"{paper['eg_change_pct']:+.1f} %" if paper else "–"
        lines.append(
            f"| {_NAMES.get(name, name)} | {g['te_pre_mm']:.2f} ± {g['te_pre_sd_mm']:.2f} "
            f"| {g['te_post_mm']:.2f} ± {g['te_post_sd_mm']:.2f} | {g['te_change_pct']:+.1f} % "
            f"| {pt} | {g['eg_pre_j']:.2f} ± {g['eg_pre_sd_j']:.2f} "
            f"| {g['eg_post_j']:.2f} ± {g['eg_post_sd_j']:.2f} | {g['eg_change_pct']:+.1f} % "
            f"| {pe} | {_fmt_p(g['wilcoxon_p_te'])} | {_fmt_p(g['wilcoxon_p_eg'])} "
            f"| {_fmt_p(g['regret_mean'])} | {_fmt_p(g['lambda_error_mean'])} |"
        )
    se = [g["true_curve_se_mean"] for g in doc["groups"].values()
          if g["true_curve_se_mean"] is not None]
    se_text = (f"standard error ≈ {np.mean(se):.3f} J per point; regrets of that size are "
               "within the measurement" if se else "one trial per point: no standard error")
    lines += [
        "",
        f"Regret is measured on each subject's expected-J curve ({proto['grid_points']} λ values "
        f"× {proto['grid_repeats']} noisy trials, {se_text}).",
    ]
    lines += [
        "",
        "During training (trials 7–21, the paper's Fig. 8): slopes of the group-mean TE and EG "
        "per trial, mean J and engagement:",
        "",
        "| group | TE slope (mm/trial) | EG slope (J/trial) | mean J | mean engagement "
        "| skill gain |",
        "|---|---|---|---|---|---|",
    ]
    for name, g in doc["groups"].items():
        lines.append(
            f"| {_NAMES.get(name, name)} | {g['te_slope_mm_per_trial_7_21']:+.4f} "
            f"| {g['eg_slope_j_per_trial_7_21']:+.4f} | {g['j_mean']:.3f} "
            f"| {g['engagement_mean']:.3f} | {g['skill_gain_mean']:.3f} |"
        )
    lines += ["", "Figures: fig7_pre_post.png, fig8_training.png, regret.png, gp_posterior.png "
              "(all from this run).", ""]
    return lines


def _save(fig: Any, path: Path) -> None:
    from gaitdata.util import atomic_write

    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=100), suffix=".png")


def plots(groups: Mapping[str, GroupResult], out_dir: Path, *, n_initial: int,
          example: int = 0, paper_only: bool = False) -> dict[str, Path]:
    """Write the figures (module docstring) into ``out_dir``; name -> path. ``paper_only``:
    Fig. 7 and 8 only (``gait demo force-field --quick``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    names = list(groups)
    files: dict[str, Path] = {}
    # Fig. 7: pre/post TE and EG per group
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6))
    w = 0.38
    for ax, (label, attr, scale) in zip(axes, (("TE (mm)", "te_m", 1e3), ("EG (J)", "eg_j", 1.0)),
                                        strict=True):
        for k, name in enumerate(names):
            g = groups[name]
            pre = np.asarray(getattr(g, f"pre_{attr}")) * scale
            post = np.asarray(getattr(g, f"post_{attr}")) * scale
            ax.bar(k - w / 2, pre.mean(), w, yerr=pre.std(), color="0.7",
                   label="pre" if k == 0 else None)
            ax.bar(k + w / 2, post.mean(), w, yerr=post.std(), color="tab:blue",
                   label="post" if k == 0 else None)
        ax.set_xticks(range(len(names)), [_NAMES.get(n, n) for n in names])
        ax.set_ylabel(label)
        ax.grid(True, axis="y", alpha=0.3)
    axes[0].legend()
    axes[0].set_title("(a) trajectory error before / after training")
    axes[1].set_title("(b) engagement (EG) before / after training")
    fig.tight_layout()
    files["fig7_pre_post"] = out_dir / "fig7_pre_post.png"
    _save(fig, files["fig7_pre_post"])
    plt.close(fig)
    # Fig. 8: per-trial means
    fig, axes = plt.subplots(2, 2, figsize=(10, 6), sharex=True)
    for name in names:
        g = groups[name]
        t = np.arange(1, g.lam.shape[1] + 1)
        for ax, y in zip(axes.flat, (g.te_m * 1e3, g.eg_j, g.j, g.lam), strict=True):
            ax.plot(t, y.mean(0), marker="o", ms=3, label=_NAMES.get(name, name))
    for ax, title in zip(axes.flat, ("(a) TE (mm)", "(b) EG (J)", "(c) J = EG − β·TE",
                                     "(d) λ"), strict=True):
        ax.set_title(title)
        ax.axvline(n_initial + 0.5, color="0.5", ls=":", lw=1)
        ax.grid(True, alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("training trial")
    axes[0][0].legend()
    fig.tight_layout()
    files["fig8_training"] = out_dir / "fig8_training.png"
    _save(fig, files["fig8_training"])
    plt.close(fig)
    if paper_only:
        return files
    # recommended λ against the true optimum; regret
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.8))
    for name in names:
        g = groups[name]
        axes[0].scatter(g.true_opt, g.recommended, s=16, label=_NAMES.get(name, name))
    axes[0].plot([0.1, 1.0], [0.1, 1.0], color="0.5", lw=1)
    axes[0].set_xlabel("true optimum λ*")
    axes[0].set_ylabel("recommended λ")
    axes[0].legend()
    axes[0].set_title("(a) recommendation vs each subject's optimum")
    axes[1].boxplot([groups[n].regret for n in names])
    axes[1].set_xticks(range(1, len(names) + 1), [_NAMES.get(n, n) for n in names])
    axes[1].set_ylabel("regret Ĵ(λ*) − Ĵ(λ_rec) (J)")
    axes[1].set_title("(b) regret")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    files["regret"] = out_dir / "regret.png"
    _save(fig, files["regret"])
    plt.close(fig)
    if "bo" in groups:
        files["gp_posterior"] = _gp_posterior(groups["bo"], out_dir, example, n_initial)
    return files


def _gp_posterior(g: GroupResult, out_dir: Path, example: int, n_initial: int) -> Path:
    """Fig. 9: one BO subject's GP posterior and PI after 6, 13 and 20 trials."""
    from gaitdata.util import atomic_write
    from learners.bo import BayesianOptimizer, posterior_panel
    from learners.optimize import optimizer_from_state
    from learners.plots import posterior_plot

    i = min(example, g.subject_ids.size - 1)
    state = g.states[i]
    panels = []
    for n in (n_initial, n_initial + 7, n_initial + 14):
        n = min(n, len(state["trials"]))
        part = dict(state, trials=state["trials"][:n])
        opt = optimizer_from_state(part)
        assert isinstance(opt, BayesianOptimizer)
        panels.append(posterior_panel(opt, title=f"subject {int(g.subject_ids[i])}, {n} trials",
                                      true_opt=float(g.true_opt[i])))
    path = out_dir / "gp_posterior.png"
    atomic_write(path, lambda tmp: posterior_plot(panels, tmp, x_label="λ",
                                                  y_label="J (GP posterior)"), suffix=".png")
    return path
