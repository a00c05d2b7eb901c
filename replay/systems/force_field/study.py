"""The paper's between-group study on simulated people, repeated over cohorts and populations.

papers/bayesian-optimization-aan-upper-limb.txt, sec. 3.3: 20 people, 10 trained with BO (the
experimental group, EXG) and 10 with the greedy rule of eq. 21 (the control group, CG); each
person is in one group only. Here a *cohort* is such a study: 2·n people drawn without
replacement from one simulated population (ids from a seeded generator, fixed by the seed before
any trial runs), the first n to BO, the other n to greedy. Every cohort runs familiarisation
(one transparent trial, not analysed), TR1, the 6 + 15 training trials, TR2 (protocol.py).

Two populations, the same people (ids) in both:

- ``inverted_u`` — the default subject model: engagement an inverted U in λ around each
  person's challenge point λ_c (physics.py);
- ``control`` — ``lambda_dependence = 0``: each person's engagement is the mean of their own
  inverted U, whatever λ is. No λ trains better than another, so BO should have no advantage
  in the outcome (TE, EG after training) even where it finds the J optimum better.

Statistics (per cohort and group): the pre→post change of the group means in % (the paper's
number) with a 95 % bootstrap interval over the group's people; the within-group Wilcoxon
signed-rank test of TR1 against TR2 (the paper's); between groups the Mann-Whitney rank-sum test
of the TR1 values and of the TR2 values (the paper does not name its between-group test; the
rank-sum test is the unpaired counterpart of its Wilcoxon test), and the paired t-test of the
group-mean TE and EG over training trials 7–21 (the paper's, Fig. 8).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from replay.systems.force_field.physics import ForceFieldConfig, Subjects
from replay.systems.force_field.protocol import GroupResult, ProtocolConfig, run_groups

__all__ = [
    "GROUPS",
    "POPULATIONS",
    "StudyResult",
    "between_groups",
    "change_ci",
    "draw_cohorts",
    "group_stats",
    "run_study",
    "wilson",
]

GROUPS = ("bo", "greedy")
POPULATIONS: dict[str, float] = {"inverted_u": 1.0, "control": 0.0}
"""Population name -> ``lambda_dependence`` of its subject model."""

Array = NDArray[np.float64]
_ID_SPACE = 10**6


def draw_cohorts(seed: int, n_cohorts: int, n_per_group: int) -> list[dict[str, NDArray[np.int64]]]:
    """Per cohort {"bo": ids (n,), "greedy": ids (n,)}: 2n distinct people drawn from the
    population's id space by a generator seeded with (``seed``, cohort); no id is in two groups
    (nor, checked, in two cohorts)."""
    if n_cohorts < 1 or n_per_group < 1:
        raise ConfigError(f"force-field study: cohorts and subjects per group must be >= 1, got "
                          f"{n_cohorts} and {n_per_group}")
    out: list[dict[str, NDArray[np.int64]]] = []
    seen: set[int] = set()
    for c in range(n_cohorts):
        rng = np.random.default_rng([seed, 0xC0407, c])
        ids = rng.choice(_ID_SPACE, size=2 * n_per_group, replace=False).astype(np.int64)
        if seen & set(ids.tolist()):  # astronomically rare; redraw deterministically
            free = np.setdiff1d(np.arange(_ID_SPACE), np.fromiter(seen, np.int64))
            ids = rng.choice(free, size=2 * n_per_group, replace=False).astype(np.int64)
        seen |= set(ids.tolist())
        out.append({"bo": ids[:n_per_group], "greedy": ids[n_per_group:]})
    return out


@dataclass
class StudyResult:
    """population -> cohort index -> group -> :class:`GroupResult`; the people's λ_c."""

    seed: int
    n_per_group: int
    cohorts: list[dict[str, NDArray[np.int64]]]
    results: dict[str, list[dict[str, GroupResult]]]
    challenge: dict[int, float]


def run_study(
    seed: int,
    *,
    n_cohorts: int = 5,
    n_per_group: int = 10,
    config: ForceFieldConfig | None = None,
    proto: ProtocolConfig | None = None,
    populations: Mapping[str, float] | None = None,
    progress: Callable[[str], None] | None = None,
) -> StudyResult:
    """Every cohort of every population (one batch per population, all cohorts in lock step).
    Familiarisation is one transparent trial before TR1 (learning on, not analysed)."""
    cfg = config or ForceFieldConfig()
    proto = proto or ProtocolConfig()
    pops = dict(POPULATIONS if populations is None else populations)
    cohorts = draw_cohorts(seed, n_cohorts, n_per_group)
    results: dict[str, list[dict[str, GroupResult]]] = {}
    challenge: dict[int, float] = {}
    say = progress or (lambda _m: None)
    for pop, alpha in pops.items():
        pcfg = replace(cfg, lambda_dependence=float(alpha))
        groups = []
        for c, ids in enumerate(cohorts):
            for g in GROUPS:
                subj = Subjects.sample(len(ids[g]), seed, pcfg, ids=ids[g])
                challenge.update(zip(subj.ids.tolist(), subj.challenge.tolist(), strict=True))
                groups.append((f"{c}/{g}", g, subj))
        say(f"population {pop}: {n_cohorts} cohorts × 2 groups × {n_per_group} people")
        def tick(k: int, p: str = pop) -> None:
            say(f"{p}: training trial {k + 1}")

        res = run_groups(groups, seed=seed, config=pcfg, proto=proto, familiarisation=1,
                         progress=tick)
        results[pop] = [{g: res[f"{c}/{g}"] for g in GROUPS} for c in range(n_cohorts)]
    return StudyResult(seed=seed, n_per_group=n_per_group, cohorts=cohorts, results=results,
                       challenge=challenge)


