"""Gaussian mixture regression (GMM + GMR), the learner of the therapist-taught hip-lift robot.

papers/therapist-taught-gmm-gmr-foot-drop.txt, Sec. II-B: a GMM with ``N_k`` components (the
paper: 9) encodes the demonstrations as the joint density of ξ = [inputs, outputs]
(``ξ = [Δx_p, ẋ_p,u, x_r]``: inputs the patient's state, output the robot's end-effector position);
GMR conditions it on the inputs for the conditional expectation and covariance
(:mod:`learners.mixture`).

>>> g = GMR(n_components=9, seed=0).fit(X, Y)                 # doctest: +SKIP
>>> mean = g.predict(Xq)                         # (m, d_out)                # doctest: +SKIP
>>> mean, cov = g.predict(Xq, return_cov=True)   # cov (m, d_out, d_out)     # doctest: +SKIP
>>> g.priors_, g.means_, g.covariances_          # (k,), (k, D), (k, D, D)   # doctest: +SKIP
>>> g.condition([2], xr).mean()                  # another split of ξ        # doctest: +SKIP

Fitting uses scikit-learn's ``GaussianMixture`` (full covariances, EM). With ``standardize=True``
(default) EM runs on per-dimension standardised ξ and the mixture is mapped back exactly
(``μ = s μ̃ + c``, ``Σ = S Σ̃ S``), so ``reg_covar`` is relative to each dimension's spread; the
fitted mixture (``priors_``, ``means_``, ``covariances_``) is always in the data's physical units
with the input dimensions first.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar, overload

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError, DatasetFormatError
from learners.base import (
    ExampleData,
    Learner,
    Param,
    boolean,
    check_keys,
    integer,
    interval,
    one_of,
    register,
)
from learners.mixture import Conditional, Mixture

__all__ = ["GMR"]

Array = NDArray[np.float64]
_LFD_HOOK = "lfd_frames"


def _as_matrix(a: Any, what: str) -> Array:
    m = np.asarray(a, dtype=np.float64)
    if m.ndim == 1:
        m = m.reshape(-1, 1)
    if m.ndim != 2 or m.shape[0] == 0 or m.shape[1] == 0:
        raise DatasetFormatError(f"GMR: {what} must be a non-empty 2-D array (n, d), got {m.shape}")
    if not np.all(np.isfinite(m)):
        raise DatasetFormatError(f"GMR: {what} has non-finite values; drop those rows before fit")
    return m


def _frames_parts(data: Any) -> tuple[Any, Any, list[str] | None, list[str] | None,
                                      list[str] | None, list[str] | None]:
    """(X, Y, x_names, y_names, x_units, y_units) from a frames object (``.X``/``.Y``)."""
    if hasattr(data, "X") and hasattr(data, "Y"):
        def get(name: str) -> list[str] | None:
            v = getattr(data, name, None)
            return None if v is None else ["1" if e is None else str(e) for e in v]

        return data.X, data.Y, get("x_names"), get("y_names"), get("x_units"), get("y_units")
    if isinstance(data, tuple | list) and len(data) == 2:
        return data[0], data[1], None, None, None, None
    raise DatasetFormatError(
        f"GMR: fit expects fit(X, Y) arrays or fit(frames) with .X and .Y, got "
        f"{type(data).__name__}"
    )


@register
class GMR(Learner):
    """Gaussian mixture regression: ``fit(X, Y)``, ``predict(Xq[, return_cov])``, ``condition``.

    Parameters (keyword-only): ``n_components`` k (paper 9); ``seed`` EM initialisation seed;
    ``reg_covar`` added to the covariance diagonals in EM (standardised units when
    ``standardize``); ``max_iter`` EM iterations at most; ``tol`` EM stop on the lower-bound gain;
    ``n_init`` EM restarts (best kept); ``init_params`` sklearn's initialisation
    ("kmeans" | "k-means++" | "random" | "random_from_data"); ``standardize`` run EM on
    standardised data.

    Fitted attributes: ``priors_`` (k,), ``means_`` (k, D), ``covariances_`` (k, D, D) with
    D = d_in + d_out, inputs first, physical units; ``mixture_``
    (:class:`learners.mixture.Mixture`);
    ``n_features_in_`` d_in; ``n_outputs_`` d_out; ``converged_``, ``n_iter_``, ``lower_bound_``
    (EM, per standardised sample); ``x_names_``, ``y_names_``, ``x_units_``, ``y_units_``;
    ``n_samples_``; ``data_hash_``.
    """

    params: ClassVar[dict[str, Param]] = {
        "n_components": integer(1, doc="number of Gaussian components"),
        "seed": integer(0, 2**32 - 1, doc="EM initialisation seed"),
        "reg_covar": interval(0.0, np.inf, lo_closed=True, doc="covariance regularisation"),
        "max_iter": integer(1, doc="EM iterations at most"),
        "tol": interval(0.0, np.inf, lo_closed=True, doc="EM convergence threshold"),
        "n_init": integer(1, doc="EM restarts"),
        "init_params": one_of("kmeans", "k-means++", "random", "random_from_data"),
        "standardize": boolean(doc="run EM on standardised data"),
    }
    cli_name: ClassVar[str | None] = "gmr"
    data_kind: ClassVar[str] = "frames"
    description: ClassVar[str] = (
        "Gaussian mixture regression (GMM fitted by EM, conditional mean and covariance); with "
        "an [lfd] table: the demonstration frames its problem's lfd_frames hook builds"
    )
    paper: ClassVar[str | None] = "therapist-taught-gmm-gmr-foot-drop.txt"
    _fitted_attrs: ClassVar[tuple[str, ...]] = ("priors_", "means_", "covariances_", "mixture_")

    n_components: int
    seed: int
    reg_covar: float
    max_iter: int
    tol: float
    n_init: int
    init_params: str
    standardize: bool

    def __init__(
        self,
        *,
        n_components: int = 9,
        seed: int = 0,
        reg_covar: float = 1e-6,
        max_iter: int = 100,
        tol: float = 1e-3,
        n_init: int = 1,
        init_params: str = "kmeans",
        standardize: bool = True,
    ) -> None:
        self._set_params(
            n_components=n_components, seed=seed, reg_covar=reg_covar, max_iter=max_iter,
            tol=tol, n_init=n_init, init_params=init_params, standardize=standardize,
        )

    # ------------------------------------------------------------------ fitting
    def fit(self, X: Any, Y: Any = None) -> GMR:
        """Fit the joint mixture of ``[X, Y]``: X (n, d_in), Y (n, d_out) (1-D: one column).

        ``fit(frames)`` with a frames object (``.X``, ``.Y`` and optional ``x_names``,
        ``y_names``, ``x_units``, ``y_units``) is the same with the names kept.
        """
        names: tuple[list[str] | None, ...] = (None, None, None, None)
        if Y is None:
            X, Y, *rest = _frames_parts(X)
            names = tuple(rest)
        x, y = _as_matrix(X, "X"), _as_matrix(Y, "Y")
        if x.shape[0] != y.shape[0]:
            raise DatasetFormatError(
                f"GMR: X has {x.shape[0]} rows but Y has {y.shape[0]}; pass one row per sample"
            )
        n = x.shape[0]
        if n < self.n_components:
            raise DatasetFormatError(
                f"GMR: {n} samples for {self.n_components} components; give at least one sample "
                "per component (more is better) or lower n_components"
            )
        try:
            from sklearn.mixture import GaussianMixture
        except ImportError as err:  # pragma: no cover - sklearn is a core dependency of GMR
            raise ConfigError(
                "GMR needs scikit-learn: pip install 'gaitdata[gmr]'"
            ) from err
        xi = np.hstack([x, y])
        if self.standardize:
            center = xi.mean(axis=0)
            scale = xi.std(axis=0)
            scale = np.where(scale > 0, scale, 1.0)
        else:
            center, scale = np.zeros(xi.shape[1]), np.ones(xi.shape[1])
        gm = GaussianMixture(
            n_components=self.n_components, covariance_type="full", reg_covar=self.reg_covar,
            max_iter=self.max_iter, tol=self.tol, n_init=self.n_init,
            init_params=self.init_params, random_state=self.seed,
        )
        import warnings

        from sklearn.exceptions import ConvergenceWarning
        from threadpoolctl import threadpool_limits

        # EM on (n, D ≤ ~10) data is memory bound: BLAS threads only contend (5× slower measured
        # on 2 shared cores for 225k × 3), so EM runs on one thread.
        with warnings.catch_warnings(record=True) as caught, threadpool_limits(1):
            warnings.simplefilter("always", ConvergenceWarning)
            gm.fit((xi - center) / scale)
        self.converged_ = bool(gm.converged_)
        self.em_warnings_ = [str(w.message) for w in caught]
        self.n_iter_ = int(gm.n_iter_)
        self.lower_bound_ = float(gm.lower_bound_)
        weights = np.asarray(gm.weights_, dtype=np.float64)
        priors = weights / weights.sum()
        means = np.asarray(gm.means_, dtype=np.float64) * scale + center
        covs = np.asarray(gm.covariances_, dtype=np.float64) * np.outer(scale, scale)
        self._set_mixture(priors, means, covs, x.shape[1])
        d_in, d_out = x.shape[1], y.shape[1]
        xn, yn, xu, yu = names
        self.x_names_ = list(xn) if xn else [f"x{j}" for j in range(d_in)]
        self.y_names_ = list(yn) if yn else [f"y{j}" for j in range(d_out)]
        self.x_units_ = list(xu) if xu else ["1"] * d_in
        self.y_units_ = list(yu) if yu else ["1"] * d_out
        self.n_samples_ = n
        h = hashlib.sha256(np.ascontiguousarray(xi, dtype="<f8").tobytes())
        h.update("\x1f".join([*self.x_names_, "|", *self.y_names_]).encode())
        self.data_hash_ = "sha256:" + h.hexdigest()
        return self

    def _set_mixture(self, priors: Array, means: Array, covs: Array, d_in: int) -> None:
        covs = 0.5 * (covs + np.swapaxes(covs, 1, 2))
        self.mixture_ = Mixture(priors, means, covs)
        self.priors_ = self.mixture_.priors
        self.means_ = self.mixture_.means
        self.covariances_ = self.mixture_.covariances
        self.n_features_in_ = d_in
        self.n_outputs_ = means.shape[1] - d_in
        self._inputs = np.arange(d_in, dtype=np.int64)

    # ------------------------------------------------------------------ prediction
    @overload
    def predict(self, x: Any) -> Array: ...
    @overload
    def predict(self, x: Any, return_cov: bool) -> Array | tuple[Array, Array]: ...

    def predict(self, x: Any, return_cov: bool = False) -> Array | tuple[Array, Array]:
        """Conditional expectation E[Y | X = ``x``]: (m, d_in) -> (m, d_out), (d_in,) -> (d_out,).

        With ``return_cov=True``: ``(mean, cov)``, cov (m, d_out, d_out) (or (d_out, d_out)).
        """
        self._check_fitted("predict")
        xa = np.asarray(x, dtype=np.float64)
        d = self.n_features_in_
        if xa.ndim not in (1, 2) or xa.shape[-1] != d:
            raise ConfigError(
                f"GMR: predict expects x of shape ({d},) or (m, {d}), got {xa.shape}"
            )
        if not np.all(np.isfinite(xa)):
            raise ConfigError("GMR: predict got non-finite inputs")
        cond = self.mixture_.condition(self._inputs, xa)
        mean = cond.mean()
        return (mean, cond.covariance()) if return_cov else mean

    def condition(
        self, input_indices: Sequence[int] | NDArray[np.integer[Any]], x: Any
    ) -> Conditional:
        """The conditional mixture of the other dimensions of ξ given ξ[input_indices] = ``x``.

        Indices into the joint vector ξ (inputs first, then outputs); ``.mean()`` and
        ``.covariance()`` give the GMR moments (:class:`learners.mixture.Conditional`).
        """
        self._check_fitted("condition")
        return self.mixture_.condition(input_indices, x)

    # ------------------------------------------------------------------ reports
    def summary(self) -> dict[str, Any]:
        self._check_fitted("summarise")
        return {
            "learner": type(self).__name__,
            "n_components": self.n_components,
            "n_samples": self.n_samples_,
            "inputs": self.x_names_,
            "outputs": self.y_names_,
            "em_converged": self.converged_,
            "em_iterations": self.n_iter_,
            "lower_bound": self.lower_bound_,
            "priors": self.priors_.tolist(),
        }

    def report_lines(self, tag: str = "") -> list[str]:
        self._check_fitted("summarise")
        state = "converged" if self.converged_ else "stopped at max_iter"
        lines = [
            f"{tag + ': ' if tag else ''}GMR: {self.n_components} components on "
            f"{self.n_samples_} samples, "
            f"[{', '.join(self.x_names_)}] -> [{', '.join(self.y_names_)}]",
            f"  EM {state} after {self.n_iter_} iterations, lower bound {self.lower_bound_:.4f}",
            "  priors " + " ".join(f"{p:.3f}" for p in self.priors_),
        ]
        return lines

    # ------------------------------------------------------------------ persistence
    def _fitted_state(self) -> tuple[dict[str, Any], dict[str, NDArray[Any]]]:
        fields = {
            "features": {"state": self.x_names_, "action": self.y_names_},
            "units": {"state": self.x_units_, "action": self.y_units_},
            "normaliser": {"kind": "none", "rule": "the mixture is stored in physical units"},
            "data_hash": self.data_hash_,
            "evaluation": "gmr",
            "n_samples": self.n_samples_,
            "em": {"converged": self.converged_, "n_iter": self.n_iter_,
                   "lower_bound": self.lower_bound_},
        }
        arrays: dict[str, NDArray[Any]] = {
            "priors": self.priors_, "means": self.means_, "covariances": self.covariances_,
        }
        return fields, arrays

    @classmethod
    def _restore(
        cls, config: dict[str, Any], doc: Mapping[str, Any], arrays: Mapping[str, NDArray[Any]]
    ) -> GMR:
        obj = cls(**config)
        x_names = list(doc["features"]["state"])
        obj._set_mixture(
            np.asarray(arrays["priors"], dtype=np.float64),
            np.asarray(arrays["means"], dtype=np.float64),
            np.asarray(arrays["covariances"], dtype=np.float64),
            len(x_names),
        )
        obj.x_names_ = x_names
        obj.y_names_ = list(doc["features"]["action"])
        if len(obj.y_names_) != obj.n_outputs_:
            raise ValueError(f"{len(obj.y_names_)} output names for {obj.n_outputs_} outputs")
        obj.x_units_ = list(doc["units"]["state"])
        obj.y_units_ = list(doc["units"]["action"])
        obj.data_hash_ = str(doc["data_hash"])
        obj.n_samples_ = int(doc["n_samples"])
        em = doc["em"]
        obj.converged_ = bool(em["converged"])
        obj.n_iter_ = int(em["n_iter"])
        obj.lower_bound_ = float(em["lower_bound"])
        obj.em_warnings_ = []
        return obj

    @classmethod
    def from_cli_config(cls, config: Mapping[str, Any], data: Any) -> Learner:
        """``gait fit gmr``: the config's learner parameters (its data tables are read before)."""
        check_keys("gait fit gmr: config", list(config), list(cls.params))
        return cls(**dict(config))

    @classmethod
    def load_cli_data(cls, path: Any, config: dict[str, Any]) -> Any:
        """``gait fit gmr DATASET`` with an ``[lfd]`` table (popped from ``config``): the
        demonstration frames that the problem named by its ``problem`` key builds from the dataset
        (the system's ``lfd_frames`` hook, :func:`gaitdata.registry.hook`, called with the path and
        the table's other keys; e.g. hip-lift's time-normalised cycles ξ = [Δx_p, ẋ_p,u, x_r]).
        Without ``problem``: the one installed problem that has the hook (an error when there are
        several). Without ``[lfd]``: ``None`` (the generic ``[frames]`` loader runs)."""
        lfd = config.pop("lfd", None)
        if lfd is None:
            return None
        if not isinstance(lfd, Mapping):
            raise ConfigError("gait fit gmr: [lfd] must be a table of keys")
        from gaitdata.registry import hook, names

        table = dict(lfd)
        offered = sorted(n.rsplit(".", 1)[0] for n in names("hooks")
                         if n.endswith(f".{_LFD_HOOK}"))
        problem = table.pop("problem", offered[0] if len(offered) == 1 else None)
        build = hook(problem, _LFD_HOOK) if isinstance(problem, str) else None
        if build is None:
            raise ConfigError(
                f"gait fit gmr: [lfd] problem = {problem!r}: expected the name of a problem that "
                f"builds demonstration frames (a {_LFD_HOOK!r} hook): "
                f"{', '.join(offered) or 'none installed'}"
            )
        return build(path, table)

    @classmethod
    def example_data(cls, seed: int = 0) -> ExampleData:
        """300 noisy frames on a circle (X 2 -> Y 2), 9 states, 4 components."""
        rng = np.random.default_rng(seed)
        t = rng.uniform(0.0, 2.0 * np.pi, 300)
        x = np.column_stack([np.sin(t), np.cos(t)]) + 0.02 * rng.normal(size=(300, 2))
        y = np.column_stack([np.sin(2.0 * t), np.cos(t) ** 2]) + 0.02 * rng.normal(size=(300, 2))
        states = np.random.default_rng(seed + 7).uniform(-1, 1, (9, 2))
        return ExampleData((x, y), states, {"n_components": 4, "seed": 0})
