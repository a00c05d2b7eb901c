"""Report pieces of the ``ankle-aan`` protocol: Markdown lines, JSON extras and the figures.

- ``fig3_training_trial.png`` — the paper's Fig. 3 for the representative subject (walker 0) in a
  training trial: (a) e_φ, e_p, e_rms (5-stride moving average, display units), Ū_c with the
  engaged tier's ceiling and the cap hits, and the critic's Ṽ that the actor drives to Ū_c; (b) d.
- ``fig4_ep_and_metrics.png`` — Fig. 4: (a) e_p stride by stride over B–T1…Tn–P with the trial
  means; (b) B vs P per metric, subject means ± 1 standard error, rank-sum p-values, for the
  learning group and the control group.
- ``lag_d_uc.png`` — the cross-correlation of d(k) with Ū_c(k − L) against the lag L, per
  subject and training trial (the lag definition of :mod:`.protocol`), with the
  histogram of the peak lags.

Angles in degrees and e_φ in % of the cycle here only (display units); SI everywhere else.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from replay.systems.ankle_aan.protocol import ProtocolResult, cross_correlation

__all__ = ["extras", "markdown", "plots"]

Array = NDArray[np.float64]
FIG3 = ("Fig. 3: errors (5-stride mean), Ū_c with the engaged tier's ceiling, the cap hits and "
        "the critic's Ṽ, and d over a training trial of the representative subject")
FIG4 = ("Fig. 4: (a) |e_p| stride by stride over B, T1…Tn, P; (b) B vs P per metric, subject "
        "means ± 1 SE, rank-sum p (learning group blue, control grey)")
LAG = ("Cross-correlation of d(k) with Ū_c(k − L) against the lag L per subject-trial, and "
       "the distribution of the peak lags")
_DEG = 180.0 / math.pi
_DISPLAY = np.array([100.0, _DEG, _DEG])
_METRICS = (("e_phi", "|e_φ|", "%"), ("e_p", "|e_p|", "deg"), ("e_rms", "e_rms", "deg"))


def extras(res: ProtocolResult) -> dict[str, Any]:
    """JSON-able per-subject numbers: B/P means per metric (display units), p-values, lags."""
    out: dict[str, Any] = {"trials": res.trials, "subject_ids": res.subject_ids}
    groups = ["learning"] + (["control"] if len(res.strides["B"]) > res.n_subjects else [])
    for g in groups:
        out[g] = {
            "B_means": (res.means("B", g) * _DISPLAY).tolist(),
            "P_means": (res.means("P", g) * _DISPLAY).tolist(),
            "p_values": res.p_values(g),
        }
    table = res.lag_table()
    out["lags_strides"] = [row["lag"] for row in table]
    out["lag_r_peak"] = [row["r_peak"] for row in table]
    out["lag_distribution"] = _distribution(out["lags_strides"], out["lag_r_peak"])
    changes = res.lag_table(difference=True)
    out["lags_strides_changes"] = [row["lag"] for row in changes]
    out["lag_distribution_changes"] = _distribution(
        out["lags_strides_changes"], [row["r_peak"] for row in changes])
    climbs = res.climb_back_table()
    out["climb_back_strides"] = [row["strides"] for row in climbs]
    out["climb_back_distribution"] = _quartiles(out["climb_back_strides"])
    falls = res.fall_response_table()
    out["fall_response_strides"] = [row["strides"] for row in falls]
    out["fall_response_distribution"] = _quartiles(out["fall_response_strides"])
    out["per_trial_mean_ep_deg"] = {
        t: float(np.mean(res.means(t)[:, 1]) * _DEG) for t in res.trials
    }
    out["units"] = {"e_phi": "%", "e_p": "deg", "e_rms": "deg", "cost": "%²/deg² (eq. 6)"}
    return out


def _distribution(lags: list[int], peaks: list[float]) -> dict[str, Any]:
    """Quartiles of the lags (strides) and of their peak correlations."""
    if not lags:
        return {"n": 0}
    q = np.percentile(np.asarray(lags, dtype=np.float64), [0, 25, 50, 75, 100])
    r = np.percentile(np.asarray(peaks, dtype=np.float64), [0, 25, 50, 75, 100])
    return {"n": len(lags), "min": q[0], "q25": q[1], "median": q[2], "q75": q[3], "max": q[4],
            "r_peak_min": r[0], "r_peak_q25": r[1], "r_peak_median": r[2], "r_peak_q75": r[3],
            "r_peak_max": r[4]}


def _quartiles(values: list[int]) -> dict[str, Any]:
    """Count and quartiles of a list of stride counts."""
    if not values:
        return {"n": 0}
    q = np.percentile(np.asarray(values, dtype=np.float64), [0, 25, 50, 75, 100])
    return {"n": len(values), "min": q[0], "q25": q[1], "median": q[2], "q75": q[3],
            "max": q[4]}


def markdown(res: ProtocolResult) -> list[str]:
    """The report's Markdown section."""
    s = res.summary()
    ex = extras(res)
    control = " (+ the same subjects without motor learning: the control group)"
    lines = [
        f"## ankle-aan: RL assist-as-needed gait training ({', '.join(res.trials)})",
        "",
        f"{s['subjects']} simulated subjects"
        f"{control if 'control' in ex else ''}; "
        f"B and P analysed over their last {res.config.analysis_s:g} s; the policy sets d from "
        "its first training stride (the episodes' initial settings are not used). The "
        "\"updates\" above are the training strides (T1…Tn in a row, cut to the shortest "
        "walker's count).",
        "",
        "| group | metric | B mean | P mean | p (rank-sum) |",
        "|---|---|---|---|---|",
    ]
    for g in ("learning", "control"):
        if g not in ex:
            continue
        b, p = np.asarray(ex[g]["B_means"]), np.asarray(ex[g]["P_means"])
        for j, (key, label, unit) in enumerate(_METRICS):
            cell = label.replace("|", "\\|")
            lines.append(f"| {g} | {cell} ({unit}) | {b[:, j].mean():.2f} | "
                         f"{p[:, j].mean():.2f} | {ex[g]['p_values'][key]:.3g} |")
    ld, lc = ex["lag_distribution"], ex["lag_distribution_changes"]

    def dist(d: dict[str, Any]) -> str:
        if not d["n"]:
            return "n/a (Ū_c or d constant in every trial)"
        return (f"median {d['median']:g} strides (quartiles {d['q25']:g}–{d['q75']:g}, range "
                f"{d['min']:g}–{d['max']:g}) over {d['n']} subject-trials; peak correlation "
                f"median {d['r_peak_median']:.2f} (quartiles {d['r_peak_q25']:.2f}–"
                f"{d['r_peak_q75']:.2f})")

    def climb(d: dict[str, Any]) -> str:
        if not d["n"]:
            return "n/a (Ū_c never fell to ζ_1 and came back)"
        return (f"median {d['median']:g} strides (quartiles {d['q25']:g}–{d['q75']:g}, range "
                f"{d['min']:g}–{d['max']:g}) over {d['n']} climb-backs")

    lines += [
        "",
        "- lag of d behind Ū_c (the lag L maximising corr(d(k), Ū_c(k − L)) per subject and "
        f"training trial): {dist(ld)}; lags {ex['lags_strides']}",
        f"- the same on their stride-to-stride changes: {dist(lc)}",
        f"- tier ceilings held Ū_c on {s['tier_cap_hits']} strides",
        "- climb-back (strides from Ū_c regaining ζ_2 after a fall to ζ_1 until d is half-way "
        f"back to the trial's median d at ζ_2): {climb(ex['climb_back_distribution'])}",
        "- fall response (strides from Ū_c reaching ζ_1 after ζ_2 until d is half-way down to "
        "the trial's median d at Ū_c ≤ ζ_1): "
        + (climb(ex["fall_response_distribution"]).replace("climb-backs", "falls")
           if ex["fall_response_distribution"]["n"] else "n/a (Ū_c never fell to ζ_1)"),
        "- mean |e_p| per trial (deg): " + ", ".join(
            f"{t} {v:.2f}" for t, v in ex["per_trial_mean_ep_deg"].items()),
    ]
    arms = s["arms"]
    if len(arms) > 1:
        lines += [
            "",
            "Arms on the same subjects, noise streams and protocol (B → P; p: rank-sum B vs P, "
            "paired: signed-rank within subjects; vs learned: signed-rank of the subjects' P − B "
            "change against the learned controller's):",
            "",
            "| arm | \\|e_p\\| B → P (deg) | p | paired | e_rms B → P (deg) | p | paired "
            "| \\|e_φ\\| B → P (%) | p | Δ change vs learned e_p (deg) | p vs learned |",
            "|---|---|---|---|---|---|---|---|---|---|---|",
        ]

        def f(v: float | None) -> str:
            return "–" if v is None else f"{v:.3g}"

        for name, a in arms.items():
            lines.append(
                f"| {name} | {a['ep_B_mean']:.2f} → {a['ep_P_mean']:.2f} | {f(a['p_ep'])} "
                f"| {f(a['p_ep_paired'])} | {a['erms_B_mean']:.2f} → {a['erms_P_mean']:.2f} "
                f"| {f(a['p_erms'])} | {f(a['p_erms_paired'])} | {a['ephi_B_mean']:.2f} → "
                f"{a['ephi_P_mean']:.2f} | {f(a['p_ephi'])} "
                f"| {f(a.get('ep_change_minus_learned_deg'))} "
                f"| {f(a.get('p_ep_change_vs_learned'))} |")
        lines.append("")
    return lines


