"""The one exception hierarchy of gaitdata, learners and replay.

Every error a user can cause derives from :class:`GaitDataError`. Messages say *what* went wrong,
*where* (file, topic, field, parameter), what was *expected* and what to *do*. The CLI prints one
line per problem (``str(err)`` split on newlines) and exits with :attr:`GaitDataError.exit_code`.
"""

from __future__ import annotations

from collections.abc import Iterable

__all__ = [
    "ConfigError",
    "CoverageError",
    "DatasetFormatError",
    "GaitDataError",
    "MappingError",
    "NotFittedError",
    "PolicyFormatError",
    "SafetyGateViolation",
    "SourceError",
]


class GaitDataError(Exception):
    """Base of every gaitdata error. ``problems`` holds one line per problem (at least one)."""

    exit_code: int = 2

    def __init__(self, message: str | Iterable[str]) -> None:
        problems = [message] if isinstance(message, str) else [str(m) for m in message]
        if not problems:
            problems = ["unknown error"]
        self.problems: list[str] = problems
        super().__init__("\n".join(problems))


class SourceError(GaitDataError):
    """A recording cannot be read: empty, truncated, damaged, unknown format or schema."""


class MappingError(GaitDataError):
    """A mapping file is invalid or does not fit the recording (all problems reported at once)."""


class DatasetFormatError(GaitDataError):
    """A dataset on disk breaks the LeRobot v3.0 rules (all problems reported at once)."""


class ConfigError(GaitDataError, ValueError):
    """A configuration value (learner parameter, CLI option, TOML config) is out of range."""


class CoverageError(GaitDataError):
    """Logged data do not cover the actions of the policy to evaluate off-policy (exit 2)."""


class NotFittedError(GaitDataError, AttributeError):
    """A learner was asked to predict, save or act before ``fit``."""


class PolicyFormatError(GaitDataError):
    """A policy artifact is not ours, is damaged, or has another format version."""


class SafetyGateViolation(GaitDataError):
    """A validation safety gate failed (exit status 1)."""

    exit_code = 1
