"""Decoded batches gathered per field and assembled into time-sorted :class:`Series`."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.recording import FieldRef, Series

__all__ = ["Accumulator", "Piece"]


def _no_element(path: Path, ref: FieldRef, n: int, ids: list[str]) -> str:
    """A selector (``[child_frame_id=x]``) or ``key`` that matched no element in ``n`` messages,
    listing the element identities the messages hold."""
    shown = ", ".join(repr(i) for i in ids[:20]) + (f", ... ({len(ids)} in all)"
                                                    if len(ids) > 20 else "")
    if ref.key is not None:
        return (f"{path}: {ref}: no message of topic {ref.topic} ({n} messages) names an element "
                f"{ref.key!r}; the names there: {shown}; set key to one of them")
    m = re.search(r"\[\s*([A-Za-z_][A-Za-z0-9_.]*)\s*=\s*([^\]]*?)\s*\]", ref.field)
    what = f"{m.group(1)} = {m.group(2)!r}" if m else "the selected value"
    return (f"{path}: {ref}: no element with {what} in any of the {n} messages of topic "
            f"{ref.topic}; the elements there: {shown}; select one of them")


@dataclass
class Piece:
    """One batch of one field: log times (N,), values (N,), header times (N,) or None."""

    t_log_ns: NDArray[np.int64]
    values: NDArray[Any]
    t_header_ns: NDArray[np.int64] | None


class Accumulator:
    """Gathers decoded batches per field and assembles time-sorted :class:`Series`."""

    def __init__(self) -> None:
        self.counts: dict[str, int] = {}
        self.pieces: dict[FieldRef, list[Piece]] = {}

    def add(self, topic: str, pieces: dict[FieldRef, Piece], n: int) -> None:
        """One batch of ``n`` messages of ``topic`` and its decoded fields."""
        self.counts[topic] = self.counts.get(topic, 0) + n
        for ref, piece in pieces.items():
            self.pieces.setdefault(ref, []).append(piece)

    def finish(
        self,
        path: Path,
        refs: list[FieldRef],
        warnings: list[str],
        elements: dict[FieldRef, set[str]] | None = None,
    ) -> tuple[dict[FieldRef, Series], list[str]]:
        """The series of ``refs`` (sorted by log time, stable) and the problems: a field no
        message has (a selector or key matching no element lists the ``elements`` that exist).
        Messages lacking a field are a warning."""
        series: dict[FieldRef, Series] = {}
        problems: list[str] = []
        for ref in refs:
            n = self.counts.get(ref.topic, 0)
            parts = self.pieces.pop(ref, [])
            if not parts:
                ids = sorted((elements or {}).get(ref, ()))
                if n and ids:
                    problems.append(_no_element(path, ref, n, ids))
                elif n:
                    hint = (
                        "; an index past the end of the array? `gait inspect` shows the array "
                        "lengths"
                        if "[" in ref.field
                        else ""
                    )
                    problems.append(
                        f"{path}: {ref}: no message of topic {ref.topic} has it ({n} messages)"
                        f"{hint}"
                    )
                continue
            t_log = np.concatenate([p.t_log_ns for p in parts])
            values = np.concatenate([p.values for p in parts])
            hdr = [p.t_header_ns for p in parts if p.t_header_ns is not None]
            t_header: NDArray[np.int64] | None = (
                np.concatenate(hdr) if len(hdr) == len(parts) else None
            )
            if len(t_log) < n:
                warnings.append(
                    f"{path}: {ref}: {n - len(t_log)} of {n} messages lack it and were skipped"
                )
            if t_log.size < 2 or bool(np.all(t_log[1:] >= t_log[:-1])):
                series[ref] = Series(t_log_ns=t_log, values=values, t_header_ns=t_header)
                continue
            order = np.argsort(t_log, kind="stable")
            series[ref] = Series(
                t_log_ns=t_log[order],
                values=values[order],
                t_header_ns=t_header[order] if t_header is not None else None,
            )
        return series, problems
