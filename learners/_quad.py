"""Quadratic-form algebra for the Q-function of eq. (13), and PSD-constrained least squares.

``Q̂(x, u) = μᵀ S μ`` with ``μ = [x; u]`` (p = dx + du) is linear in ``S``. We write it with the
*symmetric vectorisation* ``svec`` (diagonal entries as they are, each upper off-diagonal entry
times √2, q = p(p+1)/2 entries) so that, for symmetric ``S`` and ``M``,

    ⟨S, M⟩_F = svec(S) · svec(M),   μᵀ S μ = svec(S) · φ(μ)  with  φ(μ) = svec(μ μᵀ),

and Euclidean distance in svec coordinates is the Frobenius distance of the matrices: the projection
onto the PSD cone in these coordinates is eigenvalue clipping (exact, no weighting).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["PsdLstsqResult", "project_psd", "psd_lstsq", "quad_features", "smat", "svec"]

_SQRT2 = math.sqrt(2.0)
_Index = tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.float64]]
_CACHE: dict[int, _Index] = {}


def _index(p: int) -> _Index:
    """Upper-triangle row/column indices of a p×p matrix and the svec weights (1 or √2)."""
    if p not in _CACHE:
        iu, ju = np.triu_indices(p)
        _CACHE[p] = (iu, ju, np.where(iu == ju, 1.0, _SQRT2))
    return _CACHE[p]


def svec(s: NDArray[np.float64]) -> NDArray[np.float64]:
    """Symmetric vectorisation of ``s`` (..., p, p) -> (..., p(p+1)/2)."""
    iu, ju, w = _index(s.shape[-1])
    out: NDArray[np.float64] = s[..., iu, ju] * w
    return out


def smat(v: NDArray[np.float64], p: int) -> NDArray[np.float64]:
    """Inverse of :func:`svec`: (q,) -> symmetric (p, p)."""
    iu, ju, w = _index(p)
    s = np.zeros((p, p))
    s[iu, ju] = v / w
    s[ju, iu] = v / w
    return s


def quad_features(mu: NDArray[np.float64]) -> NDArray[np.float64]:
    """φ(μ) = svec(μ μᵀ) for each row of ``mu`` (n, p) -> (n, p(p+1)/2); μᵀSμ = φ(μ)·svec(S)."""
    iu, ju, w = _index(mu.shape[1])
    out: NDArray[np.float64] = mu[:, iu] * mu[:, ju] * w
    return out


def project_psd(s: NDArray[np.float64]) -> NDArray[np.float64]:
    """Frobenius-nearest PSD matrix to the symmetric part of ``s`` (eigenvalue clipping)."""
    sym = 0.5 * (s + s.T)
    lam, vec = np.linalg.eigh(sym)
    if lam[0] >= 0.0:
        return sym
    out: NDArray[np.float64] = (vec * np.maximum(lam, 0.0)) @ vec.T
    return 0.5 * (out + out.T)


@dataclass(frozen=True)
class PsdLstsqResult:
    """Solution of :func:`psd_lstsq`: ``S`` (p, p), whether S ⪰ 0 was active, iterations, rank,
    and ``converged`` (False when the projected-gradient solve stopped at ``max_iter``)."""

    S: NDArray[np.float64]
    constrained: bool
    iterations: int
    rank: int
    converged: bool = True


def psd_lstsq(
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    p: int,
    *,
    start: NDArray[np.float64] | None = None,
    tol: float = 1e-12,
    max_iter: int = 3_000,
) -> PsdLstsqResult:
    """``argmin ‖A svec(S) − b‖²  subject to  S ⪰ 0`` — the policy-evaluation program (15), exactly.

    ``a`` (r, q), ``b`` (r,), q = p(p+1)/2. First the unconstrained least-squares solution (minimum
    norm when ``a`` is rank deficient): when it is PSD the constraint is inactive and, the problem
    being convex, it *is* the constrained optimum (KKT with zero multiplier). Otherwise the
    constrained problem is solved by accelerated projected gradient (FISTA with gradient restart,
    O'Donoghue & Candès 2015) in svec coordinates, where the projection onto the cone is exact
    eigenvalue clipping, warm-started from ``start`` (the previous iteration's S) when given; it
    stops when a step moves svec(S) by less than ``tol`` relative (or after ``max_iter`` steps).
    """
    sol = np.linalg.lstsq(a, b, rcond=None)
    theta: NDArray[np.float64] = np.asarray(sol[0], dtype=np.float64)
    rank = int(sol[2])
    s0 = smat(theta, p)
    lam = np.linalg.eigvalsh(s0)
    if lam[0] >= -1e-12 * max(1.0, float(np.abs(lam).max())):
        return PsdLstsqResult(project_psd(s0), False, 0, rank)
    h = a.T @ a
    g = a.T @ b
    lip = float(np.linalg.eigvalsh(h)[-1])
    if lip <= 0.0:
        return PsdLstsqResult(project_psd(s0), True, 0, rank)
    candidates = [svec(project_psd(s0))]
    if start is not None:
        candidates.append(svec(project_psd(start)))
    x = min(candidates, key=lambda v: float(np.sum((a @ v - b) ** 2)))
    y = x.copy()
    t = 1.0
    it = 0
    converged = max_iter == 0
    for it in range(1, max_iter + 1):  # noqa: B007 - the count is reported
        x_new = svec(project_psd(smat(y - (h @ y - g) / lip, p)))
        step = x_new - x
        if float(np.dot(y - x_new, step)) > 0.0:  # gradient restart
            t = 1.0
        t_new = 0.5 * (1.0 + math.sqrt(1.0 + 4.0 * t * t))
        y = x_new + ((t - 1.0) / t_new) * step
        x, t = x_new, t_new
        if float(np.linalg.norm(step)) <= tol * max(1.0, float(np.linalg.norm(x))):
            converged = True
            break
    else:
        converged = False
    return PsdLstsqResult(project_psd(smat(x, p)), True, it, rank, converged)
