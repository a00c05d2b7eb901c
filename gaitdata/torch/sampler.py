"""Whole-batch index sampling for :class:`gaitdata.torch.GaitDataset` (numpy only)."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError

__all__ = ["BatchSampler"]


class BatchSampler:
    """Yields index arrays ``(batch_size,)`` int64 covering ``0..n-1`` once per pass.

    ``shuffle``: a fresh permutation each pass from ``numpy.random.default_rng(seed)`` (the same
    seed gives the same sequence of batches); otherwise in order. ``drop_last`` drops a final
    short batch. Use as ``DataLoader(ds, sampler=BatchSampler(len(ds), 256), batch_size=None)``:
    each index array reaches ``ds[indices]``, which gathers the batch in one step.
    """

    def __init__(self, n: int, batch_size: int, *, shuffle: bool = True, seed: int = 0,
                 drop_last: bool = False) -> None:
        if int(n) < 0:
            raise ConfigError(f"BatchSampler: n={n} must be >= 0 (the dataset's length)")
        if int(batch_size) < 1:
            raise ConfigError(f"BatchSampler: batch_size={batch_size} must be >= 1")
        self.n, self.batch_size = int(n), int(batch_size)
        self.shuffle, self.drop_last = bool(shuffle), bool(drop_last)
        self._rng = np.random.default_rng(seed)

    def __len__(self) -> int:
        if self.drop_last:
            return self.n // self.batch_size
        return -(-self.n // self.batch_size)

    def __iter__(self) -> Iterator[NDArray[np.int64]]:
        order = (self._rng.permutation(self.n) if self.shuffle
                 else np.arange(self.n)).astype(np.int64)
        for k in range(len(self)):
            yield order[k * self.batch_size:(k + 1) * self.batch_size]
