"""Gaussian mixtures and their conditioning (Gaussian mixture regression), vectorised in numpy.

papers/therapist-taught-gmm-gmr-foot-drop.txt, Sec. II-B: a GMM ``p(ξ) = Σ_k π_k N(ξ; μ_k, Σ_k)``
(eq. 8) over the joint vector ξ; GMR conditions it on the known part ξ_I = x to get the
conditional expectation ``ξ̂_O`` and the conditional covariance ``Σ̂_O`` (the paper's ξ̂_s, Σ̂_s).
For a split of ξ into inputs I and outputs O, per component k:

- ``A_k = Σ_OI,k Σ_II,k⁻¹``                                regression coefficients
- ``μ_O|x,k = μ_O,k + A_k (x − μ_I,k)``                     conditional mean
- ``Σ_O|I,k = Σ_OO,k − A_k Σ_IO,k``                         conditional covariance (x-free)
- ``h_k(x) ∝ π_k N(x; μ_I,k, Σ_II,k)``                      responsibilities (log-sum-exp)

and the mixture moments ``ξ̂_O = Σ_k h_k μ_O|x,k``,
``Σ̂_O = Σ_k h_k (Σ_O|I,k + (μ_O|x,k − ξ̂_O)(μ_O|x,k − ξ̂_O)ᵀ)``.

Everything is computed for all queries at once: ``Σ_II,k = L_k L_kᵀ`` (batched Cholesky over the
components), ``W_k = L_k⁻¹ Σ_IO,k`` so that ``Σ_O|I,k = Σ_OO,k − W_kᵀ W_k`` (symmetric by
construction) and ``A_k = W_kᵀ L_k⁻¹``; Mahalanobis terms ``‖L_k⁻¹ (x − μ_I,k)‖²``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError

__all__ = ["Conditional", "Mixture"]

Array = NDArray[np.float64]
_LOG_2PI = float(np.log(2.0 * np.pi))


@dataclass(frozen=True)
class Conditional:
    """A conditional mixture ``p(ξ_O | ξ_I = x)`` for m queries (or one).

    ``priors`` (m, k) responsibilities (rows sum to 1), ``means`` (m, k, d_out) component means,
    ``covariances`` (k, d_out, d_out) component covariances (the same for every query, a property
    of Gaussians); ``output_indices`` (d_out,) positions of the outputs in ξ. ``single``: the query
    was one vector, so :meth:`mean` and :meth:`covariance` drop the query axis.
    """

    priors: Array
    means: Array
    covariances: Array
    output_indices: NDArray[np.int64]
    single: bool = False

    def mean(self) -> Array:
        """Conditional expectation ξ̂_O: (m, d_out), or (d_out,) for one query."""
        mu: Array = np.sum(self.priors[:, :, None] * self.means, axis=1)
        return mu[0] if self.single else mu

    def covariance(self) -> Array:
        """Conditional covariance Σ̂_O of the mixture: (m, d_out, d_out), or (d_out, d_out)."""
        mu = np.sum(self.priors[:, :, None] * self.means, axis=1)
        dev = self.means - mu[:, None, :]  # (m, k, d_out)
        k, d = self.covariances.shape[0], self.covariances.shape[1]
        cov: Array = (self.priors @ self.covariances.reshape(k, d * d)).reshape(-1, d, d)
        cov = cov + np.swapaxes(dev * self.priors[:, :, None], 1, 2) @ dev
        out: Array = cov[0] if self.single else cov
        return out


@dataclass(frozen=True)
class _Split:
    """Per-component factors of one input/output split, computed once (see the module doc)."""

    i_in: NDArray[np.int64]
    i_out: NDArray[np.int64]
    mean_in: Array  # (k, d_in)
    mean_out: Array  # (k, d_out)
    l_inv: Array  # (k, d_in, d_in) inverse Cholesky factor of Σ_II
    coeffs: Array  # (k, d_out, d_in) A_k
    cond_cov: Array  # (k, d_out, d_out)
    log_norm: Array  # (k,) log π_k − ½ log det(2π Σ_II,k)


@dataclass(frozen=True)
class Mixture:
    """A Gaussian mixture: ``priors`` (k,), ``means`` (k, D), ``covariances`` (k, D, D) SPD.

    ``condition(input_indices, x)`` gives the conditional mixture over the other dimensions.
    """

    priors: Array
    means: Array
    covariances: Array
    _splits: dict[tuple[int, ...], _Split] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        p = np.asarray(self.priors, dtype=np.float64)
        m = np.asarray(self.means, dtype=np.float64)
        c = np.asarray(self.covariances, dtype=np.float64)
        k = p.shape[0] if p.ndim == 1 else -1
        if p.ndim != 1 or m.ndim != 2 or m.shape[0] != k or c.shape != (k, m.shape[1], m.shape[1]):
            raise ConfigError(
                f"Mixture: expected priors (k,), means (k, D), covariances (k, D, D), got "
                f"{p.shape}, {m.shape}, {c.shape}"
            )
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(m)) and np.all(np.isfinite(c))):
            raise ConfigError("Mixture: priors, means and covariances must be finite")
        if np.any(p < 0) or abs(float(p.sum()) - 1.0) > 1e-9:
            raise ConfigError(f"Mixture: priors must be non-negative and sum to 1, got {p}")
        object.__setattr__(self, "priors", p)
        object.__setattr__(self, "means", m)
        object.__setattr__(self, "covariances", c)

    @property
    def n_components(self) -> int:
        """k."""
        return int(self.priors.shape[0])

    @property
    def n_dims(self) -> int:
        """D, the joint dimension."""
        return int(self.means.shape[1])

    def _split(self, input_indices: Sequence[int] | NDArray[np.integer[Any]]) -> _Split:
        key = tuple(int(i) for i in np.asarray(input_indices, dtype=np.int64).reshape(-1))
        cached = self._splits.get(key)
        if cached is not None:
            return cached
        d = self.n_dims
        if not key or len(set(key)) != len(key) or min(key) < 0 or max(key) >= d or len(key) >= d:
            raise ConfigError(
                f"Mixture.condition: input_indices must be distinct indices in [0, {d}) leaving at "
                f"least one output, got {list(key)}"
            )
        i_in = np.asarray(key, dtype=np.int64)
        i_out = np.asarray([j for j in range(d) if j not in key], dtype=np.int64)
        c = self.covariances
        s_ii = c[:, i_in][:, :, i_in]
        s_io = c[:, i_in][:, :, i_out]
        s_oo = c[:, i_out][:, :, i_out]
        try:
            chol = np.linalg.cholesky(s_ii)
        except np.linalg.LinAlgError as err:
            raise ConfigError(
                "Mixture.condition: a component's input covariance is not positive definite; "
                "refit with a larger covariance regularisation (reg_covar)"
            ) from err
        eye = np.broadcast_to(np.eye(len(key)), s_ii.shape)
        l_inv = np.linalg.solve(chol, eye)  # batched triangular solve L⁻¹
        w = l_inv @ s_io  # (k, d_in, d_out)
        coeffs = np.swapaxes(w, 1, 2) @ l_inv  # A_k = Σ_OI Σ_II⁻¹ = Wᵀ L⁻¹
        cond_cov = s_oo - np.swapaxes(w, 1, 2) @ w
        logdet = 2.0 * np.sum(np.log(np.diagonal(chol, axis1=1, axis2=2)), axis=1)
        with np.errstate(divide="ignore"):
            log_prior = np.log(self.priors)
        log_norm = log_prior - 0.5 * (logdet + len(key) * _LOG_2PI)
        split = _Split(
            i_in=i_in, i_out=i_out, mean_in=self.means[:, i_in], mean_out=self.means[:, i_out],
            l_inv=l_inv, coeffs=coeffs, cond_cov=cond_cov, log_norm=log_norm,
        )
        self._splits[key] = split
        return split

    def condition(
        self, input_indices: Sequence[int] | NDArray[np.integer[Any]], x: Any
    ) -> Conditional:
        """``p(ξ_O | ξ_I = x)`` with I = ``input_indices`` and O the other dimensions, in order.

        ``x`` (d_in,) or (m, d_in) in the order of ``input_indices``. No loop over queries.
        """
        s = self._split(input_indices)
        xa = np.asarray(x, dtype=np.float64)
        single = xa.ndim == 1
        xx = np.atleast_2d(xa)
        if xx.ndim != 2 or xx.shape[1] != s.i_in.size:
            raise ConfigError(
                f"Mixture.condition: x must have shape ({s.i_in.size},) or (m, {s.i_in.size}), "
                f"got {xa.shape}"
            )
        diff = xx[None, :, :] - s.mean_in[:, None, :]  # (k, m, d_in)
        z = diff @ np.swapaxes(s.l_inv, 1, 2)  # rows L_k⁻¹ (x − μ_I,k)
        log_h = (s.log_norm[:, None] - 0.5 * np.sum(z * z, axis=2)).T  # (m, k)
        log_h -= np.max(log_h, axis=1, keepdims=True)  # log-sum-exp normalisation
        h = np.exp(log_h)
        h /= np.sum(h, axis=1, keepdims=True)
        means = s.mean_out[:, None, :] + diff @ np.swapaxes(s.coeffs, 1, 2)  # (k, m, d_out)
        return Conditional(
            priors=h, means=np.swapaxes(means, 0, 1), covariances=s.cond_cov,
            output_indices=s.i_out, single=single,
        )
