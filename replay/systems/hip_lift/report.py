"""The paper's evaluation of the hip-lift runs: Table I, Fig. 4, Fig. 5 and the demo summary.

papers/therapist-taught-gmm-gmr-foot-drop.txt, Sec. III-B:

- toe clearance curves of every swing, time-normalised to ``n`` samples (the paper: 5,000) from
  the foot's toe off to its next toe off, so the swing comes first and the stance second;
- Table I: mean ± SD over swings of each foot's maximum toe clearance per scenario;
- Fig. 4: the clearance curves, mean ± SD per scenario and foot;
- Fig. 5: a two-sample Kolmogorov–Smirnov test at every normalised index between the imitation's
  affected foot and each other scenario/foot; ``h = 1`` where the distributions differ
  (p < ``alpha`` = 0.05). The statistic is exact; the p-value is the asymptotic one with
  Stephens' small-sample correction (the form MATLAB's ``kstest2`` uses), computed for all
  indices at once.

Scenarios: ``"unassisted"`` (foot drop, no help), ``"demonstration"`` (the therapist),
``"imitation"`` (the learned policy), ``"baseline"`` (the paper's baseline: no cord, no robot,
the patient's own gait). Feet: ``"affected"`` (foot drop, left) and ``"sound"``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.gait.normalize import normalize_cycle
from replay.systems.hip_lift.physics import HipLiftRun

__all__ = [
    "FEET",
    "SCENARIOS",
    "clearance_curves",
    "fig4_plot",
    "fig5_plot",
    "ks_per_index",
    "summary",
    "table_i",
    "table_i_markdown",
]

Array = NDArray[np.float64]
SCENARIOS = ("unassisted", "demonstration", "imitation", "baseline")
FEET = ("affected", "sound")
_KEY = {"affected": "toe_affected_y_m", "sound": "toe_sound_y_m"}


def clearance_curves(run: HipLiftRun, foot: str, n: int = 5000) -> Array:
    """(swings, n) toe clearance (m) of ``foot`` from each toe off to the next (cubic spline)."""
    t = run.trace["t_s"]
    y = run.trace[_KEY[foot]]
    to = run.toe_off_s[foot]
    out = []
    for e in range(to.shape[0]):
        for c in range(to.shape[1] - 1):
            seg = normalize_cycle(t[e], y[e], to[e, c], to[e, c + 1], n=n, kind="cubic")
            if np.all(np.isfinite(seg)):
                out.append(seg)
    return np.asarray(out, dtype=np.float64).reshape(-1, n)


def ks_per_index(a: Array, b: Array, alpha: float = 0.05) -> tuple[Array, Array, Array]:
    """Two-sample KS per column: ``a`` (n_a, n), ``b`` (n_b, n) -> (h, p, D), each (n,).

    D is the exact statistic sup |F_a − F_b| (ties handled); p the asymptotic p-value with
    Stephens' correction, ``Q_KS((√n_e + 0.12 + 0.11/√n_e) D)``, n_e = n_a n_b / (n_a + n_b).
    """
    from scipy.special import kolmogorov

    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    na, nb = a.shape[0], b.shape[0]
    z = np.concatenate([a, b], axis=0)
    step = np.concatenate([np.full(na, nb, dtype=np.int64), np.full(nb, -na, dtype=np.int64)])
    order = np.argsort(z, axis=0, kind="stable")
    zs = np.take_along_axis(z, order, axis=0)
    cum = np.cumsum(step[order], axis=0)
    last_of_tie = np.ones_like(zs, dtype=bool)
    last_of_tie[:-1] = zs[1:] != zs[:-1]
    d = np.max(np.where(last_of_tie, np.abs(cum), 0), axis=0) / float(na * nb)  # exact
    en = np.sqrt(na * nb / (na + nb))
    p = np.clip(kolmogorov((en + 0.12 + 0.11 / en) * d), 0.0, 1.0)
    return (p < alpha).astype(np.float64), p, d


def table_i(runs: Mapping[str, HipLiftRun]) -> dict[str, dict[str, dict[str, float]]]:
    """scenario -> foot -> {"mean_mm", "sd_mm", "swings"} of the maximum toe clearance per swing."""
    out: dict[str, dict[str, dict[str, float]]] = {}
    for sc, run in runs.items():
        out[sc] = {}
        for foot in FEET:
            v = run.max_clearance_m[foot].reshape(-1) * 1000.0
            v = v[np.isfinite(v)]
            out[sc][foot] = {
                "mean_mm": float(v.mean()) if v.size else float("nan"),
                "sd_mm": float(v.std(ddof=1)) if v.size > 1 else float("nan"),
                "swings": float(v.size),
            }
    return out


def summary(runs: Mapping[str, HipLiftRun], paper: Mapping[str, HipLiftRun] | None = None,
            paper_settings: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The demo's ``report.json`` summary (shape fixed by the issue)::

        {"swings": N, "scuff_fraction": {scenario: f}, "max_clearance_mm":
         {scenario: {"affected": mm, "sound": mm}}[, "paper_settings": {"settings": {...},
         "swings": N, "scuff_fraction": {...}, "max_clearance_mm": {...}}]}

    ``swings``: affected-foot swings per scenario (the imitation's count); scuff fraction: the
    share of affected-foot swings whose minimum mid-swing toe clearance is ≤ 0; max clearance:
    Table I's means. ``paper`` (optional): the same table under the paper's imitation settings
    (``paper_settings`` describes them), as ``"paper_settings"``.
    """
    tab = table_i(runs)
    scuff = {}
    for sc in SCENARIOS:
        if sc in runs:
            mins = runs[sc].min_clearance_m["affected"].reshape(-1)
            scuff[sc] = float(np.mean(mins <= 0.0))
    ref = runs.get("imitation") or next(iter(runs.values()))
    return {
        "swings": int(ref.min_clearance_m["affected"].size),
        "scuff_fraction": scuff,
        "max_clearance_mm": {
            sc: {foot: round(tab[sc][foot]["mean_mm"], 2) for foot in FEET}
            for sc in SCENARIOS if sc in tab
        },
    } | ({"paper_settings": {"settings": dict(paper_settings or {}), **summary(paper)}}
         if paper else {})


