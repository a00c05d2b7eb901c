"""The :class:`RosReader`: opening (with salvage of damaged files) and the two entry points,
:meth:`~RosReader.inspect` (:mod:`._inspect`) and :meth:`~RosReader.read` (:mod:`._read`)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import gaitdata.sources.ros._inspect as _inspect
import gaitdata.sources.ros._read as _read
from gaitdata.errors import SourceError
from gaitdata.recording import EventSpec, FieldRef, Inspection, Recording, TimeSpec
from gaitdata.sources.ros._backends import Backend, open_backend
from gaitdata.sources.ros._context import Context
from gaitdata.sources.ros._ros1_salvage import truncation
from gaitdata.sources.ros._types import load_msg_dir

__all__ = ["RosReader"]


class RosReader:
    """A ROS / MCAP recording opened for :meth:`inspect` and :meth:`read` (see the package doc)."""

    format: str

    def __init__(self, path: Path, *, msg_dir: Path | None = None) -> None:
        self.path = Path(path)
        self.msg_dir = Path(msg_dir) if msg_dir is not None else None
        self._ctx = Context(self.path)
        if self.msg_dir is not None:
            try:
                self._ctx.extra = load_msg_dir(self.msg_dir)
            except ValueError as err:
                raise SourceError(f"--msg-dir {self.msg_dir}: {err}") from err
        self._backend: Backend | None = None
        self._open_error: SourceError | None = None
        try:
            self._backend = open_backend(self.path)
        except SourceError as err:
            suffix = self.path.suffix.lower()
            cut_bag = suffix == ".bag" and truncation(self.path) is not None
            if suffix not in (".mcap", ".db3") and not cut_bag and not self.path.is_dir():
                raise
            self._open_error = err  # maybe salvageable: raised by inspect() / read(salvage=False)
        self.format = (
            self._backend.format
            if self._backend
            else {".mcap": "mcap", ".bag": "ros1"}.get(self.path.suffix.lower(), "ros2")
        )

    def _get_backend(self, salvage: bool) -> Backend:
        if self._backend is not None:
            return self._backend
        if not salvage:
            assert self._open_error is not None
            raise self._open_error
        self._backend = open_backend(self.path, salvage=True)
        self.format = self._backend.format
        return self._backend

    def close(self) -> None:
        """Release the file."""
        if self._backend is not None:
            self._backend.close()
            self._backend = None

    def inspect(self) -> Inspection:
        """Topics, types, counts, rates, time spans, numeric fields, name keys, clock skew."""
        return _inspect.inspect(self._ctx, self._get_backend(False))

    def read(
        self,
        fields: Sequence[FieldRef] | None = None,
        *,
        time: TimeSpec | None = None,
        events: Sequence[EventSpec] = (),
        salvage: bool = False,
    ) -> Recording:
        """Decode ``fields`` (every numeric field when None) into :class:`Series` (package doc)."""
        backend = self._get_backend(salvage)
        return _read.read(self._ctx, backend, fields, time=time, events=events)
