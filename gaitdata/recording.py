"""The columnar, message-free form every source reader produces.

A reader turns a file into :class:`Series` — one per requested :class:`FieldRef` — with int64
nanosecond timestamps. Nothing downstream of ``gaitdata.sources`` sees message objects, structs or
table rows. Both clocks are kept (``t_log_ns`` always, ``t_header_ns`` where the message carries a
header stamp) until the mapping chooses one.

Reader contract (implemented by each module of ``gaitdata.sources``)::

    class Reader(Protocol):
        format: str                           # "ros1", "ros2", "mcap", "mat", "csv", "c3d", …
        def __init__(self, path: Path, *, msg_dir: Path | None = None) -> None: ...
        def inspect(self) -> Inspection: ...          # what a user needs to write a mapping
        def read(self, fields: Sequence[FieldRef] | None = None, *,
                 time: TimeSpec | None = None,
                 events: Sequence[EventSpec] = (),
                 salvage: bool = False) -> Recording: ...
        def close(self) -> None: ...

``read(None)`` reads every numeric field. Readers raise :class:`gaitdata.errors.SourceError` for
unreadable files and :class:`gaitdata.errors.MappingError` for requests that do not fit the file
(unknown topic, unknown field: listing what exists), all problems at once.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from dataclasses import field as _dc_field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "EventSpec",
    "FieldRef",
    "Inspection",
    "Reader",
    "Recording",
    "Series",
    "StreamInfo",
    "TimeSpec",
]


@dataclass(frozen=True)
class FieldRef:
    """Where one scalar signal lives in a recording.

    ``topic``: ROS topic, MATLAB struct path, ``""`` for a table, ``"points"`` / ``"analogs"``
    for C3D. ``field``: dotted path with ``[i]`` indexes (``wrench.force.z``, ``position[0]``),
    a struct field, a column label, or a C3D label with component (``RKneeAngles[0]``).
    ``key``: for JointState-style messages, select the array element whose entry in the parallel
    string list (``name``, ``joint_names``, ``names``; beside the field or in an enclosing
    message) equals ``key``. ROS fields may also select an array element by a string field,
    ``transforms[child_frame_id=base_link].transform.translation.x``, and expand trajectory
    points into samples by their ``time_from_start``, ``points[*].positions``.
    """

    topic: str
    field: str
    key: str | None = None

    def __str__(self) -> str:
        key = f" (key {self.key!r})" if self.key is not None else ""
        where = f"{self.topic}:" if self.topic else ""
        return f"{where}{self.field}{key}"


@dataclass(frozen=True)
class TimeSpec:
    """File-level time base of a non-ROS file (mapping section ``[time]``).

    ``topic``/``field``/``unit``: the array or column holding the time of every sample.
    ``rate_hz``: a fixed sample rate instead, for files without a time column (time = sample
    index / rate); with ``field`` also set, ``field`` is a sample counter (time = counter / rate).
    ``per_topic``: MATLAB structs sampled on their own clock: struct path -> name of the time
    array inside that struct (same ``unit``), e.g. ``{"Sensors": "t"}`` (``[time.per_topic]``).
    """

    topic: str = ""
    field: str = ""
    unit: str = "s"  # s | ms | us | ns
    rate_hz: float | None = None
    per_topic: dict[str, str] = _dc_field(default_factory=dict, hash=False)


@dataclass(frozen=True)
class EventSpec:
    """A gait event declared in the mapping's ``[events]`` section.

    ``kind="time"``: the source stores event times (C3D ``Right Foot Strike``);
    ``kind="flag"``: a logged per-sample flag whose rising edges (nonzero is true) are the events.

    Time events only: ``time_base`` says what the stored times count from — ``"column"`` (the
    file's own time base, the ``[time]`` column; the default), ``"start"`` (seconds from the
    recording's first sample) or ``"unix"`` (absolute Unix time; the recording's time base must
    be Unix time too) — and ``offset_s`` (seconds) is added after that. ``unit`` is the unit of
    the stored times (s | ms | us | ns; default: the ``[time]`` unit), or ``rate_hz``: the stored
    times are sample numbers at that rate (time = number / rate). ``split_by`` names a label
    field beside the times (one label per event: ``"L"``/``"R"``, ``1``/``2``) and ``labels`` maps
    each label (as text) to the event name it becomes (``(("L", "heel_strike_left"), ...)``).
    """

    name: str
    topic: str
    field: str
    kind: str = "time"
    time_base: str = "column"
    offset_s: float = 0.0
    unit: str | None = None
    split_by: str | None = None
    labels: tuple[tuple[str, str], ...] = ()
    rate_hz: float | None = None

    @property
    def outputs(self) -> list[str]:
        """The event names this entry becomes: its ``labels``' names (in order, once each) when
        it is split by a label field (a label named ``"none"`` is dropped), else ``[name]``."""
        if self.split_by is None:
            return [self.name]
        return list(dict.fromkeys(n for _, n in self.labels if n != "none"))


@dataclass
class Series:
    """One scalar signal: timestamps (int64 ns, shape (N,)) and values (shape (N,)).

    ``t_header_ns`` is present when every sample carries a header stamp; ``t_log_ns`` is the log,
    receive or file time base. Values keep the dtype the file stores (float, int or bool).
    """

    t_log_ns: NDArray[np.int64]
    values: NDArray[Any]
    t_header_ns: NDArray[np.int64] | None = None
    unit: str | None = None

    def times(self, clock: str) -> NDArray[np.int64]:
        """The timestamps of the chosen clock (``"header"`` falls back to log time)."""
        if clock == "header" and self.t_header_ns is not None:
            return self.t_header_ns
        return self.t_log_ns


@dataclass
class Recording:
    """A file read into columns: one :class:`Series` per field, plus events and metadata.

    ``events`` maps an event name to its times in int64 ns on the recording's time base.
    ``event_labels`` holds, for an event read with ``split_by``, the label of each of its times
    (text, same order and length); the ingest pipeline splits such an event into its ``labels``.
    ``metadata`` holds what the file says about the session (subject mass_kg / height_m, device…).
    ``warnings`` lists what was skipped or repaired (one line each), for the ingest summary.
    """

    path: Path
    format: str
    series: dict[FieldRef, Series]
    events: dict[str, NDArray[np.int64]] = field(default_factory=dict)
    event_labels: dict[str, NDArray[np.str_]] = field(default_factory=dict)
    metadata: dict[str, Any] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)


@dataclass
class StreamInfo:
    """One topic / struct / table / C3D group as ``gait inspect`` shows it."""

    name: str
    type: str
    count: int
    fields: list[str]
    rate_hz: float | None = None
    start_ns: int | None = None
    end_ns: int | None = None
    units: dict[str, str] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    ranges: dict[str, tuple[float, float]] = field(default_factory=dict)
    """Per field: (min, max) of its finite values, so a user can judge the units."""


@dataclass
class Inspection:
    """What ``gait inspect FILE`` prints (and ``--json`` serialises)."""

    path: Path
    format: str
    streams: list[StreamInfo]
    events: dict[str, int] = field(default_factory=dict)
    metadata: dict[str, Any] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


class Reader(Protocol):
    """The reader contract; see the module docstring."""

    format: str

    def inspect(self) -> Inspection: ...

    def read(
        self,
        fields: list[FieldRef] | None = None,
        *,
        time: TimeSpec | None = None,
        events: list[EventSpec] | tuple[EventSpec, ...] = (),
        salvage: bool = False,
    ) -> Recording: ...

    def close(self) -> None: ...
