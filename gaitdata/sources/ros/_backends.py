"""Raw-message access to ROS 1 bags, ROS 2 bags (sqlite3, mcap) and plain MCAP files.

A backend lists the file's topics (:class:`TopicMeta`) and yields ``(topic, t_log_ns, raw bytes)``
for the topics asked for, without deserialising anything. Readers:

* ROS 1 ``.bag``: ``rosbags.rosbag1.Reader`` (uncompressed, lz4 and bz2 chunks);
* ROS 2 bag folders: their storage files are opened directly with ``rosbags.rosbag2.Reader`` (bare
  ``.db3`` / ``.mcap``), so a ``metadata.yaml`` whose QoS or counts disagree with the storage cannot
  hide the messages; file-compressed folders go through the folder reader;
* plain MCAP that is not a ros2/cdr file (ros1msg, json encodings, other profiles) and salvage of
  truncated MCAP: the ``mcap`` package.

Fast paths (``Backend.batches``, yielding :class:`~._frames.RawFrames`): the sqlite messages
table's leaf pages parsed with numpy (:mod:`._sqlpages`; ranges whose blobs sqlite
concatenates itself, :mod:`._sqlite`, for what that reader does not understand); indexed ROS 1
bags read through their index
section directly, without rosbags' per-message index objects, message records located in the
decompressed chunks with numpy (:mod:`._ros1`; any other bag goes through rosbags' reader,
which also explains what is wrong with a damaged one); MCAP message records located through the
chunks' message indexes (:mod:`._mcap`). Shared records and error helpers: :mod:`._base`.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gaitdata.errors import SourceError
from gaitdata.sources.ros._base import Backend, TopicMeta, fail, rosbags_errors
from gaitdata.sources.ros._frames import RawFrames
from gaitdata.sources.ros._ros1 import read_ros1_index, ros1_batches, ros1_index_batches

if TYPE_CHECKING:
    import tempfile

# the MCAP and sqlite back ends (and tempfile, for a salvage) are imported by the functions that
# open such files: a ROS 1 bag needs neither (issue 31: `gait inspect` starts faster)

__all__ = ["Backend", "TopicMeta", "open_backend"]


def _merge_topics(conns: Iterable[Any], wire: str) -> dict[str, TopicMeta]:
    from rosbags.interfaces import MessageDefinitionFormat

    fmt = {MessageDefinitionFormat.MSG: "msg", MessageDefinitionFormat.IDL: "idl"}
    topics: dict[str, TopicMeta] = {}
    for c in conns:
        meta = topics.setdefault(c.topic, TopicMeta(c.topic, c.msgtype, 0, wire))
        meta.count = -1 if meta.count < 0 or c.msgcount < 0 else meta.count + int(c.msgcount)
        d = (fmt.get(c.msgdef.format, "none"), c.msgdef.data)
        if d not in meta.definitions:
            meta.definitions.append(d)
    return topics


def _rosbags_backend(path: Path, readers: list[Any], fmt: str, wire: str) -> Backend:
    # ``except rosbags_errors()`` is evaluated only when something is raised: the readers'
    # libraries (lz4, zstd, apsw: ~0.06 s) are not imported for a sqlite-only bag
    conns = [c for r in readers for c in r.connections]
    topics = _merge_topics(conns, wire)

    def iterate(names: set[str]) -> Iterator[tuple[str, int, bytes]]:
        for r in readers:
            want = [c for c in r.connections if c.topic in names]
            if not want:
                continue
            try:
                for c, t, raw in r.messages(connections=want):
                    yield c.topic, t, raw
            except rosbags_errors() as err:
                raise fail(path, "cannot read messages (file truncated or damaged?)", err) from err

    def close() -> None:
        for r in readers:
            with contextlib.suppress(Exception):  # a half-open reader must not mask errors
                r.close()

    batches = None
    if fmt == "ros1" and len(readers) == 1 and hasattr(readers[0], "indexes"):

        def batches(names: set[str], size: int) -> Iterator[tuple[str, RawFrames]]:
            try:
                yield from ros1_batches(readers[0], names, size)
            except rosbags_errors() as err:
                raise fail(path, "cannot read messages (file truncated or damaged?)", err) from err

    if _all_sqlite(readers, fmt):

        def batches(names: set[str], size: int) -> Iterator[tuple[str, RawFrames]]:
            for r in readers:
                ids = {c.id: c.topic for c in r.connections if c.topic in names}
                if ids:
                    for cid, frames in r.batches(set(ids), size):
                        yield ids[cid], frames

    return Backend(path, fmt, topics, iterate, close, batches=batches)


def _all_sqlite(readers: list[Any], fmt: str) -> bool:
    """Every reader a :class:`~._sqlite.SqliteStorage` (a ROS 1 bag's never is: no sqlite
    import for it)."""
    if fmt == "ros1" or not readers:
        return False
    from gaitdata.sources.ros._sqlite import SqliteStorage

    return all(isinstance(r, SqliteStorage) for r in readers)


def _open_rosbags(cls: Any, p: Path, shown: Path) -> Any:
    errors = rosbags_errors()
    try:
        r = cls(p)
        r.open()
    except errors as err:
        text = str(err)
        if "seems to be empty" in text or (p.is_file() and p.stat().st_size == 0):
            raise fail(shown, "empty file (0 bytes); expected a ROS bag or MCAP recording") from err
        if "index looks damaged" in text.lower():
            raise fail(
                shown, f"cannot read ROS 1 bag: {text}; the file was edited or damaged"
            ) from err
        raise fail(shown, "cannot open recording (truncated or damaged?)", err) from err
    return r


def _ros1(path: Path, *, salvage: bool = False) -> Backend:
    fast = _ros1_indexed(path)
    if fast is not None:
        return fast
    from rosbags.rosbag1 import Reader

    from gaitdata.sources.ros._ros1_salvage import salvaged_backend, truncation

    try:
        return _rosbags_backend(path, [_open_rosbags(Reader, path, path)], "ros1", "ros1")
    except SourceError:
        why = truncation(path)
        if salvage:  # every complete chunk, whatever cut the file
            return salvaged_backend(path, why)
        if why is None:
            raise
        raise fail(
            path, f"the ROS 1 bag is truncated: {why}; `gait ingest --salvage` keeps every "
            "complete chunk and reports what was lost"
        ) from None


def _ros1_indexed(path: Path) -> Backend | None:
    """An indexed ROS 1 bag read through its index section directly (:func:`read_ros1_index`);
    None when the bag is anything else, for the rosbags reader to open or diagnose."""
    index = read_ros1_index(path)
    if index is None:
        return None
    topics: dict[str, TopicMeta] = {}
    for c in index.connections:
        meta = topics.setdefault(c.topic, TopicMeta(c.topic, c.msgtype, 0, "ros1"))
        meta.count += sum(ch.counts.get(c.id, 0) for ch in index.chunks)
        if ("msg", c.definition) not in meta.definitions:
            meta.definitions.append(("msg", c.definition))

    def batches(names: set[str], size: int) -> Iterator[tuple[str, RawFrames]]:
        try:
            yield from ros1_index_batches(path, index, names, size)
        except rosbags_errors() as err:
            raise fail(path, "cannot read messages (file truncated or damaged?)", err) from err

    def iterate(names: set[str]) -> Iterator[tuple[str, int, bytes]]:
        for topic, frames in batches(names, 4096):
            for k in range(len(frames)):
                yield topic, int(frames.t_log_ns[k]), frames.raw(k)

    return Backend(path, "ros1", topics, iterate, lambda: None, batches=batches)


def _storage_files(folder: Path) -> tuple[list[Path], int, str | None]:
    """Storage files, claimed message count and compression mode from a folder's metadata.yaml."""
    from ruamel.yaml import YAML
    from ruamel.yaml.error import YAMLError

    yml = folder / "metadata.yaml"
    try:
        doc = YAML(typ="safe").load(yml.read_text())
        info = doc["rosbag2_bagfile_information"]
        names = [Path(str(x)).name for x in info.get("relative_file_paths", [])]
        claimed = int(info.get("message_count", 0))
        mode = info.get("compression_mode") or None
    except (OSError, YAMLError, KeyError, TypeError, ValueError, AttributeError) as err:
        raise fail(yml, "cannot read ROS 2 bag metadata", err) from err
    files = [folder / n for n in names]
    if missing := [str(f) for f in files if not f.exists()]:
        raise fail(
            folder, f"storage files listed in metadata.yaml are missing: {', '.join(missing)}"
        )
    if not files:
        files = sorted([*folder.glob("*.db3"), *folder.glob("*.mcap")])
    return files, claimed, (str(mode) if mode else None)


