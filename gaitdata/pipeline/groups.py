"""One episode from several files of one trial: the mapping's ``[episode] files``.

A source given to ``gait ingest`` may have companion files (force plates beside an IMU log, an
event table beside a recording)::

    [episode]
    files = { plates = "{stem}_forces.csv", events = "strides.csv" }

Each entry is a file name beside the source (``{stem}``: the source's file name without its
suffix). A dimension or event takes its samples from the entry ``plates`` with
``topic = "@plates:<topic>"`` (``"@plates:"`` for a table, ``"@plates:/imu"`` for a bag topic,
``"@plates:Sensors"`` for a MATLAB struct). Every file is read with its own reader and the same
``[time]`` (an events-only companion needs none: its rows are not samples), and the series of
all of them are aligned together into the source's episodes: the files must share one clock.

:func:`file_groups` splits the mapping's requests per file: :class:`FileGroup` ``name`` is
``None`` for the source itself.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from gaitdata.mapping import FILE_PREFIX, Mapping, split_file_topic
from gaitdata.recording import EventSpec, FieldRef, TimeSpec

__all__ = ["FileGroup", "file_groups"]


@dataclass
class FileGroup:
    """The fields and events read from one file of a trial (topics without ``@name:``)."""

    name: str | None
    path: Path
    source: Path
    fields: list[FieldRef]
    events: list[EventSpec]

    def mapped(self, ref: FieldRef) -> FieldRef:
        """The mapping's reference of a field read from this file (``@name:`` put back)."""
        if self.name is None:
            return ref
        return FieldRef(f"{FILE_PREFIX}{self.name}:{ref.topic}", ref.field, ref.key)

    def time(self, mapping: Mapping) -> TimeSpec | None:
        """The ``[time]`` this file is read with: the mapping's; for a companion that gives only
        events, whose rows are no samples, a row counter (its event times do not depend on it;
        their unit is the event's ``unit``, else the ``[time]`` unit)."""
        if self.name is None or self.fields:
            return mapping.time
        return TimeSpec(topic=self.events[0].topic if self.events else "",
                        unit=mapping.time.unit if mapping.time is not None else "s",
                        rate_hz=1.0)


def file_groups(source: Path, mapping: Mapping) -> list[FileGroup]:
    """The source's own group first, then one per ``[episode] files`` entry the mapping uses."""
    paths = mapping.companion_paths(source)
    groups: dict[str | None, FileGroup] = {None: FileGroup(None, source, source, [], [])}
    for name, path in paths.items():
        groups[name] = FileGroup(name, path, source, [], [])
    for ref in mapping.field_refs():
        which, topic = split_file_topic(ref.topic)
        if which in groups:
            groups[which].fields.append(FieldRef(topic, ref.field, ref.key))
    for ev in mapping.events:
        which, topic = split_file_topic(ev.topic)
        if which in groups:
            groups[which].events.append(dataclasses.replace(ev, topic=topic))
    own = groups.pop(None)
    return [own, *(g for g in groups.values() if g.fields or g.events)]
