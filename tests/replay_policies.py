"""Policies for replay tests: the logged action itself (exact replay), and a constant offset."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray


class Lookup:
    """A policy that returns the logged action of a logged state (exact replay)."""

    def __init__(self, x: NDArray[np.float64], u: NDArray[np.float64]) -> None:
        self.table = {row.tobytes(): a for row, a in zip(np.ascontiguousarray(x), u, strict=True)}

    def predict(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.stack([self.table[r.tobytes()] for r in np.ascontiguousarray(x)])


class Offset:
    """``base``'s action plus a constant ``delta``: a known action error."""

    def __init__(self, base: Any, delta: NDArray[np.float64]) -> None:
        self.base, self.delta = base, delta

    def predict(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        out: NDArray[np.float64] = self.base.predict(x) + self.delta
        return out
