"""Validation a safety review can sign, on top of :mod:`replay.simulated`: rate and bootstrap
intervals in every closed-loop report, the requirement trace, a sequential pass-rate claim, a paired
comparison of two policies and off-policy evaluation from logs (statistics in
:mod:`gaitdata.stats`)."""

from replay.validation.claims import paired_comparison, sequential_claim
from replay.validation.summary import (
    episode_metrics,
    pass_rates,
    report_requirements,
    report_statistics,
)
from replay.validation.trace import Requirement, requirement_trace

__all__ = [
    "Requirement",
    "episode_metrics",
    "paired_comparison",
    "pass_rates",
    "report_requirements",
    "report_statistics",
    "requirement_trace",
    "sequential_claim",
]