def _moving(a: Array, w: int = 5) -> Array:
    out = np.full(a.shape, np.nan)
    for k in range(a.size):
        out[k] = np.nanmean(a[max(0, k - w + 1): k + 1])
    return out


def plots(res: ProtocolResult, out_dir: str | Path) -> dict[str, Path]:
    """Write the three figures into ``out_dir``; returns name -> path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from gaitdata.util import atomic_write

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths: dict[str, Path] = {}
    trials_t = [t for t in res.trials if t.startswith("T")]
    # -- Fig. 3: a training trial of the representative subject
    t_show = trials_t[min(1, len(trials_t) - 1)]
    r = res.strides[t_show][0]
    k = np.arange(r.shape[0])
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8.0, 5.6), sharex=True)
    for j, (_key, label, unit) in enumerate(_METRICS):
        ax1.plot(k, _moving(np.abs(r[:, j]) * _DISPLAY[j]), label=f"{label} ({unit})")
    ax1b = ax1.twinx()
    ax1b.step(k, r[:, 5], where="post", color="k", label="Ū_c")
    zeta = np.asarray(res.zeta)
    tier = r[:, 6]
    ceiling = np.where(tier >= 1, zeta[np.clip(tier, 1, zeta.size).astype(int) - 1], np.nan)
    ax1b.step(k, ceiling, where="post", color="k", linestyle=":", alpha=0.6,
              label="ceiling ζ_n of the engaged tier")
    capped = r[:, 7] > 0
    ax1b.plot(k[capped], r[capped, 5], "v", color="red", markersize=3, label="cap hit")
    if np.any(np.isfinite(r[:, 12])):
        ax1b.plot(k, r[:, 12], color="tab:purple", linewidth=0.8, alpha=0.7,
                  label="critic Ṽ (the actor drives it to Ū_c)")
    ax1b.set_ylabel("Ū_c (cost units)")
    ax1b.set_ylim(0.0, float(zeta.max()) * 1.25)
    ax1.set_ylabel("error (5-stride mean)")
    ax1.legend(loc="upper left", fontsize=8)
    ax1b.legend(loc="upper right", fontsize=8)
    ax1.set_title(f"(a) errors and Ū_c, subject {res.subject_ids[0]}, trial {t_show}")
    ax2.plot(k, r[:, 4] * _DEG, ".", markersize=3, alpha=0.5, label="d applied")
    ax2.plot(k, r[:, 8] * _DEG, "-", label="d actor")
    ax2.set_ylabel("d (deg)")
    ax2.set_xlabel("stride")
    ax2.set_title("(b) force-field width d")
    ax2.legend(fontsize=8)
    fig.tight_layout()
    fig3 = out / "fig3_training_trial.png"
    paths[FIG3] = fig3
    atomic_write(fig3, lambda tmp: fig.savefig(tmp, dpi=100), suffix=".png")
    plt.close(fig)
    # -- Fig. 4
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12.0, 4.2),
                                   gridspec_kw={"width_ratios": [2, 1]})
    start = 0
    for t in res.trials:
        ep = np.abs(res.strides[t][0][:, 1]) * _DEG
        x = np.arange(start, start + ep.size)
        ax1.plot(x, ep, ".", markersize=3, color="tab:blue")
        if ep.size:
            ax1.hlines(ep.mean(), x[0], x[-1], colors="orange", linewidth=2)
            ax1.text(x[0], ax1.get_ylim()[1] if start else ep.max(), t, fontsize=8, va="top")
        start += ep.size + 10
    ax1.set_xlabel("stride (B, P: analysed window)")
    ax1.set_ylabel("|e_p| (deg)")
    ax1.set_title(f"(a) |e_p| stride by stride, subject {res.subject_ids[0]}")
    groups = ["learning"] + (["control"] if len(res.strides["B"]) > res.n_subjects else [])
    width = 0.2
    top = 0.0
    for gi, g in enumerate(groups):
        b, p = res.means("B", g) * _DISPLAY, res.means("P", g) * _DISPLAY
        pv = res.p_values(g)
        n = b.shape[0]
        for j, (key, _label, _unit) in enumerate(_METRICS):
            x0 = j + (gi - 0.5 * (len(groups) - 1)) * 2.2 * width
            for off, vals, shade in ((-width / 2, b[:, j], 0.9), (width / 2, p[:, j], 0.45)):
                se = vals.std(ddof=1) / math.sqrt(n) if n > 1 else 0.0
                color = ("tab:blue" if g == "learning" else "tab:gray")
                ax2.bar(x0 + off, vals.mean(), width, yerr=se, color=color, alpha=shade)
            top = max(top, b[:, j].mean(), p[:, j].mean())
            ax2.text(x0, max(b[:, j].mean(), p[:, j].mean()) * 1.1,
                     f"{'*' if pv[key] < 0.05 else ''}p={pv[key]:.2g}", ha="center", fontsize=7)
    ax2.set_ylim(0.0, 1.3 * top if top > 0 else 1.0)
    ax2.set_xticks(range(3), [f"{lab} ({u})" for _k, lab, u in _METRICS])
    ax2.set_title("(b) B dark, P light; blue: learning, grey: control", fontsize=9)
    fig.tight_layout()
    fig4 = out / "fig4_ep_and_metrics.png"
    paths[FIG4] = fig4
    atomic_write(fig4, lambda tmp: fig.savefig(tmp, dpi=100), suffix=".png")
    plt.close(fig)
    # -- lag
    fig, (ax, axh) = plt.subplots(1, 2, figsize=(10.0, 3.6), gridspec_kw={"width_ratios": [2, 1]})
    colors = {t: f"C{j}" for j, t in enumerate(trials_t)}
    for t in trials_t:
        for i, rr in enumerate(res.strides[t][: res.n_subjects]):
            ok = np.isfinite(rr[:, 5]) & np.isfinite(rr[:, 8])
            cc = cross_correlation(rr[ok, 5], rr[ok, 8])
            ax.plot(range(cc.size), cc, color=colors[t], alpha=0.5, label=t if i == 0 else None)
    ax.axhline(0.0, color="k", linewidth=0.5)
    ax.set_xlabel("lag L of d behind Ū_c (strides)")
    ax.set_ylabel("corr(d(k), Ū_c(k − L))")
    ax.legend(fontsize=8)
    lags = res.lags()
    if lags:
        axh.hist(lags, bins=np.arange(-0.5, max(lags) + 1.5, 1.0), color="tab:blue")
    axh.set_xlabel("peak lag (strides)")
    axh.set_ylabel("subject-trials")
    fig.tight_layout()
    lag_png = out / "lag_d_uc.png"
    paths[LAG] = lag_png
    atomic_write(lag_png, lambda tmp: fig.savefig(tmp, dpi=100), suffix=".png")
    plt.close(fig)
    return paths