def _ros2_folder(path: Path, *, salvage: bool) -> Backend:
    if not (path / "metadata.yaml").exists():
        files = sorted([*path.glob("*.db3"), *path.glob("*.mcap")])
        if not files:
            raise fail(
                path, "not a ROS 2 bag folder: no metadata.yaml and no .db3/.mcap storage files"
            )
        backend = _bare_files(path, files, salvage=salvage)
        backend.warnings.append(
            f"{path}: no metadata.yaml (recording not closed cleanly?); read the storage files"
        )
        return backend
    files, claimed, mode = _storage_files(path)
    if mode is not None:
        # compressed bag: only the folder reader can decompress it
        from rosbags.rosbag2 import Reader

        return _rosbags_backend(path, [_open_rosbags(Reader, path, path)], "ros2", "cdr")
    backend = _bare_files(path, files, salvage=salvage)
    backend.claimed_count = claimed
    return backend


def _bare_files(shown: Path, files: list[Path], *, salvage: bool) -> Backend:
    import tempfile

    from gaitdata.sources.ros._mcap import is_ros2_mcap, mcap_backend, mcap_files_batches
    from gaitdata.sources.ros._sqlite import SqliteStorage, count_rows, recover_sqlite, sqlite_wal

    readers: list[Any] = []
    warnings: list[str] = []
    tmpdirs: list[tempfile.TemporaryDirectory[str]] = []
    mcap_plain: list[Path] = []
    try:
        for f in files:
            if f.suffix == ".db3" and sqlite_wal(f) is not None:
                if not salvage:
                    raise fail(
                        f,
                        "sqlite recording was not closed cleanly (its -wal file holds rows not "
                        "yet in the database); `gait ingest --salvage` recovers every committed "
                        "row",
                    )
                tmp = tempfile.TemporaryDirectory(prefix="gaitdata-salvage-")
                tmpdirs.append(tmp)
                before = count_rows(f)
                rec = recover_sqlite(f, Path(tmp.name))
                after = count_rows(rec)
                warnings.append(
                    f"{f}: salvaged a crashed sqlite recording: {after} committed messages "
                    f"({after - before} recovered from the write-ahead log)"
                )
                readers.append(SqliteStorage(rec, f))
                continue
            if f.suffix == ".db3":
                readers.append(SqliteStorage(f, f))
                continue
            if f.suffix == ".mcap" and not is_ros2_mcap(f):
                mcap_plain.append(f)
                continue
            from rosbags.rosbag2 import Reader

            readers.append(_open_rosbags(Reader, f, f))
    except BaseException:
        for r in readers:
            r.close()
        for t in tmpdirs:
            t.cleanup()
        raise
    if mcap_plain:
        if readers or len(mcap_plain) > 1:
            for r in readers:
                r.close()
            raise fail(
                shown, "mixes ROS 2 storage with non-ROS 2 MCAP files; ingest them separately"
            )
        return mcap_backend(mcap_plain[0], salvage=salvage)
    backend = _rosbags_backend(shown, readers, "ros2", "cdr")
    backend.warnings.extend(warnings)
    if files and all(f.suffix == ".mcap" for f in files):
        backend.batches = mcap_files_batches(files)
    inner_close = backend.close

    def close() -> None:
        inner_close()
        for t in tmpdirs:
            t.cleanup()

    backend.close = close
    return backend


def open_backend(path: Path, *, salvage: bool = False) -> Backend:
    """Open ``path`` (``.bag``, ``.db3``, ``.mcap``, a ROS 2 folder); raises SourceError."""
    if not path.exists():
        raise SourceError(f"{path}: no such file or folder")
    if path.is_dir():
        return _ros2_folder(path, salvage=salvage)
    if path.stat().st_size == 0:
        raise fail(path, "empty file (0 bytes); expected a ROS bag or MCAP recording")
    suffix = path.suffix.lower()
    if suffix == ".bag":
        return _ros1(path, salvage=salvage)
    if suffix == ".db3":
        backend = _bare_files(path, [path], salvage=salvage)
        backend.format = "ros2"
        return backend
    if suffix == ".mcap":
        from gaitdata.sources.ros._mcap import is_ros2_mcap, mcap_backend

        if is_ros2_mcap(path):
            backend = _bare_files(path, [path], salvage=salvage)
            backend.format = "mcap"
            return backend
        return mcap_backend(path, salvage=salvage)
    raise SourceError(
        f"{path}: not a ROS recording (expected .bag, .db3, .mcap or a ROS 2 bag folder)"
    )
