"""Paired comparisons of two policies run on the same units (simulated people, seeds, initial
settings): pass/fail by McNemar's exact test, metrics by the Wilcoxon signed-rank test, differences
with seeded paired-bootstrap intervals, and a non-inferiority decision.

- McNemar's exact test (McNemar 1947): of the ``b`` units only the baseline passed and the ``c``
  only the candidate passed, under H0 ``b ~ Binomial(b + c, 1/2)``; two-sided
  ``p = min(1, 2·P(X ≤ min(b, c)))``; ``b + c = 0`` gives ``p = 1``.
- Wilcoxon signed-rank (Wilcoxon 1945) on the per-unit differences (scipy,
  ``zero_method="wilcox"``); all differences zero gives ``p = 1``.
- Non-inferiority at margin ``m``: the candidate is *not worse* when the lower end of the interval
  of the pass-rate difference (candidate − baseline) is above ``−m``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from gaitdata.errors import ConfigError
from gaitdata.stats.intervals import Interval, bootstrap_interval

__all__ = [
    "PairedMetric",
    "PairedRate",
    "mcnemar_exact",
    "paired_metric",
    "paired_rate",
    "wilcoxon_signed_rank",
]


def mcnemar_exact(b: int, c: int) -> float:
    """Two-sided exact McNemar p-value from the discordant counts ``b`` and ``c``."""
    from scipy.stats import binom

    if b < 0 or c < 0:
        raise ConfigError(f"McNemar: discordant counts must be >= 0, got {b}, {c}")
    n = b + c
    if n == 0:
        return 1.0
    return float(min(1.0, 2.0 * binom.cdf(min(b, c), n, 0.5)))


def wilcoxon_signed_rank(d: ArrayLike) -> float:
    """Two-sided Wilcoxon signed-rank p-value of the paired differences ``d`` (NaN dropped);
    1.0 when every difference is zero, NaN with no finite difference."""
    from scipy.stats import wilcoxon

    x = np.asarray(d, dtype=np.float64)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return float("nan")
    if np.all(x == 0):
        return 1.0
    return float(wilcoxon(x, zero_method="wilcox").pvalue)


def _pair(base: ArrayLike, cand: ArrayLike, what: str) -> tuple[np.ndarray, np.ndarray]:
    a = np.asarray(base, dtype=np.float64).reshape(-1)
    b = np.asarray(cand, dtype=np.float64).reshape(-1)
    if a.shape != b.shape or a.size == 0:
        raise ConfigError(
            f"paired {what}: baseline and candidate need the same non-zero number of units, got "
            f"{a.size} and {b.size}"
        )
    return a, b


@dataclass(frozen=True)
class PairedRate:
    """Pass rates of baseline and candidate on the same units, their paired difference."""

    baseline: float
    candidate: float
    difference: Interval
    only_baseline: int
    only_candidate: int
    p_value: float
    margin: float
    not_worse: bool

    def to_dict(self) -> dict[str, Any]:
        return {
            "baseline_rate": self.baseline,
            "candidate_rate": self.candidate,
            "difference": self.difference.to_dict(),
            "only_baseline_passed": self.only_baseline,
            "only_candidate_passed": self.only_candidate,
            "test": "McNemar exact, two-sided",
            "p_value": self.p_value,
            "non_inferiority_margin": self.margin,
            "not_worse": self.not_worse,
        }


def paired_rate(base: ArrayLike, cand: ArrayLike, *, margin: float = 0.05,
                confidence: float = 0.95, n_boot: int = 2000, seed: int = 0) -> PairedRate:
    """Paired comparison of per-unit pass/fail (``base``, ``cand`` (n,) bool): difference
    ``mean(cand) − mean(base)`` with a paired percentile-bootstrap interval, McNemar's p and the
    non-inferiority decision at ``margin``."""
    if not margin >= 0:
        raise ConfigError(f"non-inferiority margin must be >= 0, got {margin!r}")
    a, b = _pair(base, cand, "pass rate")
    d = bootstrap_interval(b - a, confidence=confidence, n_boot=n_boot, seed=seed)
    only_a = int(np.sum((a > 0) & (b == 0)))
    only_b = int(np.sum((a == 0) & (b > 0)))
    return PairedRate(
        baseline=float(a.mean()),
        candidate=float(b.mean()),
        difference=d,
        only_baseline=only_a,
        only_candidate=only_b,
        p_value=mcnemar_exact(only_a, only_b),
        margin=float(margin),
        not_worse=bool(d.low > -margin),
    )


@dataclass(frozen=True)
class PairedMetric:
    """A per-unit metric of baseline and candidate, the mean of its paired differences."""

    baseline_mean: float
    candidate_mean: float
    difference: Interval
    p_value: float
    n: int

    def to_dict(self) -> dict[str, Any]:
        return {
            "baseline_mean": self.baseline_mean,
            "candidate_mean": self.candidate_mean,
            "difference": self.difference.to_dict(),
            "test": "Wilcoxon signed-rank, two-sided",
            "p_value": self.p_value,
            "n": self.n,
        }


def paired_metric(base: ArrayLike, cand: ArrayLike, *, confidence: float = 0.95,
                  n_boot: int = 2000, seed: int = 0) -> PairedMetric:
    """Mean of ``cand − base`` per unit with a paired percentile-bootstrap interval and the
    Wilcoxon signed-rank p; units where either value is not finite are left out."""
    a, b = _pair(base, cand, "metric")
    ok = np.isfinite(a) & np.isfinite(b)
    d = b[ok] - a[ok]
    nan = float("nan")
    return PairedMetric(
        baseline_mean=float(a[ok].mean()) if ok.any() else nan,
        candidate_mean=float(b[ok].mean()) if ok.any() else nan,
        difference=bootstrap_interval(d, confidence=confidence, n_boot=n_boot, seed=seed),
        p_value=wilcoxon_signed_rank(d),
        n=int(ok.sum()),
    )
