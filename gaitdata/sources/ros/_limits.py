"""Tuning knobs of the ROS reader, read at call time (``_limits.BATCH``): set them here.

The package re-exports :data:`BATCH` and :data:`MAX_LAYOUTS` (``gaitdata.sources.ros.BATCH``) for
reading; the decoders look them up on this module, so a test or a benchmark changes them with
``monkeypatch.setattr(gaitdata.sources.ros._limits, "BATCH", 7)``.
"""

from __future__ import annotations

__all__ = ["BATCH", "MAX_ALL_INDEX", "MAX_LAYOUTS", "SAMPLE"]

#: messages per topic decoded at a time: peak memory is bounded by this, not by the file
BATCH = 100_000

#: distinct byte layouts decoded columnar per topic before falling back to per-message decoding
MAX_LAYOUTS = 16
#: read(None) skips array elements beyond this index (images, point clouds are not signals)
MAX_ALL_INDEX = 64
#: messages ``inspect()`` samples per topic for its fields, ranges and clock skew
SAMPLE = 50
