"""Network forwards in the exported C's exact IEEE operations (the frozen policies' ``predict``).

``gait export`` (:mod:`learners.export.c`) evaluates an MLP layer as the scalar loop
``v = b_i; v += W_ij·z_j`` for j = 0…n−1 and calls the C library's ``tanh`` / ``exp`` /
``expm1`` / ``erf``. A numpy matrix product sums in its own order (BLAS: blocked, with fused
multiply-adds) and numpy's SIMD ``tanh`` is not the C library's, so each differs from the C by an
ulp now and then — which a saturated, bang-bang policy in closed loop can turn into a different
action a stride later (docs/export.md). The functions here compute the C's operations in the C's
order, vectorised over rows (and output units) only: numpy's elementwise ``+`` and ``×`` are
correctly rounded, so every entry is the scalar loop's result, bit for bit, and Python's ``math``
functions are the C library's, the ones the compiled C links to. :meth:`learners.ADHDP.predict`
(the frozen actor, ~30 weights) uses them. The behaviour-cloning MLP does not: its ``predict``
(``einsum``) differs from its C by ≤ 4.4e-16 on a third of the outputs, and these loops were
6–23× slower on a 64 × 64 relu MLP (measured, 1 to 100,000 rows), too much for the per-step
policy of a simulation.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

__all__ = ["affine_in_order", "libm"]

Array = NDArray[np.float64]


def libm(fn: Callable[[float], float], v: Array) -> Array:
    """``fn`` (a ``math`` function, i.e. the C library's) on every element of ``v``, float64,
    same shape. ``fn`` must be defined on every element (``math.exp`` raises on overflow)."""
    a = np.asarray(v, dtype=np.float64)
    return np.fromiter(map(fn, a.reshape(-1).tolist()), dtype=np.float64,
                       count=a.size).reshape(a.shape)


def affine_in_order(z: Array, w: Array, b: Array) -> Array:
    """``z @ w.T + b`` for z (n, i), w (o, i), b (o,) -> (n, o), summed as the C loop
    ``v = b_k; v += w_kj·z_j`` for j = 0…i−1 (no fused multiply-add), bit for bit."""
    v = np.repeat(np.asarray(b, dtype=np.float64).reshape(1, -1), z.shape[0], axis=0)
    for j in range(w.shape[1]):
        v = v + z[:, j:j + 1] * w[:, j]
    return v
