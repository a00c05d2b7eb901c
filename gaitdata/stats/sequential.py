"""Wald's sequential probability ratio test (SPRT) of a Bernoulli pass rate, decided in batches.

The claim a safety review signs is "the pass rate exceeds the target P". The test is between
``H0: p = p0 = P`` and ``H1: p = p1 = P + δ`` (δ > 0 the indifference margin; Wald 1945, Sec. 5).
After ``n`` episodes with ``k`` passes the log-likelihood ratio is::

    Λ(n, k) = k·log(p1/p0) + (n − k)·log((1 − p1)/(1 − p0))

and the test decides ``pass`` (accept H1) once ``Λ ≥ log((1 − β)/α)``, ``fail`` (accept H0) once
``Λ ≤ log(β/(1 − α))``, otherwise runs another batch; at ``max_n`` episodes without a decision it
is ``undecided``. Wald's bounds give, up to the overshoot of the boundary (which makes the test
more conservative, more so when it looks only after every batch): P(pass | p ≤ P) ≤ α and
P(fail | p ≥ P + δ) ≤ β. Between P and P + δ either decision may come; at p < P the test fails
faster, at p > P + δ it passes faster. Truncation at ``max_n`` only turns decisions into
``undecided``, it adds no wrong ones.

The interval reported beside the decision is the Clopper–Pearson interval of ``k/n`` at the stopping
point; it is the fixed-sample interval (not corrected for the data-dependent stop), reported as a
description of the data, not as the test.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gaitdata.errors import ConfigError
from gaitdata.stats.intervals import Interval, rate_interval

__all__ = ["SPRT", "SequentialDecision"]


@dataclass
class SequentialDecision:
    """The outcome of :meth:`SPRT.run`: ``decision`` ``pass``/``fail``/``undecided``, the episodes
    used ``n`` and passed ``k``, the final log-likelihood ratio, the interval of ``k/n`` and the
    history ``[(n, k, llr), …]`` after every batch."""

    decision: str
    n: int
    k: int
    llr: float
    interval: Interval
    design: dict[str, Any]
    history: list[tuple[int, int, float]] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {
            "decision": self.decision,
            "episodes": self.n,
            "passed": self.k,
            "llr": self.llr,
            "interval": self.interval.to_dict(),
            "design": self.design,
            "history": [{"episodes": n, "passed": k, "llr": v} for n, k, v in self.history],
        }


@dataclass(frozen=True)
class SPRT:
    """Wald's SPRT of ``p0 = target`` against ``p1 = target + margin`` (see the module doc).

    ``alpha``: the error of a ``pass`` when the rate is at most ``target``; ``beta``: the error of a
    ``fail`` when it is at least ``target + margin``; ``max_n``: the episode budget."""

    target: float
    margin: float = 0.1
    alpha: float = 0.05
    beta: float = 0.05
    max_n: int = 200

    def __post_init__(self) -> None:
        problems = []
        if not 0 < self.target < 1:
            problems.append(f"target rate must be in (0, 1), got {self.target!r}")
        elif not (self.margin > 0 and self.target + self.margin < 1):
            problems.append(
                f"margin must be > 0 with target + margin < 1, got target {self.target!r}, "
                f"margin {self.margin!r}"
            )
        for name in ("alpha", "beta"):
            v = getattr(self, name)
            if not 0 < v < 0.5:
                problems.append(f"{name} must be in (0, 0.5), got {v!r}")
        if self.max_n < 1:
            problems.append(f"max episodes must be at least 1, got {self.max_n!r}")
        if problems:
            raise ConfigError([f"SPRT: {p}" for p in problems])

    @property
    def p1(self) -> float:
        return self.target + self.margin

    @property
    def upper(self) -> float:
        """log A = log((1 − β)/α): decide ``pass`` at or above."""
        return math.log((1 - self.beta) / self.alpha)

    @property
    def lower(self) -> float:
        """log B = log(β/(1 − α)): decide ``fail`` at or below."""
        return math.log(self.beta / (1 - self.alpha))

    def llr(self, n: int | np.ndarray, k: int | np.ndarray) -> Any:
        """Λ(n, k) of the module doc (vectorised over arrays)."""
        p0, p1 = self.target, self.p1
        return k * math.log(p1 / p0) + (n - k) * math.log((1 - p1) / (1 - p0))

    def decide(self, n: int, k: int) -> str:
        """``pass`` / ``fail`` / ``continue`` after ``n`` episodes with ``k`` passes
        (``undecided`` when ``n >= max_n`` without a decision)."""
        v = self.llr(n, k)
        if v >= self.upper:
            return "pass"
        if v <= self.lower:
            return "fail"
        return "undecided" if n >= self.max_n else "continue"

    def design(self) -> dict[str, Any]:
        return {
            "test": "Wald SPRT, Bernoulli",
            "h0_rate": self.target,
            "h1_rate": self.p1,
            "alpha": self.alpha,
            "beta": self.beta,
            "max_episodes": self.max_n,
            "log_upper": self.upper,
            "log_lower": self.lower,
        }

    def run(
        self,
        batch: Callable[[int, int], list[bool]],
        batch_size: int = 10,
        *,
        confidence: float = 0.95,
        method: str = "clopper-pearson",
    ) -> SequentialDecision:
        """Call ``batch(start, size)`` (the pass/fail of episodes ``start … start + size − 1``)
        until decided or ``max_n`` episodes; one look per batch."""
        if batch_size < 1:
            raise ConfigError(f"SPRT: batch size must be at least 1, got {batch_size}")
        n = k = 0
        history: list[tuple[int, int, float]] = []
        state = "continue"
        while state == "continue":
            size = min(batch_size, self.max_n - n)
            got = [bool(v) for v in batch(n, size)]
            if len(got) != size:
                raise ConfigError(f"SPRT: batch returned {len(got)} results, expected {size}")
            n += size
            k += sum(got)
            history.append((n, k, float(self.llr(n, k))))
            state = self.decide(n, k)
        return SequentialDecision(
            decision=state,
            n=n,
            k=k,
            llr=float(self.llr(n, k)),
            interval=rate_interval(k, n, confidence, method),
            design=self.design(),
            history=history,
        )

    def simulate(self, rate: float, *, batch_size: int = 10, n_runs: int = 2000,
                 seed: int = 0) -> dict[str, Any]:
        """Operating characteristics at a true ``rate`` by simulation (``n_runs`` seeded runs of
        Bernoulli(rate) episodes): the share of each decision and the episodes used
        (mean, median, 90th percentile)."""
        rng = np.random.default_rng(seed)
        looks = np.arange(batch_size, self.max_n + batch_size, batch_size)
        looks = np.minimum(looks, self.max_n)
        looks = np.unique(looks)
        x = rng.random((n_runs, self.max_n)) < rate
        k = np.cumsum(x, axis=1)[:, looks - 1]
        v = self.llr(looks[None, :], k)
        hit = (v >= self.upper) | (v <= self.lower)
        first = np.where(hit.any(axis=1), np.argmax(hit, axis=1), len(looks) - 1)
        final = v[np.arange(n_runs), first]
        decided = hit[np.arange(n_runs), first]
        used = looks[first]
        passed = decided & (final >= self.upper)
        failed = decided & (final <= self.lower)
        return {
            "rate": rate,
            "runs": n_runs,
            "pass": float(passed.mean()),
            "fail": float(failed.mean()),
            "undecided": float((~decided).mean()),
            "episodes_mean": float(used.mean()),
            "episodes_median": float(np.median(used)),
            "episodes_p90": float(np.quantile(used, 0.9)),
        }
