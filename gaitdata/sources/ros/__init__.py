"""Reader for ROS 1 bags, ROS 2 bags (sqlite3 / mcap storage, bare files) and plain MCAP files.

``open(path, msg_dir=None)`` returns a :class:`RosReader` (the :class:`gaitdata.recording.Reader`
contract). ``read(fields)`` decodes only the requested fields of only the mapped topics:

1. every :class:`FieldRef` is checked against the file's topics and message definitions first; one
   :class:`MappingError` lists every problem (unknown topic -> the file's topics, unknown field ->
   the type's numeric fields, unknown key -> the message's ``name`` list); a mapped topic whose
   definition does not parse is a :class:`SourceError` (the file is at fault);
2. raw message bytes of the mapped topics are collected without deserialising and without a Python
   object per message: :class:`~._frames.RawFrames` are slices of one buffer
   (decompressed chunks back to back, sqlite leaf pages read from the file), in pieces of at most
   :data:`BATCH` messages per topic (bounded memory; see :mod:`._backends`:
   ROS 1 index section read directly, MCAP chunks located through their message indexes, only
   the chunks holding a mapped topic are read);
3. per topic, every message is decoded at once by the vector decoder
   (:mod:`._vector`): one byte position per message, advanced field by field by
   each message's own string and sequence lengths, so variable layouts (``JointState`` names,
   ``Float64MultiArray``, ``TFMessage``) stay columnar too. Messages it cannot walk (damaged, or
   fields it does not serve) go the earlier way: same-layout groups (:mod:`._columnar`, up to
   :data:`MAX_LAYOUTS` layouts), then rosbags (or ``json``) message by message.

Timestamps: ``t_log_ns`` (int64 ns) is the bag's log/receive time; ``t_header_ns`` is
``header.stamp.sec * 1e9 + header.stamp.nanosec`` for types with a ``std_msgs/Header``. Every
:class:`Series` is sorted by ``t_log_ns`` (stable: duplicates keep file order; a series already in
order, the usual case, is not sorted again).

Modules (all private; this package's ``__all__`` is the contract):

- opening, salvage and the reader class: ``_reader``, over the storage backends ``_backends``
  (``_base``, ``_ros1``, ``_ros1_salvage``, ``_sqlite``, ``_sqlpages``, ``_mcap``);
- typestores and decoding state: ``_context`` (definitions: ``_types``; byte layouts: ``_layout``);
- raw bytes in batches: ``_raw`` (``_frames``);
- inspection: ``_inspect``;
- validation of field references, selectors and keys: ``_validate`` (``_select``);
- decoding one batch: ``_decode`` -> ``_vector`` (structured), ``_columnar`` and
  ``_per_message`` (fallback); trajectories: ``_expand``; element identities: ``_idents``;
- assembling series: ``_accumulate``; ``_read`` drives reading;
- tuning knobs: ``_limits`` (:data:`BATCH`, :data:`MAX_LAYOUTS` are re-exported here for reading;
  set them on ``_limits``, where the decoders look them up).
"""

from __future__ import annotations

from pathlib import Path

from gaitdata.sources.ros._limits import BATCH, MAX_LAYOUTS
from gaitdata.sources.ros._reader import RosReader

__all__ = ["BATCH", "MAX_LAYOUTS", "RosReader", "open"]


def open(path: Path, *, msg_dir: Path | None = None) -> RosReader:  # the sources contract
    """Open a ROS 1 ``.bag``, a ROS 2 bag folder, a bare ``.db3`` / ``.mcap`` file."""
    return RosReader(Path(path), msg_dir=msg_dir)
