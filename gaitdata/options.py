"""Options from a mapping (a TOML table, ``--set key=value``, ``--sim-config``): every unknown key
and every bad value is refused at once, one problem line each, naming who refused it.

Shared by the simulators' configurations, the demos' ``--set`` options and the learners' config
files, so that the same mistake reads the same everywhere::

    >>> unknown_keys("gait demo toy", ["speed", "sped"], ["speed", "cycles"])
    ["gait demo toy: unknown option 'sped'; options are cycles, speed"]
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

from gaitdata.errors import ConfigError

__all__ = ["int_problems", "options_from", "refuse", "unknown_keys"]


def unknown_keys(
    who: str,
    given: Iterable[str],
    allowed: Iterable[str],
    *,
    noun: str = "option",
    expected: str = "options are",
    hint: str = "",
    order: bool = True,
) -> list[str]:
    """One line per key of ``given`` that ``allowed`` lacks: ``"{who}: unknown {noun} 'k';
    {expected} a, b{hint}"``. ``order``: the unknown and the allowed names sorted (else as given);
    an empty ``allowed`` reads ``none``."""
    allowed = list(allowed)
    unknown = [k for k in given if k not in allowed]
    if order:
        unknown, allowed = sorted(unknown), sorted(allowed)
    known = ", ".join(allowed) or "none"
    return [f"{who}: unknown {noun} {k!r}; {expected} {known}{hint}" for k in unknown]


def int_problems(who: str, values: Mapping[str, Any], minimums: Mapping[str, int]) -> list[str]:
    """One line per key of ``minimums`` present in ``values`` whose value is not an integer (bools
    are not) at least its minimum."""
    out = []
    for k, lo in minimums.items():
        v = values.get(k)
        if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < lo):
            out.append(f"{who}: {k} must be an integer >= {lo}, got {v!r}")
    return out


def refuse(problems: list[str]) -> None:
    """Raise one :class:`ConfigError` with every line of ``problems``; nothing when empty."""
    if problems:
        raise ConfigError(problems)


def options_from(who: str, given: Mapping[str, Any], defaults: Mapping[str, Any]) -> dict[str, Any]:
    """``defaults`` updated with ``given``; :class:`ConfigError` listing every unknown key."""
    refuse(unknown_keys(who, given, defaults))
    return {**defaults, **given}
