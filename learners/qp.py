"""Exact box-constrained quadratic programs, vectorised over many linear terms (policy improvement).

Solves, for every row ``x`` of a batch,

    minimise  uᵀ H u + 2 uᵀ G x     subject to  lo ≤ u ≤ hi          (the paper's eq. 17)

with ``H`` (m, m) symmetric positive definite, ``G`` (m, dx). A convex box QP's minimiser has some
*active set*: each coordinate is free, at its lower or at its upper bound. For a fixed pattern the
free coordinates solve a linear system, ``u_F = −H_FF⁻¹ (G_F x + H_FC u_C)``, which is affine in
``x`` and is pre-computed once per pattern. The minimiser is the primal-feasible pattern
candidate of least objective (the true active set's candidate is feasible and optimal; every
other feasible candidate is a feasible point, hence no better). All 3^m patterns are enumerated
(27 for the knee's 3 actions); patterns that put a coordinate on an infinite bound are skipped, so
``lo = −∞, hi = +∞`` gives the unconstrained minimiser ``−H⁻¹ G x``.
"""

from __future__ import annotations

import itertools

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError

__all__ = ["MAX_EXACT_ACTIONS", "BoxQP", "patterns"]

_PATTERNS: dict[int, NDArray[np.int64]] = {}


def patterns(m: int) -> NDArray[np.int64]:
    """All 3^m active-set codes, (3^m, m): 0 free, 1 at the lower, 2 at the upper bound."""
    if m not in _PATTERNS:
        _PATTERNS[m] = np.array(list(itertools.product((0, 1, 2), repeat=m)), dtype=np.int64)
    return _PATTERNS[m]

MAX_EXACT_ACTIONS = 7
"""Largest action dimension solved by enumeration (3^7 = 2187 patterns)."""


class BoxQP:
    """The family of box QPs ``min uᵀHu + 2uᵀGx, lo ≤ u ≤ hi`` indexed by ``x``; see the module doc.

    ``H`` (m, m) symmetric positive definite, ``G`` (m, dx), ``lo``/``hi`` (m,) with ``lo ≤ hi``
    (±inf allowed). :meth:`solve` maps ``X`` (n, dx) to the minimisers (n, m).
    """

    def __init__(
        self,
        H: NDArray[np.float64],
        G: NDArray[np.float64],
        lo: NDArray[np.float64],
        hi: NDArray[np.float64],
    ) -> None:
        m = H.shape[0]
        if m > MAX_EXACT_ACTIONS:
            raise ConfigError(
                f"BoxQP: the exact active-set solver enumerates 3^m patterns and supports at most "
                f"{MAX_EXACT_ACTIONS} actions, got {m}; use solver='cvxpy'"
            )
        self.H, self.G = H, G
        self.lo, self.hi = lo, hi
        codes = patterns(m)
        fixed = np.where(codes == 1, lo, np.where(codes == 2, hi, 0.0))  # (P, m)
        codes = codes[np.all(np.isfinite(fixed), axis=1)]
        fixed = fixed[np.all(np.isfinite(fixed), axis=1)]
        free = codes == 0  # (P, m)
        both = free[:, :, None] & free[:, None, :]
        # Per pattern one linear system: the free block of H, identity rows/columns for fixed
        # coordinates. Solving it for [−G_F | −H_FC u_C ; 0 | u_C] gives the candidate's gain and
        # offset.
        eye = np.eye(m, dtype=bool)
        mat = np.where(both, H, np.where(eye, 1.0, 0.0))
        coupling = np.einsum("ij,pj->pi", H, fixed)  # H u_C (fixed coordinates only are non-zero)
        rhs_gain = np.where(free[:, :, None], -G[None, :, :], 0.0)
        rhs_off = np.where(free, -coupling, fixed)
        sol = np.linalg.solve(mat, np.concatenate([rhs_gain, rhs_off[:, :, None]], axis=2))
        self._K = np.ascontiguousarray(sol[:, :, :-1])  # (P, m, dx)
        self._k = np.ascontiguousarray(sol[:, :, -1])  # (P, m)
        span = np.where(np.isfinite(hi - lo), np.abs(hi) + np.abs(lo), 0.0)
        self._tol = 1e-9 * (1.0 + span)

    @property
    def n_patterns(self) -> int:
        """Number of active-set patterns enumerated."""
        return int(self._K.shape[0])

    def solve(self, X: NDArray[np.float64]) -> NDArray[np.float64]:
        """Minimisers for every row of ``X`` (n, dx) -> (n, m), inside ``[lo, hi]``."""
        n = X.shape[0]
        cand = np.einsum("pmd,nd->pnm", self._K, X) + self._k[:, None, :]  # (P, n, m)
        lin = X @ self.G.T  # (n, m)
        obj = np.sum(cand * (cand @ self.H + 2.0 * lin), axis=2)  # uᵀHu + 2uᵀGx, H symmetric
        feasible = np.all((cand >= self.lo - self._tol) & (cand <= self.hi + self._tol), axis=2)
        obj = np.where(feasible, obj, np.inf)
        best = np.argmin(obj, axis=0)
        u: NDArray[np.float64] = cand[best, np.arange(n)]
        return np.clip(u, self.lo, self.hi)