def table_i_markdown(runs: Mapping[str, HipLiftRun], extra: Mapping[str, HipLiftRun] | None = None
                     ) -> list[str]:
    """Table I as Markdown lines (mean ± SD of the max toe clearance, mm), plus scuff counts."""
    allr = {**runs, **(extra or {})}
    tab = table_i(allr)
    lines = [
        "| scenario | affected (foot drop) max clearance, mm | sound foot max clearance, mm | "
        "affected swings scuffing (min mid-swing clearance ≤ 0) |",
        "|---|---|---|---|",
    ]
    for sc, run in allr.items():
        mins = run.min_clearance_m["affected"].reshape(-1)
        a, s = tab[sc]["affected"], tab[sc]["sound"]
        lines.append(
            f"| {sc} | {a['mean_mm']:.1f} ± {a['sd_mm']:.1f} | {s['mean_mm']:.1f} ± "
            f"{s['sd_mm']:.1f} | {int(np.sum(mins <= 0))} / {mins.size} |"
        )
    return lines


def _curves(runs: Mapping[str, HipLiftRun], n: int) -> dict[tuple[str, str], Array]:
    return {(sc, foot): clearance_curves(run, foot, n) for sc, run in runs.items()
            for foot in FEET}


def fig4_plot(runs: Mapping[str, HipLiftRun], path: Path, n: int = 5000) -> None:
    """Fig. 4: clearance curves (mm) mean ± SD over the normalised cycle, toe off first."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curves = _curves(runs, n)
    x = np.linspace(0.0, 100.0, n)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    colours = {"unassisted": "tab:red", "demonstration": "tab:blue", "imitation": "tab:green",
               "baseline": "tab:gray"}
    for ax, foot in zip(axes, FEET, strict=True):
        for sc in runs:
            cv = curves[(sc, foot)] * 1000.0
            if cv.size == 0:
                continue
            m, s = cv.mean(axis=0), cv.std(axis=0)
            ax.plot(x, m, color=colours.get(sc, "k"), label=f"{sc} ({cv.shape[0]} swings)")
            ax.fill_between(x, m - s, m + s, color=colours.get(sc, "k"), alpha=0.2)
        if foot == "sound" and "imitation" in runs:
            cv = curves[("imitation", "affected")] * 1000.0
            ax.plot(x, cv.mean(axis=0), color="tab:green", ls="--", label="imitation, affected")
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_title(f"{foot} foot" + (" (foot drop)" if foot == "affected" else ""))
        ax.set_xlabel("% of the cycle from toe off (swing first)")
        ax.legend(fontsize=8)
    axes[0].set_ylabel("toe clearance (mm)")
    fig.suptitle("Toe clearance, mean ± SD (Fig. 4)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def ks_results(runs: Mapping[str, HipLiftRun], n: int = 5000, alpha: float = 0.05
               ) -> dict[str, dict[str, Any]]:
    """Per comparison "imitation.affected vs SCENARIO.FOOT": h (n,), p (n,), share with h = 1."""
    curves = _curves(runs, n)
    ref = curves.get(("imitation", "affected"))
    out: dict[str, dict[str, Any]] = {}
    if ref is None or ref.shape[0] < 2:
        return out
    for (sc, foot), cv in curves.items():
        if (sc, foot) == ("imitation", "affected") or cv.shape[0] < 2:
            continue
        h, p, _ = ks_per_index(ref, cv, alpha)
        out[f"{sc}.{foot}"] = {"h": h, "p": p, "dissimilar_fraction": float(h.mean())}
    return out


def fig5_plot(ks: Mapping[str, Mapping[str, Any]], path: Path) -> None:
    """Fig. 5: KS h per normalised index, one row per comparison."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(ks)
    fig, axes = plt.subplots(max(1, len(names)), 1, figsize=(9, 1.3 * max(1, len(names)) + 1),
                             sharex=True, squeeze=False)
    for ax, name in zip(axes[:, 0], names, strict=False):
        h = np.asarray(ks[name]["h"])
        x = np.linspace(0.0, 100.0, h.size)
        ax.step(x, h, where="mid", color="tab:purple")
        ax.set_ylim(-0.2, 1.2)
        ax.set_yticks([0, 1])
        ax.set_ylabel("h", rotation=0)
        ax.set_title(f"imitation affected vs {name}: h = 1 on "
                     f"{100 * ks[name]['dissimilar_fraction']:.0f} % of the cycle", fontsize=9)
    axes[-1, 0].set_xlabel("% of the cycle from toe off (swing first)")
    fig.suptitle("Kolmogorov–Smirnov per normalised index (Fig. 5)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
