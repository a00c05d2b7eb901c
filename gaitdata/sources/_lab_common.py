"""Helpers shared by the lab-format readers (MATLAB, tables, C3D).

Time conversion to int64 nanoseconds, ``name[j]`` index parsing, rate estimation, rising-edge
event extraction from logged flags, the "report every problem at once" collector, and the
reader contract's ``read`` for formats nothing can be salvaged from (:class:`NoSalvageReader`).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import MappingError, SourceError
from gaitdata.recording import EventSpec, FieldRef, Recording, TimeSpec

__all__ = [
    "TIME_UNITS_NS",
    "NoSalvageReader",
    "Problems",
    "closest",
    "estimate_rate_hz",
    "guess_time_unit",
    "is_time_like",
    "parse_index",
    "read_noting_salvage",
    "rising_edges_ns",
    "samples_to_ns",
    "time_to_ns",
    "unix_time_unit",
]

#: nanoseconds per unit of a ``[time] unit``
TIME_UNITS_NS: dict[str, int] = {"s": 1_000_000_000, "ms": 1_000_000, "us": 1_000, "ns": 1}

_INDEX_RE = re.compile(r"^(?P<base>.*?)\[(?P<idx>\d+)\]$")
_TIME_NAME_RE = re.compile(
    r"^(t|time|times|timestamp|timestamps|t_s|t_ms|t_us|t_ns|time_s|time_ms|time_us|time_ns)$"
    r"|^(t|time)_.+|.+_(t|time)$"
    # common exports: ROS CSV dumps (%time, field.header.stamp, rosbagTimestamp, Header), loggers
    r"|^%?time$|^(field\.)?header(\.stamp)?$|^header_stamp$|^stamp$|^rosbag_?timestamp$"
    r"|^time_?stamps?(_.+)?$|^(elapsed|elapsed_time|seconds|sec|secs|epoch|unix_?time)$"
    r"|.+\.(time|stamp|timestamp)$",
    re.IGNORECASE,
)
_UNIX_S = (946_684_800.0, 4_102_444_800.0)
"""2000-01-01 .. 2100-01-01 in Unix seconds: the range of a plausible Unix time stamp."""


def parse_index(field: str) -> tuple[str, int | None]:
    """Split ``"name[j]"`` into ``("name", j)``; a field without a trailing index gives ``None``."""
    m = _INDEX_RE.match(field)
    if m is None:
        return field, None
    return m.group("base"), int(m.group("idx"))


def is_time_like(name: str) -> bool:
    """Whether a name looks like a time vector (``t``, ``time``, ``time_out``, ``t_s`` ...)."""
    return _TIME_NAME_RE.match(name) is not None


_UNIT_SUFFIX_RE = re.compile(r"(?:^|_)(s|ms|us|ns)$", re.IGNORECASE)


def guess_time_unit(name: str) -> str:
    """The unit a time name states (``time_ms`` -> ``"ms"``, ``t_us`` -> ``"us"``), else ``"s"``."""
    m = _UNIT_SUFFIX_RE.search(name)
    return m.group(1).lower() if m else "s"


def unix_time_unit(values: NDArray[Any]) -> str | None:
    """The unit (s | ms | us | ns) in which the median of ``values`` is a Unix time of this
    century, or ``None`` when it is none of them (times from a start, sample counts)."""
    v = np.asarray(values, dtype=np.float64).reshape(-1)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return None
    mid = float(np.median(np.abs(v)))
    for unit, per_s in (("s", 1.0), ("ms", 1e3), ("us", 1e6), ("ns", 1e9)):
        if _UNIX_S[0] <= mid / per_s <= _UNIX_S[1]:
            return unit
    return None


def time_to_ns(values: NDArray[Any], unit: str, where: str) -> NDArray[np.int64]:
    """Time values in ``unit`` (s | ms | us | ns) -> int64 ns, shape (N,).

    Integers are multiplied exactly; floats are rounded to the nearest nanosecond
    (``np.round(t * ns_per_unit)``). Raises :class:`MappingError` for an unknown unit and
    :class:`SourceError` (naming ``where``) for NaN/inf or values beyond the int64 range.
    """
    if unit not in TIME_UNITS_NS:
        raise MappingError(
            f"{where}: time unit {unit!r} is not one of {', '.join(TIME_UNITS_NS)}; "
            "set [time] unit accordingly"
        )
    factor = TIME_UNITS_NS[unit]
    arr = np.asarray(values).reshape(-1)
    if arr.dtype == np.bool_ or not np.issubdtype(arr.dtype, np.number):
        raise SourceError(f"{where}: time base holds {arr.dtype} values, expected numbers")
    if np.issubdtype(arr.dtype, np.integer):
        wide = arr.astype(np.int64)
        limit = np.iinfo(np.int64).max // factor
        if wide.size and (np.abs(wide).max() > limit):
            raise SourceError(f"{where}: time values overflow int64 nanoseconds")
        return wide * np.int64(factor)
    f = arr.astype(np.float64)
    if not np.all(np.isfinite(f)):
        bad = int(np.flatnonzero(~np.isfinite(f))[0])
        raise SourceError(
            f"{where}: time base has a non-finite value at sample {bad}; "
            "timestamps must be finite numbers"
        )
    ns = np.round(f * factor)
    if ns.size and np.abs(ns).max() >= 9.2e18:
        raise SourceError(f"{where}: time values overflow int64 nanoseconds")
    return ns.astype(np.int64)


def samples_to_ns(index: NDArray[Any], rate_hz: float) -> NDArray[np.int64]:
    """Sample indexes (or counter values) at ``rate_hz`` -> int64 ns: ``round(i * 1e9 / rate)``."""
    i = np.asarray(index).reshape(-1)
    if np.issubdtype(i.dtype, np.integer) and (1_000_000_000 % rate_hz == 0):
        return i.astype(np.int64) * np.int64(int(1_000_000_000 // rate_hz))
    return np.round(i.astype(np.float64) * (1e9 / rate_hz)).astype(np.int64)


def estimate_rate_hz(t_ns: NDArray[np.int64]) -> float | None:
    """Sample rate from the median positive time step (Hz), or ``None`` with < 2 distinct stamps."""
    if t_ns.size < 2:
        return None
    d = np.diff(t_ns)
    d = d[d > 0]
    if d.size == 0:
        return None
    return float(1e9 / np.median(d))


def rising_edges_ns(values: NDArray[Any], t_ns: NDArray[np.int64]) -> NDArray[np.int64]:
    """Times of the rising edges of a logged flag, int64 ns, shape (E,).

    Nonzero is true, NaN is false. An edge is a true sample after a false one; a flag already
    true at the first sample counts as an edge there (the log starts with the event).
    """
    v = np.asarray(values).reshape(-1)
    if v.dtype == np.bool_:
        on = v
    elif np.issubdtype(v.dtype, np.floating):
        on = np.nan_to_num(v, nan=0.0) != 0
    else:
        on = v != 0
    prev = np.concatenate([[False], on[:-1]])
    return np.asarray(t_ns[on & ~prev], dtype=np.int64)


class Problems:
    """Collects one line per problem and raises them all at once."""

    def __init__(self) -> None:
        self.lines: list[str] = []

    def add(self, line: str) -> None:
        self.lines.append(line)

    def __bool__(self) -> bool:
        return bool(self.lines)

    def raise_mapping(self) -> None:
        """Raise :class:`MappingError` with every collected line, if any."""
        if self.lines:
            raise MappingError(self.lines)


def closest(name: str, options: list[str], n: int = 8) -> str:
    """A short "did you mean" list: close matches first, else the first ``n`` options."""
    import difflib

    near = difflib.get_close_matches(name, options, n=n, cutoff=0.5)
    shown = near or options[:n]
    more = "" if near or len(options) <= n else f", ... ({len(options)} in all)"
    return ", ".join(shown) + more


def read_noting_salvage(
    path: Path, what: str, salvage: bool, read: Callable[[], Recording]
) -> Recording:
    """``read()``; with ``salvage`` (which a ``what`` file cannot use: it has no chunks or rows
    to recover) the recording's warnings, or the :class:`SourceError` of a damaged file, say so
    instead of ignoring the option."""
    if not salvage:
        return read()
    note = (f"{path}: --salvage does not apply to {what} files (nothing in them can be "
            "recovered chunk by chunk); read as usual")
    try:
        rec = read()
    except SourceError as err:
        raise SourceError([*err.problems, note]) from err
    rec.warnings.append(note)
    return rec


class NoSalvageReader:
    """The reader contract's ``read`` for a format that nothing can be salvaged from.

    A subclass sets ``format_label`` (what the ``--salvage`` note calls its files) and ``path``,
    and implements ``_read(fields, *, time, events)``; ``read`` passes ``salvage`` to
    :func:`read_noting_salvage`.
    """

    format_label: ClassVar[str]
    path: Path

    def read(
        self,
        fields: list[FieldRef] | None = None,
        *,
        time: TimeSpec | None = None,
        events: list[EventSpec] | tuple[EventSpec, ...] = (),
        salvage: bool = False,
    ) -> Recording:
        """The reader contract's ``read``; ``salvage`` cannot help these files and says so."""
        return read_noting_salvage(
            self.path, self.format_label, salvage,
            lambda: self._read(fields, time=time, events=events),
        )

    def _read(
        self,
        fields: list[FieldRef] | None = None,
        *,
        time: TimeSpec | None = None,
        events: list[EventSpec] | tuple[EventSpec, ...] = (),
    ) -> Recording:
        raise NotImplementedError
