"""Statistics a safety review signs: rate intervals, bootstrap intervals, a sequential test of a
pass rate, paired comparisons and off-policy evaluation. Pure numpy/scipy; no system, no layer
above :mod:`gaitdata`.

- :mod:`gaitdata.stats.intervals`: Clopper–Pearson and Wilson intervals of a binomial rate, seeded
  percentile bootstrap of a statistic over units (episodes);
- :mod:`gaitdata.stats.sequential`: Wald's SPRT for a Bernoulli pass rate, decided in batches;
- :mod:`gaitdata.stats.paired`: McNemar's exact test, the Wilcoxon signed-rank test, paired
  bootstrap differences and a non-inferiority decision;
- :mod:`gaitdata.stats.ope`: fitted-Q evaluation, per-decision importance sampling and the doubly
  robust estimator of a policy's expected discounted cost from logged episodes.
"""

from gaitdata.stats.intervals import (
    Interval,
    bootstrap_interval,
    clopper_pearson,
    rate_interval,
    wilson,
)
from gaitdata.stats.ope import (
    GaussianPolicy,
    OPEResult,
    Transitions,
    evaluate_policy,
    fqe,
)
from gaitdata.stats.paired import (
    PairedMetric,
    PairedRate,
    mcnemar_exact,
    paired_metric,
    paired_rate,
    wilcoxon_signed_rank,
)
from gaitdata.stats.sequential import SPRT, SequentialDecision

__all__ = [
    "SPRT",
    "GaussianPolicy",
    "Interval",
    "OPEResult",
    "PairedMetric",
    "PairedRate",
    "SequentialDecision",
    "Transitions",
    "bootstrap_interval",
    "clopper_pearson",
    "evaluate_policy",
    "fqe",
    "mcnemar_exact",
    "paired_metric",
    "paired_rate",
    "rate_interval",
    "wilcoxon_signed_rank",
    "wilson",
]
