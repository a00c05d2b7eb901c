"""Intervals of a binomial pass rate and seeded percentile-bootstrap intervals.

- Clopper–Pearson (exact): ``[B(α/2; k, n−k+1), B(1−α/2; k+1, n−k)]`` with ``B`` the beta
  quantile (Clopper & Pearson 1934); coverage at least the nominal level for every true rate.
- Wilson score: ``(p̂ + z²/2n ± z·sqrt(p̂(1−p̂)/n + z²/4n²)) / (1 + z²/n)`` (Wilson 1927);
  coverage close to nominal on average, below it at some rates.
- Percentile bootstrap (Efron 1979): the ``α/2`` and ``1 − α/2`` quantiles of a statistic over
  ``n_boot`` resamples of the units (episodes) with replacement, from
  ``numpy.random.default_rng(seed)``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gaitdata.errors import ConfigError

__all__ = ["Interval", "bootstrap_interval", "clopper_pearson", "rate_interval", "wilson"]

METHODS = ("clopper-pearson", "wilson")


@dataclass(frozen=True)
class Interval:
    """A point estimate with a two-sided interval ``[low, high]`` at ``confidence``."""

    estimate: float
    low: float
    high: float
    confidence: float
    method: str

    def to_dict(self) -> dict[str, Any]:
        return {
            "estimate": self.estimate,
            "low": self.low,
            "high": self.high,
            "confidence": self.confidence,
            "method": self.method,
        }

    def text(self, fmt: str = ".3f") -> str:
        """``0.900 [0.735, 0.979]``."""
        return (
            f"{format(self.estimate, fmt)} [{format(self.low, fmt)}, {format(self.high, fmt)}]"
        )


def _check(k: int, n: int, confidence: float) -> None:
    problems = []
    if not (0 < confidence < 1):
        problems.append(f"confidence must be in (0, 1), got {confidence!r}")
    if n < 0 or not 0 <= k <= max(n, 0):
        problems.append(f"need 0 <= k <= n, got k = {k}, n = {n}")
    if problems:
        raise ConfigError(problems)


def clopper_pearson(k: int, n: int, confidence: float = 0.95) -> Interval:
    """Exact two-sided interval of a rate from ``k`` successes in ``n`` trials (n = 0: [0, 1])."""
    from scipy.stats import beta

    _check(k, n, confidence)
    a = 1.0 - confidence
    if n == 0:
        return Interval(float("nan"), 0.0, 1.0, confidence, "clopper-pearson")
    lo = 0.0 if k == 0 else float(beta.ppf(a / 2, k, n - k + 1))
    hi = 1.0 if k == n else float(beta.ppf(1 - a / 2, k + 1, n - k))
    return Interval(k / n, lo, hi, confidence, "clopper-pearson")


def wilson(k: int, n: int, confidence: float = 0.95) -> Interval:
    """Wilson score interval of a rate from ``k`` successes in ``n`` trials (n = 0: [0, 1])."""
    from scipy.stats import norm

    _check(k, n, confidence)
    if n == 0:
        return Interval(float("nan"), 0.0, 1.0, confidence, "wilson")
    z = float(norm.ppf(0.5 + confidence / 2))
    p = k / n
    den = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    lo = 0.0 if k == 0 else max(0.0, centre - half)
    hi = 1.0 if k == n else min(1.0, centre + half)
    return Interval(p, lo, hi, confidence, "wilson")


def rate_interval(k: int, n: int, confidence: float = 0.95,
                  method: str = "clopper-pearson") -> Interval:
    """:func:`clopper_pearson` or :func:`wilson` by name (``method`` in ``METHODS``)."""
    if method == "clopper-pearson":
        return clopper_pearson(k, n, confidence)
    if method == "wilson":
        return wilson(k, n, confidence)
    raise ConfigError(f"rate interval method {method!r}: expected one of {', '.join(METHODS)}")


def bootstrap_interval(
    values: ArrayLike,
    statistic: Callable[[NDArray[np.float64]], float] | None = None,
    *,
    confidence: float = 0.95,
    n_boot: int = 2000,
    seed: int = 0,
) -> Interval:
    """Percentile-bootstrap interval of ``statistic`` (default: the mean) over the rows of
    ``values`` (n,) or (n, ...): rows resampled with replacement ``n_boot`` times from
    ``default_rng(seed)``. Non-finite rows are dropped first; fewer than one row gives NaNs."""
    if not (0 < confidence < 1) or n_boot < 1:
        raise ConfigError(
            f"bootstrap: confidence in (0, 1) and n_boot >= 1 expected, got {confidence!r}, "
            f"{n_boot!r}"
        )
    x = np.asarray(values, dtype=np.float64)
    keep = np.isfinite(x) if x.ndim == 1 else np.all(np.isfinite(x.reshape(len(x), -1)), axis=1)
    x = x[keep]
    stat = statistic or (lambda v: float(np.mean(v)))
    if len(x) == 0:
        nan = float("nan")
        return Interval(nan, nan, nan, confidence, "percentile-bootstrap")
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(x), size=(n_boot, len(x)))
    if statistic is None and x.ndim == 1:
        boots = x[idx].mean(axis=1)
    else:
        boots = np.array([stat(x[i]) for i in idx])
    a = 1.0 - confidence
    lo, hi = np.quantile(boots, [a / 2, 1 - a / 2])
    return Interval(float(stat(x)), float(lo), float(hi), confidence, "percentile-bootstrap")
