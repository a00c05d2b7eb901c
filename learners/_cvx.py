"""The cvxpy path of quadratic policy iteration: the paper's convex programs (15) and (17).

Both programs are built **once** per fit with cvxpy parameters (disciplined parametrised
programming, DPP), so that re-solving in every iteration skips canonicalisation; the solver is
Clarabel when installed (an interior-point conic solver with SDP support), otherwise SCS.

- :class:`CvxEvaluation`: ``min ‖A svec(S) − b‖²  s.t.  S ⪰ 0`` with ``A``, ``b`` parameters —
  the same program :func:`learners._quad.psd_lstsq` solves exactly.
- :class:`CvxImprovement`: for all n states at once,
  ``min Σ_n ‖L u_n‖² + 2 g_nᵀ u_n  s.t.  lo ≤ u_n ≤ hi`` with ``LᵀL = H`` and ``g_n = G x_n``
  parameters. The problem is separable, so its minimiser is, state by state, the minimiser of
  (17); one batched solve replaces n small ones (which took ~0.9 s per iteration for 140 states).

cvxpy is imported inside this module only, and this module only when ``solver="cvxpy"``.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError, GaitDataError

__all__ = ["CvxEvaluation", "CvxImprovement"]


def _cvxpy() -> Any:
    try:
        import cvxpy as cp
    except ImportError as err:  # pragma: no cover - cvxpy is in the learn extra
        raise ConfigError(
            "QuadraticPolicyIteration: solver='cvxpy' needs cvxpy; install the extra "
            "`pip install gaitdata[learn]` or use solver='exact'"
        ) from err
    return cp


def _solver(cp: Any) -> str:
    return "CLARABEL" if "CLARABEL" in cp.installed_solvers() else "SCS"


def _svec_operator(p: int) -> NDArray[np.float64]:
    """Constant T (q, p²) with svec(S) = T vec(S) (row-major vec) for symmetric S."""
    iu, ju = np.triu_indices(p)
    t = np.zeros((iu.size, p * p))
    for r, (i, j) in enumerate(zip(iu, ju, strict=True)):
        if i == j:
            t[r, i * p + j] = 1.0
        else:  # √2 S_ij = (S_ij + S_ji)/√2
            t[r, i * p + j] = t[r, j * p + i] = 1.0 / np.sqrt(2.0)
    return t


class CvxEvaluation:
    """Policy evaluation (15) as a parametrised SDP: ``min ‖A svec(S) − b‖²`` s.t. ``S ⪰ 0``."""

    def __init__(self, rows: int, p: int) -> None:
        cp = _cvxpy()
        self._cp = cp
        self.p = p
        q = p * (p + 1) // 2
        self.S = cp.Variable((p, p), symmetric=True)
        self.A = cp.Parameter((rows, q))
        self.b = cp.Parameter(rows)
        # row-major vec: cp.vec is column-major, S symmetric so vec(S) is the same either way
        sv = _svec_operator(p) @ cp.vec(self.S, order="C")
        self.problem = cp.Problem(cp.Minimize(cp.sum_squares(self.A @ sv - self.b)), [self.S >> 0])
        assert self.problem.is_dcp(dpp=True)

    def solve(self, a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
        """S (p, p) for data ``a`` (rows, q), ``b`` (rows,)."""
        self.A.value = a
        self.b.value = b
        _run(self.problem, self._cp, "policy evaluation (15)")
        s = np.asarray(self.S.value, dtype=np.float64)
        return 0.5 * (s + s.T)


class CvxImprovement:
    """Policy improvement (17) for n states in one parametrised QP."""

    def __init__(self, n: int, lo: NDArray[np.float64], hi: NDArray[np.float64]) -> None:
        cp = _cvxpy()
        self._cp = cp
        m = lo.shape[0]
        self.U = cp.Variable((n, m))
        self.L = cp.Parameter((m, m))
        self.Gx = cp.Parameter((n, m))
        cons = []
        if np.any(np.isfinite(lo)):
            j = np.flatnonzero(np.isfinite(lo))
            cons.append(self.U[:, j] >= np.broadcast_to(lo[j], (n, j.size)))
        if np.any(np.isfinite(hi)):
            j = np.flatnonzero(np.isfinite(hi))
            cons.append(self.U[:, j] <= np.broadcast_to(hi[j], (n, j.size)))
        obj = cp.sum_squares(self.U @ self.L.T) + 2.0 * cp.sum(cp.multiply(self.Gx, self.U))
        self.problem = cp.Problem(cp.Minimize(obj), cons)
        assert self.problem.is_dcp(dpp=True)

    def solve(
        self, H: NDArray[np.float64], G: NDArray[np.float64], X: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Minimisers (n, m) of ``uᵀHu + 2uᵀGx`` in the box for each row of ``X`` (n, dx)."""
        self.L.value = np.linalg.cholesky(H).T  # LᵀL = H
        self.Gx.value = X @ G.T
        _run(self.problem, self._cp, "policy improvement (17)")
        return np.asarray(self.U.value, dtype=np.float64)


def _run(problem: Any, cp: Any, what: str) -> None:
    try:
        name = _solver(cp)
        opts = _TIGHT if name == "CLARABEL" else {}
        with warnings.catch_warnings():  # "optimal_inaccurate" is checked below, not warned
            warnings.simplefilter("ignore", UserWarning)
            problem.solve(solver=name, **opts)
    except cp.error.SolverError as err:
        raise GaitDataError(
            f"QuadraticPolicyIteration: cvxpy failed in {what} ({err}); try solver='exact'"
        ) from err
    if problem.status not in ("optimal", "optimal_inaccurate"):
        raise GaitDataError(
            f"QuadraticPolicyIteration: cvxpy {what} ended with status {problem.status!r}; "
            "try solver='exact'"
        )


_TIGHT = {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10, "tol_ktratio": 1e-8}
"""Clarabel tolerances (defaults 1e-8): the cvxpy and exact paths then agree to ~1e-7 or better."""