# ------------------------------------------------------------------ statistics
def _pct(pre: Array, post: Array) -> float:
    return float(100.0 * (post.mean() - pre.mean()) / pre.mean())


def change_ci(pre: Array, post: Array, *, seed: int, n_boot: int = 2000) -> tuple[float, float]:
    """95 % percentile-bootstrap interval of (mean post − mean pre) / mean pre in %, resampling
    the group's people (pairs kept)."""
    rng = np.random.default_rng([seed, 0xB007])
    idx = rng.integers(0, pre.size, size=(n_boot, pre.size))
    stats = 100.0 * (post[idx].mean(1) - pre[idx].mean(1)) / pre[idx].mean(1)
    lo, hi = np.percentile(stats, [2.5, 97.5])
    return float(lo), float(hi)


def wilson(k: int, n: int) -> tuple[float, float]:
    """95 % Wilson interval of a proportion k / n."""
    if n == 0:
        return 0.0, 1.0
    z = 1.959963984540054
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return max(0.0, mid - half), min(1.0, mid + half)


def _wilcoxon(a: Array, b: Array) -> float | None:
    from scipy.stats import wilcoxon

    if a.size < 2 or np.allclose(a, b):
        return None
    return float(wilcoxon(a, b).pvalue)


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def group_stats(g: GroupResult, challenge: Mapping[int, float], *, seed: int,
                n_initial: int = 6) -> dict[str, Any]:
    """One group's numbers (TE in mm, EG in J), see the module docstring; with the cause
    measures: mean engagement and |λ − λ_c| over the training trials, skill gain, regret."""
    lam_c = np.array([challenge[int(i)] for i in g.subject_ids])
    te_ci = change_ci(g.pre_te_m, g.post_te_m, seed=seed)
    eg_ci = change_ci(g.pre_eg_j, g.post_eg_j, seed=seed + 1)
    mm = 1e3
    return {
        "n_subjects": int(g.subject_ids.size),
        "subject_ids": g.subject_ids.tolist(),
        "te_pre_mm": float(g.pre_te_m.mean() * mm), "te_pre_sd_mm": float(g.pre_te_m.std() * mm),
        "te_post_mm": float(g.post_te_m.mean() * mm),
        "te_post_sd_mm": float(g.post_te_m.std() * mm),
        "eg_pre_j": float(g.pre_eg_j.mean()), "eg_pre_sd_j": float(g.pre_eg_j.std()),
        "eg_post_j": float(g.post_eg_j.mean()), "eg_post_sd_j": float(g.post_eg_j.std()),
        "te_change_pct": _pct(g.pre_te_m, g.post_te_m), "te_change_ci95": list(te_ci),
        "eg_change_pct": _pct(g.pre_eg_j, g.post_eg_j), "eg_change_ci95": list(eg_ci),
        "wilcoxon_p_te": _wilcoxon(g.pre_te_m, g.post_te_m),
        "wilcoxon_p_eg": _wilcoxon(g.pre_eg_j, g.post_eg_j),
        "engagement_mean": float(g.engagement.mean()),
        "lambda_mean": float(g.lam.mean()),
        "lambda_to_challenge_mean": float(np.abs(g.lam - lam_c[:, None]).mean()),
        "lambda_to_challenge_optimised_mean": float(
            np.abs(g.lam[:, n_initial:] - lam_c[:, None]).mean()),
        "skill_gain_mean": float((g.skill_post - g.skill_pre).mean()),
        "regret_mean": _finite(float(np.mean(g.regret))),
        "j_optimum_to_challenge_mean": _finite(float(np.mean(np.abs(g.true_opt - lam_c)))),
        "j_mean": float(g.j.mean()),
    }


def between_groups(bo: GroupResult, greedy: GroupResult, *, n_initial: int = 6) -> dict[str, Any]:
    """Between-group tests: rank-sum p of TR1 and of TR2 TE / EG; paired t-test of the
    group-mean TE / EG over the training trials after ``n_initial`` (7–21)."""
    from scipy.stats import mannwhitneyu, ttest_rel

    def mw(a: Array, b: Array) -> float:
        return float(mannwhitneyu(a, b, alternative="two-sided").pvalue)

    late = slice(n_initial, None)
    te_b, te_g = bo.te_m[:, late].mean(0), greedy.te_m[:, late].mean(0)
    eg_b, eg_g = bo.eg_j[:, late].mean(0), greedy.eg_j[:, late].mean(0)
    return {
        "test": "Mann-Whitney rank-sum (two-sided) on the subjects' TR1 / TR2 means",
        "p_te_pre": mw(bo.pre_te_m, greedy.pre_te_m),
        "p_eg_pre": mw(bo.pre_eg_j, greedy.pre_eg_j),
        "p_te_post": mw(bo.post_te_m, greedy.post_te_m),
        "p_eg_post": mw(bo.post_eg_j, greedy.post_eg_j),
        "te_post_diff_mm": float((bo.post_te_m.mean() - greedy.post_te_m.mean()) * 1e3),
        "eg_post_diff_j": float(bo.post_eg_j.mean() - greedy.post_eg_j.mean()),
        "paired_training": {
            "test": "paired t-test over trials 7-21 of the group-mean TE / EG",
            "n_trials": int(te_b.size),
            "p_te": (float(ttest_rel(te_b, te_g).pvalue) if te_b.size >= 2 else None),
            "p_eg": (float(ttest_rel(eg_b, eg_g).pvalue) if eg_b.size >= 2 else None),
            "te_diff_mean_mm": float((te_b - te_g).mean() * 1e3),
            "eg_diff_mean_j": float((eg_b - eg_g).mean()),
        },
    }
