"""Recordings + a mapping -> one LeRobot v3.0 dataset (``gait ingest``).

The pipeline, in three passes::

    validate   mapping file; the output folder is free (or, with append, holds a dataset with the
               same fps and features); every source exists, is listed once, opens, and — when its
               reader offers ``validate(fields, *, time, events)`` — fits the mapping: all problems
               of all files in one error. (A reader without ``validate`` checks the mapping at the
               start of ``read``, before it decodes any data.)
    read+align one source at a time -> FileResult (episodes as numpy arrays): a pure function of
               (path, mapping), run in a process pool when workers > 1
    write      episode by episode into one DatasetWriter; leaving the writer without an error
               renames the finished dataset into place, any error leaves no dataset behind

Memory holds at most ``workers`` decoded files at a time, whatever the number of sources.

The modules: :mod:`.run` (the entry points), :mod:`.files` (one source: validate, read + align,
write its episodes), :mod:`.local` (the per-file loop in this process or a process pool),
:mod:`.cluster` (the same on a dask cluster), :mod:`.hashing` (the sources' sha256),
:mod:`.summary` (results and the closing summary).
"""

from __future__ import annotations

from gaitdata.pipeline.files import load_mapping, process_file, read_recording, write_file_episodes
from gaitdata.pipeline.run import ingest, ingest_with_summary
from gaitdata.pipeline.summary import FileResult, IngestSummary, SourceInfo

__all__ = [
    "FileResult",
    "IngestSummary",
    "SourceInfo",
    "ingest",
    "ingest_with_summary",
    "load_mapping",
    "process_file",
    "read_recording",
    "write_file_episodes",
]
