"""``np.percentile`` (method ``linear``), ``np.median`` and ``np.nanmedian`` of a 1-D array
without importing ``numpy.ma``.

numpy's ``_quantile`` selects the neighbours of each virtual index with ``np.unique``, and
``np.median`` / ``np.nanmedian`` check for NaN or mask it with ``numpy.ma``: its import is ~15 ms,
a good part of what ``gait info`` adds to the numpy + pyarrow floor (issue 31). These functions
perform the same floating-point operations in the same order on the same partitioned values, so
their results are the same numbers bit for bit (``tests/gaitdata/test_startup_paths.py`` checks
them on random arrays; :func:`nanmedian`: see its note); what they do not cover (not 1-D, empty,
NaN, not a Python number ``q``, not a real dtype) is passed to numpy itself.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["median", "nanmedian", "percentile"]


def percentile(a: ArrayLike, q: float) -> Any:
    """``np.percentile(a, q)`` for a 1-D array ``a`` (n,) and ``q`` in [0, 100]: the linear
    interpolation between order statistics ``s[floor(v)]`` and ``s[floor(v) + 1]`` at virtual
    index ``v = (n - 1) q / 100`` (Hyndman & Fan type 7), as numpy computes it."""
    arr = np.asanyarray(a)
    if arr.ndim != 1 or arr.size == 0 or arr.dtype.kind not in "fiu" or type(q) not in (int, float):
        return np.percentile(arr, q)
    quant = np.true_divide(q, 100)
    if not 0.0 <= quant <= 1.0:
        return np.percentile(arr, q)  # its error
    n = arr.shape[0]
    virtual = (n - 1) * quant
    lo = int(np.floor(virtual))
    if virtual >= n - 1:  # numpy takes the last value twice, with weight virtual + 1
        lo = hi = -1
    else:
        hi = lo + 1
    gamma = float(virtual - np.intp(lo))
    s = np.partition(arr, sorted({0, -1, lo, hi}))  # numpy's indexes: the same order of ties
    if arr.dtype.kind == "f" and np.isnan(s[-1]):
        return np.percentile(arr, q)  # numpy's NaN result
    below, above = s[lo], s[hi]
    diff = above - below
    if gamma >= 0.5:
        return above - diff * (1 - gamma)
    return below + diff * gamma


def median(x: ArrayLike) -> Any:
    """``np.median(x)`` of a 1-D float array (n,), bit for bit: the mean of the one or two middle
    order statistics of the same partition as numpy's (whose last index, the maximum or a NaN,
    numpy then checks; a NaN is passed to ``np.median``)."""
    arr = np.asanyarray(x)
    if arr.ndim != 1 or arr.size == 0 or arr.dtype.kind != "f":
        return np.median(arr)
    n = arr.shape[0]
    k = n // 2
    part = np.partition(arr, [k, -1] if n % 2 else [k - 1, k, -1])
    if np.isnan(part[-1]):
        return np.median(arr)
    return np.mean(part[k : k + 1] if n % 2 else part[k - 1 : k + 1])


def nanmedian(x: ArrayLike) -> Any:
    """``np.nanmedian(x)`` of a 1-D float array (n,): the median of the values that are not NaN.
    The same number when they are finite (numpy's small-array path sorts them, :func:`median`
    partitions: only the sign of a zero median can differ); otherwise ``np.nanmedian`` itself."""
    arr = np.asanyarray(x)
    if arr.ndim != 1 or arr.dtype.kind != "f":
        return np.nanmedian(arr)
    kept = arr[~np.isnan(arr)]
    return median(kept) if kept.size and np.isfinite(kept).all() else np.nanmedian(arr)
