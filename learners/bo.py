"""``BayesianOptimizer``: ask/tell Bayesian optimisation of trial parameters (GP + PI/EI/LCB).

The paper's adaptive assist-as-needed loop (papers/bayesian-optimization-aan-upper-limb.txt,
sec. 2.5): ``n_initial`` quasi-random trials (the paper: 6 "pseudo-random" stiffness values — here
a scrambled Sobol design, seeded, so the first trials cover the range evenly), then each next
point maximises an acquisition on the posterior of a :class:`learners.GaussianProcess` (eq. 12–17,
RBF + noise, refitted after every trial):

- ``"pi"`` — probability of improvement (eq. 18–19), for minimisation
  α(x) = Φ((f* − μ(x) − ξ) / σ(x)), with the incumbent f* chosen by ``incumbent``:
  ``"observed"`` the best noisy observation (the paper's J_max|D), or ``"posterior_mean"`` the
  best posterior mean at the observed points (the noise-free estimate of the same);
- ``"ei"`` — expected improvement (f* − μ − ξ)Φ(z) + σφ(z), z = (f* − μ − ξ)/σ;
- ``"lcb"`` — lower confidence bound μ − κσ (minimised).

ξ (``xi``) is in the outcome's unit (the paper sets 0). Measured (bench/bench_bo.py, 100 unseen
noisy objectives): with ξ = 0 the "posterior_mean" incumbent gets stuck on a decoy optimum in 25 %
of runs against 8 % for "observed" (the default, the paper's rule); ξ = 0.05 brings them to 10 %
and 6 %. With ``maximize=True`` the outcome is negated inside, so "best" means largest.
:meth:`recommend` returns the GP posterior mean's optimum inside the bounds (``kind="observed"``:
the best observed point).

Acquisition and posterior mean are maximised on a dense set of candidates: for one parameter a
2001-point grid (spacing 0.00045 on the paper's range) with a parabolic refinement of the best
point; otherwise 2048 Sobol points refined with bounded L-BFGS-B from the best three.
BLAS is pinned to one thread around the fits (tiny matrices; threads only add contention).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from learners.base import Param, integer, interval, one_of
from learners.gp import GaussianProcess
from learners.optimize import AskTellOptimizer, register_optimizer
from learners.plots import PosteriorPanel

__all__ = ["BayesianOptimizer", "initial_design", "posterior_panel"]


def initial_design(bounds: NDArray[np.float64], n: int, seed: int) -> NDArray[np.float64]:
    """``n`` scrambled-Sobol points inside ``bounds`` (d, 2), shape (n, d); seeded."""
    from scipy.stats import qmc

    d = bounds.shape[0]
    m = max(1, math.ceil(math.log2(max(n, 1))))
    u = qmc.Sobol(d=d, scramble=True, seed=seed).random_base2(m)[:n]
    out: NDArray[np.float64] = bounds[:, 0] + u * (bounds[:, 1] - bounds[:, 0])
    return out


_CONTROLLER: list[Any] = []


def _single_thread() -> Any:
    """A context pinning BLAS to one thread (the library scan is done once per process)."""
    try:
        from threadpoolctl import ThreadpoolController
    except ImportError:  # pragma: no cover - a scikit-learn dependency
        import contextlib

        return contextlib.nullcontext()
    if not _CONTROLLER:
        _CONTROLLER.append(ThreadpoolController())
    return _CONTROLLER[0].limit(limits=1)


@register_optimizer("bo")
class BayesianOptimizer(AskTellOptimizer):
    """Bayesian optimisation, ask/tell; see the module docstring."""

    params: ClassVar[dict[str, Param]] = {
        **AskTellOptimizer.params,
        "n_initial": integer(1, 10_000, doc="quasi-random trials before the GP takes over"),
        "acquisition": one_of("pi", "ei", "lcb"),
        "xi": interval(0.0, math.inf, lo_closed=True, doc="PI/EI margin ξ, outcome unit"),
        "incumbent": one_of("observed", "posterior_mean", doc="f* of PI/EI"),
        "kappa": interval(0.0, math.inf, lo_closed=True, doc="LCB weight κ"),
        "kernel": one_of("rbf", "matern52"),
        "n_restarts": integer(0, 1000, doc="extra marginal-likelihood L-BFGS-B starts"),
        "min_length_scale": interval(1e-4, 1.0, lo_closed=True, hi_closed=True,
                                     doc="GP length-scale lower bound, × box width"),
        "seed": integer(0, 2**32 - 1),
    }

    n_initial: int
    acquisition: str
    xi: float
    incumbent: str
    kappa: float
    kernel: str
    n_restarts: int
    min_length_scale: float
    seed: int

    def __init__(
        self,
        *,
        bounds: Any,
        n_initial: int = 6,
        acquisition: str = "pi",
        xi: float = 0.0,
        incumbent: str = "observed",
        kappa: float = 1.96,
        kernel: str = "rbf",
        n_restarts: int = 0,
        min_length_scale: float = 0.05,
        seed: int = 0,
        maximize: bool = False,
    ) -> None:
        super().__init__(
            bounds=bounds, maximize=maximize, n_initial=n_initial, acquisition=acquisition,
            xi=xi, incumbent=incumbent, kappa=kappa, kernel=kernel, n_restarts=n_restarts,
            min_length_scale=min_length_scale, seed=seed,
        )
        self._gp_cache: tuple[int, GaussianProcess] | None = None

    # -- the surrogate
    def model(self) -> GaussianProcess:
        """The GP fitted to the trials so far (cached until the next ``tell``); needs 2 trials."""
        n = self.n_trials
        if self._gp_cache is not None and self._gp_cache[0] == n:
            return self._gp_cache[1]
        gp = GaussianProcess(
            kernel=self.kernel, n_restarts=self.n_restarts, bounds=self.bounds,
            min_length_scale=self.min_length_scale,
            seed=(self.seed * 1_000_003 + n) % 2**32,
        )
        with _single_thread():
            gp.fit((self.X, self._loss()))
        self._gp_cache = (n, gp)
        return gp

    def tell(self, x: Any, y: float) -> None:
        super().tell(x, y)
        self._gp_cache = None

    def _incumbent(self, gp: GaussianProcess) -> float:
        if self.incumbent == "observed":
            return float(np.min(self._loss()))
        mu = gp.predict(self.X)
        return float(np.min(mu))

    def acquisition_values(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """The acquisition at points ``x`` (m, d), to be maximised, (m,)."""
        from scipy.special import ndtr

        gp = self.model()
        mu, sd = gp.predict(x, return_std=True)
        mu, sd = mu[:, 0], np.maximum(sd[:, 0], 1e-12)
        if self.acquisition == "lcb":
            out: NDArray[np.float64] = -(mu - self.kappa * sd)
            return out
        imp = self._incumbent(gp) - mu - self.xi
        z = imp / sd
        if self.acquisition == "pi":
            return np.asarray(ndtr(z), dtype=np.float64)
        pdf = np.exp(-0.5 * z * z) / math.sqrt(2.0 * math.pi)
        return np.asarray(imp * ndtr(z) + sd * pdf, dtype=np.float64)

    def posterior_loss(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """GP posterior mean of the loss (the outcome, negated when maximising) at (m, d)."""
        out: NDArray[np.float64] = self.model().predict(x)[:, 0]
        return out

    def _candidates(self) -> NDArray[np.float64]:
        if self.dim == 1:
            return np.linspace(self.bounds[0, 0], self.bounds[0, 1], 2001).reshape(-1, 1)
        return initial_design(self.bounds, 2048, self.seed + 1)

    def _argmax(self, f: Any) -> NDArray[np.float64]:
        """Maximise ``f`` ((m, d) -> (m,)) inside the bounds.

        One parameter: the best of a 2001-point grid, refined by the vertex of the parabola
        through it and its neighbours (no further evaluations). More: the best of 2048 Sobol
        points, refined by bounded L-BFGS-B from the best three.
        """
        cand = self._candidates()
        vals = f(cand)
        if self.dim == 1:
            return _parabolic_peak(cand[:, 0], vals)
        from scipy.optimize import minimize

        order = np.argsort(-vals, kind="stable")[:3]
        best_x, best_v = cand[order[0]].copy(), float(vals[order[0]])
        span = self.bounds[:, 1] - self.bounds[:, 0]
        for k in order:
            r = minimize(
                lambda z: -float(f(z.reshape(1, -1))[0]), cand[k], method="L-BFGS-B",
                bounds=self.bounds, options={"eps": 1e-7 * float(span.min()), "maxiter": 50},
            )
            if np.all(np.isfinite(r.x)) and -float(r.fun) > best_v:
                best_x, best_v = np.asarray(r.x, dtype=np.float64), -float(r.fun)
        out: NDArray[np.float64] = np.clip(best_x, self.bounds[:, 0], self.bounds[:, 1])
        return out

    # -- ask / recommend
    def ask(self) -> NDArray[np.float64]:
        """The next point: the initial design while ``n_trials < n_initial``, then the
        acquisition's maximum inside the bounds. (d,) SI."""
        n = self.n_trials
        n_design = max(self.n_initial, 2)  # a GP needs two trials
        if n < n_design:
            out: NDArray[np.float64] = initial_design(self.bounds, n_design, self.seed)[n]
            return out
        with _single_thread():
            return self._argmax(self._acquisition_tie_broken)

    def _acquisition_tie_broken(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """The acquisition, with exact ties (PI underflowing to 0 everywhere when the best noisy
        observation lies far above a flat posterior, or saturating at 1) broken towards the
        candidate farthest from every trial so far — without it a flat acquisition would send
        the next trial to the first candidate, the lower bound."""
        a = self.acquisition_values(x)
        top = float(a.max())
        ties = a >= top - 1e-12 * max(1.0, abs(top))
        if int(ties.sum()) <= 1:
            return a
        span = self.bounds[:, 1] - self.bounds[:, 0]
        z, obs = x / span, self.X / span
        gap = np.sqrt(((z[:, None, :] - obs[None, :, :]) ** 2).sum(-1)).min(axis=1)
        out: NDArray[np.float64] = a + 1e-9 * max(1.0, abs(top)) * ties * gap
        return out

    def _recommend_model(self) -> NDArray[np.float64]:
        if self.n_trials < 2:
            return self.recommend(kind="observed")
        with _single_thread():
            return self._argmax(lambda x: -self.posterior_loss(x))


def _parabolic_peak(grid: NDArray[np.float64], vals: NDArray[np.float64]) -> NDArray[np.float64]:
    """The maximiser on an even 1-D ``grid``: the best point, moved to the vertex of the parabola
    through it and its two neighbours when that is a maximum within half a grid step. (1,)."""
    j = int(np.argmax(vals))
    x = float(grid[j])
    if 0 < j < grid.size - 1:
        a, b, c = (float(v) for v in vals[j - 1 : j + 2])
        denom = a - 2.0 * b + c
        if np.isfinite(denom) and denom < 0:
            shift = 0.5 * (a - c) / denom
            if abs(shift) <= 0.5:
                x += shift * float(grid[1] - grid[0])
    return np.array([x])


def posterior_panel(
    opt: BayesianOptimizer, *, title: str, true_opt: float | None = None, n_grid: int = 400
) -> PosteriorPanel:
    """The GP posterior of the *outcome* (sign restored when maximising) and the acquisition over
    a grid of the one parameter, the trials, the next suggestion and the recommendation."""
    if opt.dim != 1 or opt.n_trials < 2:
        raise ConfigError(
            f"posterior plot: needs one parameter and at least two trials, got {opt.dim} "
            f"parameter(s) and {opt.n_trials} trial(s)"
        )
    grid = np.linspace(opt.bounds[0, 0], opt.bounds[0, 1], n_grid)
    mu, sd = opt.model().predict(grid.reshape(-1, 1), return_std=True)
    sign = -1.0 if opt.maximize else 1.0
    n_design = max(opt.n_initial, 2)
    acq = opt.acquisition_values(grid.reshape(-1, 1)) if opt.n_trials >= n_design else None
    return PosteriorPanel(
        title=title, grid=grid, mean=sign * mu[:, 0], std=sd[:, 0], x_obs=opt.X[:, 0],
        y_obs=opt.y, acquisition=acq, acquisition_name=f"acquisition ({opt.acquisition})",
        next_x=float(opt.ask()[0]), recommended=float(opt.recommend()[0]), true_opt=true_opt,
    )
