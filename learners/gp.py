"""``GaussianProcess``: GP regression of a trial outcome on its parameters (scikit-learn's GPR).

The paper's surrogate (papers/bayesian-optimization-aan-upper-limb.txt, eq. 12–17): an RBF kernel
with the measurement noise folded in,

    k(λ, λ') = σ_f² exp(−(λ − λ')² / 2l²) + σ_noise² δ(λ, λ')                       (eq. 12)

posterior mean μ(λ) = k_*(K + σ²I)⁻¹J (eq. 14) and variance k(λ_*, λ_*) − k_*(K + σ²I)⁻¹k_*ᵀ
(eq. 15). ``kernel="matern52"`` swaps the RBF for a Matérn ν = 5/2 (scikit-optimize's choice).
σ_f, l and σ_noise are set by maximising the log marginal likelihood (seeded by ``seed``):

- ``optimizer="multistart"`` (default): 256 quasi-random (Sobol) starts over the log hyper-parameter
  box are screened with one batched exact evaluation of the log marginal likelihood, then the
  likelihood (numpy, analytic gradient; the same function as scikit-learn's) is maximised with
  L-BFGS-B from the best ``n_restarts + 1`` of them;
- ``optimizer="lbfgs"``: scikit-learn's own L-BFGS-B from the initial guess plus ``n_restarts``
  log-uniform random starts.

Both fill the same scikit-learn ``GaussianProcessRegressor`` (its posterior, eq. 14–15); the
screen finds the likelihood's global basin without many restarts, and the numpy objective avoids
scikit-learn's per-call overhead (~1 ms per evaluation against ~30 µs), which is what a Bayesian
optimiser refitting after every trial pays for.

Inputs are scaled to the unit cube by ``bounds`` (the parameter box; default: the data's range)
and the outcome is standardised (``normalize_y``), so the hyper-parameter bounds below are in
those units: length scale in [``min_length_scale``, 10] (× box width; default 0.05 — with ≤ ~20
noisy trials a shorter scale than the spacing of the trials cannot be identified and the
likelihood then prefers wiggles through the noise), σ_f² in [1e-3, 1e3], σ_noise² in [1e-8, 10]
(× outcome variance).

Data kind "trials": ``fit`` takes a :class:`gaitdata.trials.TrialSet` (``params`` (n, d),
``outcome`` (n,)) or a tuple ``(X (n, d), y (n,))``. ``predict(X)`` returns the posterior mean,
shape (n, 1) (a single point (d,) gives (1,)); ``predict(X, return_std=True)`` gives
``(mean, std)`` of the same shapes, in the outcome's unit.

scikit-learn (extra ``learn``) is imported when a model is fitted or loaded.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, ClassVar, overload

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError, DatasetFormatError
from learners.base import (
    ExampleData,
    Invalid,
    Learner,
    Param,
    as_trials,
    boolean,
    integer,
    interval,
    one_of,
    register,
)

__all__ = ["GaussianProcess", "trial_arrays"]

_LENGTH_MAX = 1e1
_SIGNAL_BOUNDS = (1e-3, 1e3)
_NOISE_BOUNDS = (1e-8, 1e1)
_ALPHA = 1e-10


def _sklearn() -> Any:
    try:
        import sklearn.gaussian_process as skgp
    except ImportError as err:  # pragma: no cover - sklearn is in the learn extra
        raise ConfigError(
            "GaussianProcess needs scikit-learn; install the extra: pip install 'gaitdata[learn]'"
        ) from err
    return skgp


def _bounds_param() -> Param:
    def check(v: Any) -> NDArray[np.float64] | None:
        if v is None:
            return None
        try:
            b = np.asarray(v, dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise Invalid("None or a list of (low, high) pairs, one per parameter") from err
        if b.ndim != 2 or b.shape[1] != 2 or b.shape[0] < 1 or not np.all(np.isfinite(b)) or not (
            np.all(b[:, 1] > b[:, 0])
        ):
            raise Invalid("None or a list of (low, high) pairs with low < high, one per parameter")
        return b

    return Param(check, "parameter box (d, 2), SI; None: the data's range")


def trial_arrays(
    data: Any, who: str
) -> tuple[NDArray[np.float64], NDArray[np.float64], list[str], list[str]]:
    """``(X (n, d), y (n,), names, units)`` from trials (:func:`learners.base.as_trials`: a
    TrialSet or ``(X, y)``). :class:`DatasetFormatError` on too few rows or non-finite values."""
    tr = as_trials(data, who)
    x = np.asarray(tr.params, dtype=np.float64)
    y = np.asarray(tr.outcome, dtype=np.float64).reshape(-1)
    if x.shape[0] < 2:
        raise DatasetFormatError(f"{who}: need at least 2 trials to fit, got {x.shape[0]}")
    bad = [n for n, arr in (("parameters", x), ("outcome", y)) if not np.all(np.isfinite(arr))]
    if bad:
        raise DatasetFormatError(
            f"{who}: non-finite values in the {' and '.join(bad)}; drop those trials before fitting"
        )
    units = [u or "1" for u in tr.param_units]
    return x, y, list(tr.param_names), units


@register
class GaussianProcess(Learner):
    """GP surrogate of a trial outcome (eq. 12–17); see the module docstring."""

    data_kind: ClassVar[str] = "trials"
    cli_name: ClassVar[str | None] = "gp"
    description: ClassVar[str] = (
        "Gaussian-process regression of a trial outcome on its parameters (RBF + noise)"
    )
    paper: ClassVar[str | None] = "bayesian-optimization-aan-upper-limb.txt"
    params: ClassVar[dict[str, Param]] = {
        "kernel": one_of("rbf", "matern52", doc="RBF (the paper's eq. 12) or Matérn 5/2, + noise"),
        "n_restarts": integer(0, 1000, doc="random restarts of the marginal-likelihood fit"),
        "normalize_y": boolean("standardise the outcome before fitting"),
        "optimizer": one_of("multistart", "lbfgs", doc="marginal-likelihood optimiser"),
        "min_length_scale": interval(1e-4, 1.0, lo_closed=True, hi_closed=True,
                                     doc="lower bound of the length scale, × the box width"),
        "bounds": _bounds_param(),
        "seed": integer(0, 2**32 - 1, doc="seed of the restarts"),
    }
    _fitted_attrs: ClassVar[tuple[str, ...]] = ("X_train_", "y_train_", "theta_")

    def __init__(
        self,
        *,
        kernel: str = "rbf",
        n_restarts: int = 5,
        normalize_y: bool = True,
        optimizer: str = "multistart",
        min_length_scale: float = 0.05,
        bounds: Any = None,
        seed: int = 0,
    ) -> None:
        self._set_params(
            kernel=kernel, n_restarts=n_restarts, normalize_y=normalize_y, optimizer=optimizer,
            min_length_scale=min_length_scale, bounds=bounds, seed=seed,
        )
        self.kernel: str
        self.n_restarts: int
        self.normalize_y: bool
        self.optimizer: str
        self.min_length_scale: float
        self.bounds: NDArray[np.float64] | None
        self.seed: int

    # -- model
    def _length_bounds(self) -> tuple[float, float]:
        return (self.min_length_scale, _LENGTH_MAX)

    def _kernel(self) -> Any:
        k = _sklearn().kernels
        base = (
            k.RBF(length_scale=0.3, length_scale_bounds=self._length_bounds())
            if self.kernel == "rbf"
            else k.Matern(length_scale=0.3, length_scale_bounds=self._length_bounds(), nu=2.5)
        )
        return k.ConstantKernel(1.0, _SIGNAL_BOUNDS) * base + k.WhiteKernel(0.1, _NOISE_BOUNDS)

    def _gpr(self, optimiser: Any) -> Any:
        restarts = self.n_restarts if optimiser == "fmin_l_bfgs_b" else 0
        return _sklearn().GaussianProcessRegressor(
            kernel=self._kernel(),
            alpha=_ALPHA,
            optimizer=optimiser,
            n_restarts_optimizer=restarts,
            normalize_y=self.normalize_y,
            random_state=self.seed,
        )

    def _multistart(self, xs: NDArray[np.float64], y: NDArray[np.float64]) -> Any:
        """The sklearn ``optimizer`` callable: batched screen, then L-BFGS-B from the best."""
        from scipy.optimize import minimize
        from scipy.stats import qmc

        if self.normalize_y:
            sd = float(np.std(y))
            y = (y - np.mean(y)) / (sd if sd > 0 else 1.0)
        d2 = np.sum((xs[:, None, :] - xs[None, :, :]) ** 2, axis=-1)
        log_box = np.log(np.array([_SIGNAL_BOUNDS, self._length_bounds(), _NOISE_BOUNDS]))
        u = qmc.Sobol(d=3, scramble=True, seed=self.seed).random_base2(8)
        starts = log_box[:, 0] + u * (log_box[:, 1] - log_box[:, 0])
        lml = _batched_lml(starts, d2, y, self.kernel)
        order = np.argsort(-lml)[: self.n_restarts + 1]

        def neg(theta: NDArray[np.float64]) -> tuple[float, NDArray[np.float64]]:
            v, g = _lml_and_grad(theta, d2, y, self.kernel)
            return -v, -g

        def optimiser(obj: Any, theta0: Any, bounds: Any) -> tuple[Any, float]:
            best: tuple[Any, float] | None = None
            for k in order:
                r = minimize(neg, starts[k], jac=True, method="L-BFGS-B", bounds=bounds)
                if best is None or r.fun < best[1]:
                    best = (r.x, float(r.fun))
            assert best is not None
            return best

        return optimiser

    def _scale(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        out: NDArray[np.float64] = (x - self.lo_) / self.width_
        return out

    def fit(self, data: Any) -> GaussianProcess:
        """Fit to trials; ``self``. Hyper-parameters by marginal likelihood with restarts."""
        import warnings

        x, y, names, units = trial_arrays(data, type(self).__name__)
        if self.bounds is not None and self.bounds.shape[0] != x.shape[1]:
            raise ConfigError(
                f"GaussianProcess: bounds has {self.bounds.shape[0]} rows but the trials have "
                f"{x.shape[1]} parameters"
            )
        box = self.bounds if self.bounds is not None else np.column_stack([x.min(0), x.max(0)])
        width = box[:, 1] - box[:, 0]
        self.lo_ = box[:, 0].copy()
        self.width_ = np.where(width > 0, width, 1.0)
        xs = self._scale(x)
        opt = "fmin_l_bfgs_b" if self.optimizer == "lbfgs" else self._multistart(xs, y)
        gpr = self._gpr(opt)
        with warnings.catch_warnings():  # a bound reached is reported in the summary instead
            warnings.simplefilter("ignore")
            gpr.fit(xs, y)
        self._gpr_ = gpr
        self._cache()
        self.X_train_ = x
        self.y_train_ = y
        self.theta_ = np.asarray(gpr.kernel_.theta, dtype=np.float64)
        self.log_marginal_likelihood_ = float(gpr.log_marginal_likelihood_value_)
        self.param_names_ = names
        self.param_units_ = units
        return self

    @overload
    def predict(self, x: Any) -> NDArray[np.float64]: ...
    @overload
    def predict(self, x: Any, return_std: bool, include_noise: bool = False) -> Any: ...

    def predict(self, x: Any, return_std: bool = False, include_noise: bool = False) -> Any:
        """Posterior mean (n, 1) (a point (d,) gives (1,)); with ``return_std``: ``(mean, std)``.

        ``std`` is that of the noise-free J(λ) (what an acquisition needs); with
        ``include_noise=True`` that of a new noisy trial, σ² + σ_noise² (eq. 15 with the δ term
        of eq. 12 at λ = λ').
        """
        self._check_fitted("predict")
        d = self.X_train_.shape[1]
        a = np.asarray(x, dtype=np.float64)
        single = a.ndim == 1 and a.shape[0] == d
        if single:
            a = a.reshape(1, d)
        elif a.ndim == 1 and d == 1:
            a = a.reshape(-1, 1)
        if a.ndim != 2 or a.shape[1] != d:
            raise ConfigError(
                f"GaussianProcess: predict expects X of shape ({d},) or (n, {d}), got {a.shape}"
            )
        mean, std = self._posterior(self._scale(a), include_noise)
        if single:
            mean, std = mean[0], std[0]
        return (mean, std) if return_std else mean

    def _cache(self) -> None:
        """Precompute K⁻¹ from scikit-learn's Cholesky factor (eq. 14–15 use it)."""
        import scipy.linalg as sla

        gpr = self._gpr_
        n = gpr.L_.shape[0]
        self._kinv = sla.cho_solve((gpr.L_, True), np.eye(n))
        self._alpha = np.asarray(gpr.alpha_, dtype=np.float64).reshape(-1)

    def _posterior(
        self, xs: NDArray[np.float64], include_noise: bool
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Mean and std (m, 1) at scaled inputs, eq. 14–15 on scikit-learn's fitted state.

        Row by row with elementwise products and reductions (no matrix-matrix BLAS), so a point's
        prediction does not depend on the batch it comes in.
        """
        gpr = self._gpr_
        k_star = gpr.kernel_.k1(xs, gpr.X_train_)  # (m, n), the signal part of eq. 12
        mean_n = np.sum(k_star * self._alpha[None, :], axis=1)
        proj = np.sum(k_star[:, :, None] * self._kinv[None, :, :], axis=1)
        var_n = gpr.kernel_.k1.diag(xs) - np.sum(proj * k_star, axis=1)
        var_n = np.maximum(var_n, 0.0)
        if include_noise:
            var_n = var_n + float(np.exp(self.theta_[2]))
        y_mean = float(np.asarray(gpr._y_train_mean).reshape(-1)[0])
        y_std = float(np.asarray(gpr._y_train_std).reshape(-1)[0])
        mean = (mean_n * y_std + y_mean).reshape(-1, 1)
        std = (np.sqrt(var_n) * y_std).reshape(-1, 1)
        return mean, std

    # -- hyper-parameters in physical units
    def hyperparameters(self) -> dict[str, Any]:
        """σ_f, length scale (per parameter, in its unit), σ_noise (outcome unit), LML."""
        self._check_fitted("report")
        p = np.exp(self.theta_)
        y_std = float(np.std(self.y_train_)) if self.normalize_y else 1.0
        y_std = y_std if y_std > 0 else 1.0
        return {
            "kernel": self.kernel,
            "signal_std": float(math.sqrt(p[0]) * y_std),
            "length_scale": (p[1] * self.width_).tolist(),
            "noise_std": float(math.sqrt(p[2]) * y_std),
            "log_marginal_likelihood": self.log_marginal_likelihood_,
        }

    def summary(self) -> dict[str, Any]:
        out = super().summary()
        out.update(self.hyperparameters())
        out["n_trials"] = int(self.X_train_.shape[0])
        return out

    def report_lines(self, tag: str = "") -> list[str]:
        h = self.hyperparameters()
        ls = ", ".join(f"{v:.4g}" for v in h["length_scale"])
        return [
            f"{tag}: {self!r}" if tag else repr(self),
            f"fitted on {self.X_train_.shape[0]} trials of {', '.join(self.param_names_)}",
            f"signal std {h['signal_std']:.4g}, length scale {ls}, noise std "
            f"{h['noise_std']:.4g}, log marginal likelihood {h['log_marginal_likelihood']:.4g}",
        ]

    def plots(self) -> dict[str, Callable[[Path], None]]:
        if self.X_train_.shape[1] != 1:
            return {}

        def write(path: Path) -> None:
            from learners.plots import PosteriorPanel, posterior_plot

            lo, hi = self.lo_[0], self.lo_[0] + self.width_[0]
            grid = np.linspace(lo, hi, 400)
            mean, std = self.predict(grid.reshape(-1, 1), return_std=True)
            panel = PosteriorPanel(
                title=f"GP posterior ({self.X_train_.shape[0]} trials)", grid=grid,
                mean=mean[:, 0], std=std[:, 0], x_obs=self.X_train_[:, 0], y_obs=self.y_train_,
            )
            posterior_plot([panel], path, x_label=self.param_names_[0], y_label="outcome")

        return {"posterior.png": write}

    # -- persistence
    def _fitted_state(self) -> tuple[dict[str, Any], dict[str, NDArray[Any]]]:
        names = self.param_names_
        fields = {
            "features": {"state": names, "action": ["outcome"]},
            "units": {"state": self.param_units_, "action": ["1"]},
            "normaliser": {"x_low": self.lo_.tolist(), "x_width": self.width_.tolist(),
                           "normalize_y": self.normalize_y},
            "data_hash": _trials_hash(self.X_train_, self.y_train_),
            "evaluation": "marginal_likelihood",
            "hyperparameters": self.hyperparameters(),
        }
        arrays = {"X_train": self.X_train_, "y_train": self.y_train_, "theta": self.theta_,
                  "x_low": self.lo_, "x_width": self.width_}
        return fields, arrays

    @classmethod
    def _restore(cls, config: dict[str, Any], doc: Mapping[str, Any],
                 arrays: Mapping[str, NDArray[Any]]) -> GaussianProcess:
        model = cls(**config)
        model.lo_ = np.asarray(arrays["x_low"], dtype=np.float64)
        model.width_ = np.asarray(arrays["x_width"], dtype=np.float64)
        model.X_train_ = np.asarray(arrays["X_train"], dtype=np.float64)
        model.y_train_ = np.asarray(arrays["y_train"], dtype=np.float64)
        model.theta_ = np.asarray(arrays["theta"], dtype=np.float64)
        model.param_names_ = [str(n) for n in doc["features"]["state"]]
        model.param_units_ = [str(u) for u in doc["units"]["state"]]
        gpr = model._gpr(None)
        gpr.kernel = gpr.kernel.clone_with_theta(model.theta_)
        gpr.fit(model._scale(model.X_train_), model.y_train_)
        model._gpr_ = gpr
        model._cache()
        model.log_marginal_likelihood_ = float(doc["hyperparameters"]["log_marginal_likelihood"])
        return model

    @classmethod
    def example_data(cls, seed: int = 0) -> ExampleData:
        """25 noisy trials of a 1-D function on [0.1, 1], 7 states."""
        rng = np.random.default_rng(seed)
        x = rng.uniform(0.1, 1.0, (25, 1))
        y = np.sin(7.0 * x[:, 0]) + 0.05 * rng.normal(size=25)
        states = np.random.default_rng(seed + 7).uniform(0.1, 1.0, (7, 1))
        return ExampleData((x, y), states, {"bounds": [(0.1, 1.0)]})


def _trials_hash(x: NDArray[np.float64], y: NDArray[np.float64]) -> str:
    import hashlib

    h = hashlib.sha256()
    for a in (x, y):
        h.update(np.ascontiguousarray(a, dtype="<f8").tobytes())
    return "sha256:" + h.hexdigest()


def _batched_lml(
    theta: NDArray[np.float64], d2: NDArray[np.float64], y: NDArray[np.float64], kernel: str
) -> NDArray[np.float64]:
    """Exact log marginal likelihood for B log hyper-parameters (B, 3) = log(σ_f², l, σ_n²).

    ``d2`` (n, n) squared distances of the scaled inputs, ``y`` (n,) the (normalised) outcome.
    The same kernel as :meth:`GaussianProcess._kernel`; ``-inf`` where K is not positive definite.
    """
    p = np.exp(theta)
    r2 = d2[None, :, :] / p[:, 1, None, None] ** 2
    if kernel == "rbf":
        corr = np.exp(-0.5 * r2)
    else:
        r = np.sqrt(5.0 * r2)
        corr = (1.0 + r + r * r / 3.0) * np.exp(-r)
    n = d2.shape[0]
    k = p[:, 0, None, None] * corr + (p[:, 2] + _ALPHA)[:, None, None] * np.eye(n)
    sign, logdet = np.linalg.slogdet(k)
    alpha = np.linalg.solve(k, np.broadcast_to(y, (theta.shape[0], n))[..., None])[..., 0]
    out = -0.5 * np.einsum("bn,n->b", alpha, y) - 0.5 * logdet - 0.5 * n * math.log(2 * math.pi)
    out = np.where(sign > 0, out, -np.inf)
    result: NDArray[np.float64] = np.nan_to_num(out, nan=-np.inf)
    return result


def _lml_and_grad(
    theta: NDArray[np.float64], d2: NDArray[np.float64], y: NDArray[np.float64], kernel: str
) -> tuple[float, NDArray[np.float64]]:
    """Log marginal likelihood and its gradient in ``theta = log(σ_f², l, σ_n²)`` (3,).

    ∂/∂θ_j = ½ tr((ααᵀ − K⁻¹) ∂K/∂θ_j), α = K⁻¹y (Rasmussen & Williams eq. 5.9).
    """
    c, ls, w = np.exp(theta)
    r2 = d2 / ls**2
    if kernel == "rbf":
        corr = np.exp(-0.5 * r2)
        dcorr_dlogl = corr * r2
    else:
        s = np.sqrt(5.0 * r2)
        e = np.exp(-s)
        corr = (1.0 + s + s * s / 3.0) * e
        dcorr_dlogl = (s * s / 3.0) * (1.0 + s) * e
    n = d2.shape[0]
    k = c * corr + (w + _ALPHA) * np.eye(n)
    try:
        chol = np.linalg.cholesky(k)
    except np.linalg.LinAlgError:
        return -np.inf, np.zeros(3)
    import scipy.linalg as sla

    alpha = sla.cho_solve((chol, True), y)
    lml = -0.5 * float(y @ alpha) - float(np.log(np.diag(chol)).sum()) - 0.5 * n * math.log(
        2 * math.pi
    )
    inner = np.outer(alpha, alpha) - sla.cho_solve((chol, True), np.eye(n))
    grad = 0.5 * np.array([
        np.sum(inner * (c * corr)),
        np.sum(inner * (c * dcorr_dlogl)),
        w * np.trace(inner),
    ])
    return lml, grad
