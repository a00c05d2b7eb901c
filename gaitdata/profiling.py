"""Where the time of a run goes: wall-clock seconds per named phase (``gait ingest --profile``).

Code marks its phases with :func:`phase` (a context manager) or :func:`timed` (an iterator whose
``next`` calls are one phase); both cost one context-variable lookup when no profile is active.
:func:`profiling` activates a :class:`Profile` for the calling context::

    with profiling() as prof:
        ingest(...)
    print("\\n".join(prof.lines()))

Phases nest: a phase named ``"read: decode"`` inside ``"read"`` is counted in both (the report
lists phases in the order they first ended). Work done in other processes (``workers > 1``)
is not seen.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterable, Iterator
from contextvars import ContextVar
from dataclasses import dataclass, field
from typing import TypeVar

__all__ = ["Profile", "phase", "profiling", "timed"]

T = TypeVar("T")


@dataclass
class Profile:
    """Seconds and entries per phase name, in the order the phases first ended."""

    seconds: dict[str, float] = field(default_factory=dict)
    calls: dict[str, int] = field(default_factory=dict)

    def add(self, name: str, seconds: float) -> None:
        self.seconds[name] = self.seconds.get(name, 0.0) + seconds
        self.calls[name] = self.calls.get(name, 0) + 1

    def to_dict(self) -> dict[str, dict[str, float]]:
        """``{phase: {"seconds": s, "calls": n}}``."""
        return {k: {"seconds": v, "calls": self.calls[k]} for k, v in self.seconds.items()}

    def lines(self, total_s: float | None = None) -> list[str]:
        """One line per phase: seconds, share of ``total_s`` (when given) and entries."""
        out = []
        width = max((len(k) for k in self.seconds), default=5)
        for name, s in self.seconds.items():
            share = f" {100.0 * s / total_s:5.1f} %" if total_s else ""
            out.append(f"  {name:<{width}} {s:8.3f} s{share}  ({self.calls[name]}x)")
        return out


_ACTIVE: ContextVar[Profile | None] = ContextVar("gaitdata_profile", default=None)


@contextlib.contextmanager
def profiling() -> Iterator[Profile]:
    """Activate a fresh :class:`Profile` for the enclosed block (and yield it)."""
    prof = Profile()
    token = _ACTIVE.set(prof)
    try:
        yield prof
    finally:
        _ACTIVE.reset(token)


@contextlib.contextmanager
def phase(name: str) -> Iterator[None]:
    """Count the enclosed block's wall-clock time as phase ``name`` (no-op when not profiling)."""
    prof = _ACTIVE.get()
    if prof is None:
        yield
        return
    t0 = time.perf_counter()
    try:
        yield
    finally:
        prof.add(name, time.perf_counter() - t0)


def timed(name: str, items: Iterable[T]) -> Iterator[T]:
    """``items``, with the time spent producing each one counted as phase ``name``."""
    prof = _ACTIVE.get()
    if prof is None:
        yield from items
        return
    it = iter(items)
    while True:
        t0 = time.perf_counter()
        try:
            item = next(it)
        except StopIteration:
            prof.add(name, time.perf_counter() - t0)
            return
        prof.add(name, time.perf_counter() - t0)
        yield item
