"""Torch loading of gaitdata / LeRobot v3.0 datasets (the ``torch`` extra; torch imported at use).

:class:`GaitDataset` is a map-style dataset whose items equal ``LeRobotDataset``'s for the same
``delta_timestamps`` (query indices clamped to the episode, ``<key>_is_pad`` flags, ``task``);
indexing it with an array of indices gathers a whole batch at once from in-memory columns.
:class:`BatchSampler` yields those index arrays (seeded shuffle) for a ``DataLoader`` with
``batch_size=None`` or for a plain loop (:meth:`GaitDataset.batches`).
"""

from __future__ import annotations

from gaitdata.torch.dataset import GaitDataset
from gaitdata.torch.sampler import BatchSampler

__all__ = ["BatchSampler", "GaitDataset"]
