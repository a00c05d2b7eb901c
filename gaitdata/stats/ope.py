"""Off-policy evaluation of a policy's expected discounted cost from logged episodes.

The estimand (per episode, from its logged initial state, over its logged horizon ``H``)::

    J(π) = E_π [ Σ_{t=0}^{H−1} γ^t c_t ]

FQE estimates the stationary value (``H = ∞``, as d3rlpy's FQE); the two agree up to ``γ^H`` times
the value, reported as ``gamma_pow_horizon``: choose γ with it small.

Three estimators (Voloshin et al. 2021 review the family):

- **FQE**, fitted-Q evaluation (Le, Voloshin & Yue 2019, Alg. 3):
  ``Q_{k+1} = argmin_Q Σ (Q(s_t, a_t) − c_t − γ E_{a'~π(s_{t+1})} Q_k(s_{t+1}, a'))²``
  over the logged transitions, here with a linear function class ``Q(s, a) = φ(s, a)ᵀ w`` and a
  ridge penalty (``ridge`` per frame), so every iteration is one weighted least-squares solve,
  ``w ← M c + γ M Φ̄' w``; its fixed point is solved for directly (LSTD-Q), and the spectral
  radius of ``γ M Φ̄'`` is reported (below 1: the FQE iteration contracts to it; above, the
  iteration would diverge — the estimate is then not to be trusted).
  ``J_FQE = mean_i E_{a~π(s_{i,0})} Q(s_{i,0}, a)``: a stationary (infinite-horizon) value, equal
  to the horizon-``H`` estimand up to ``γ^H`` times the value (choose γ with ``γ^H`` small).
  Expectations over the target's actions: exact for a tabular target, else the mean over
  ``n_samples`` seeded draws. Features: ``"poly2"`` (1, z, z_i z_j of the
  standardised ``z = [s, a]``) or ``"onehot"`` (tabular: integer state and action indices; the
  fixed point is then the certainty-equivalent value of the empirical MDP, exact on a complete
  deterministic model).
- **PDIS**, per-decision importance sampling (Precup, Sutton & Singh 2000):
  ``J = mean_i Σ_t γ^t w_{i,t} c_{i,t}`` with
  ``w_{i,t} = Π_{t'≤t} π(a_{t'}|s_{t'}) / μ(a_{t'}|s_{t'})``.
- **DR**, doubly robust (Jiang & Li 2016, eq. 6; Thomas & Brunskill 2016):
  ``J = mean_i Σ_t γ^t [ w_{i,t} (c_{i,t} − Q̂(s_t, a_t)) + w_{i,t−1} V̂(s_t) ]``, ``w_{i,−1} = 1``,
  ``V̂(s) = E_{a~π(s)} Q̂(s, a)`` from the FQE fit.
- Named variants **WPDIS** / **WDR**: the same with self-normalised per-decision weights
  ``w_{i,t} / mean_j w_{j,t}`` (Precup et al. 2000's weighted IS; Thomas & Brunskill 2016's WDR):
  biased for finite data, consistent, with far smaller variance when the weights are heavy-tailed.

IS and DR need the logging policy μ: known (its log-density per logged action) or estimated
(:func:`estimate_behaviour`: a linear-Gaussian ``a | s`` fitted by least squares, or the empirical
action frequencies per state for tabular data), and a stochastic target (a Gaussian width, or a
probability table). Intervals: percentile bootstrap over episodes (every replicate refits FQE).

Support overlap (:attr:`OPEResult.overlap`): the share of the target's actions at the logged
states that the logging policy would produce at least as readily as its own rarest 0.5 % logged
actions (log μ(a|s) ≥ the 0.5 % quantile of log μ(a_t|s_t)); below ``min_overlap`` the data do not
cover the policy and :func:`evaluate_policy` raises :class:`~gaitdata.errors.CoverageError`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError, CoverageError
from gaitdata.stats.intervals import Interval

__all__ = [
    "GaussianPolicy",
    "OPEResult",
    "Policy",
    "TabularPolicy",
    "Transitions",
    "estimate_behaviour",
    "evaluate_policy",
    "fqe",
]

Array = NDArray[np.float64]
_LOG_2PI = math.log(2 * math.pi)


class Policy(Protocol):
    """A stochastic (or deterministic) per-frame policy."""

    @property
    def deterministic(self) -> bool:
        """No randomness: ``sample`` returns the one action."""
        ...

    def sample(self, obs: Array, rng: np.random.Generator, k: int) -> Array:
        """``k`` actions per state: (k, N, n_action)."""
        ...

    def log_prob(self, obs: Array, act: Array) -> Array:
        """log π(a | s) per row (N,)."""
        ...


@dataclass
class GaussianPolicy:
    """``a ~ N(mean(s), diag(std²))``, optionally clipped to ``[low, high]`` when sampled
    (the density stays the Gaussian's). ``std`` 0: deterministic (``mean(s)``)."""

    mean: Callable[[Array], Array]
    std: Array | float
    low: Array | float | None = None
    high: Array | float | None = None

    @property
    def deterministic(self) -> bool:
        return bool(np.all(np.asarray(self.std) == 0))

    def sample(self, obs: Array, rng: np.random.Generator, k: int) -> Array:
        mu = np.asarray(self.mean(obs), dtype=np.float64).reshape(len(obs), -1)
        eps = rng.standard_normal((k, *mu.shape))
        a = mu[None] + eps * np.asarray(self.std, dtype=np.float64)
        if self.low is not None or self.high is not None:
            a = np.clip(a, self.low, self.high)
        return np.asarray(a, dtype=np.float64)

    def log_prob(self, obs: Array, act: Array) -> Array:
        if self.deterministic:
            raise ConfigError(
                "log_prob of a deterministic policy: importance sampling needs a stochastic "
                "target (give it a width, e.g. --target-std)"
            )
        mu = np.asarray(self.mean(obs), dtype=np.float64).reshape(len(obs), -1)
        a = np.asarray(act, dtype=np.float64).reshape(mu.shape)
        sd = np.broadcast_to(np.asarray(self.std, dtype=np.float64), mu.shape)
        z = (a - mu) / sd
        return np.asarray(-0.5 * (z * z + _LOG_2PI).sum(axis=1) - np.log(sd).sum(axis=1))


@dataclass
class TabularPolicy:
    """``π(a | s) = probs[s, a]`` for integer states and actions (column 0 of obs / act)."""

    probs: Array

    def __post_init__(self) -> None:
        self.probs = np.asarray(self.probs, dtype=np.float64)
        if self.probs.ndim != 2 or not np.allclose(self.probs.sum(axis=1), 1.0):
            raise ConfigError(
                "TabularPolicy: probs must be (n_states, n_actions) with rows summing to 1"
            )

    @property
    def deterministic(self) -> bool:
        return bool(np.all(self.probs.max(axis=1) == 1.0))

    def sample(self, obs: Array, rng: np.random.Generator, k: int) -> Array:
        s = np.asarray(obs).reshape(len(obs), -1)[:, 0].astype(np.int64)
        cum = np.cumsum(self.probs[s], axis=1)  # (N, n_a)
        u = rng.random((k, len(s), 1))
        a = (u > cum[None]).sum(axis=2)
        out: Array = np.minimum(a, self.probs.shape[1] - 1).astype(np.float64)[..., None]
        return out

    def log_prob(self, obs: Array, act: Array) -> Array:
        s = np.asarray(obs).reshape(len(obs), -1)[:, 0].astype(np.int64)
        a = np.asarray(act).reshape(len(act), -1)[:, 0].astype(np.int64)
        with np.errstate(divide="ignore"):
            out: Array = np.log(self.probs[s, a])
        return out


@dataclass
class Transitions:
    """Logged frames in episode order: ``obs`` (N, n_state), ``act`` (N, n_action), ``cost`` (N,)
    (the cost of acting ``act`` in ``obs``), ``episode`` (N,) int (contiguous blocks), ``done``
    (N,) bool (``True``: the episode ended in a terminal state after this frame; a last frame
    without ``done`` is a truncation, its successor unknown), ``behaviour_log_prob`` (N,) or None:
    log μ(a_t | s_t) of the logging policy when known."""

    obs: Array
    act: Array
    cost: Array
    episode: NDArray[np.int64]
    done: NDArray[np.bool_] | None = None
    behaviour_log_prob: Array | None = None

    def __post_init__(self) -> None:
        self.obs = np.asarray(self.obs, dtype=np.float64)
        if self.obs.ndim == 1:
            self.obs = self.obs[:, None]
        self.act = np.asarray(self.act, dtype=np.float64)
        if self.act.ndim == 1:
            self.act = self.act[:, None]
        self.cost = np.asarray(self.cost, dtype=np.float64).reshape(-1)
        self.episode = np.asarray(self.episode).reshape(-1).astype(np.int64)
        n = len(self.obs)
        self.done = (np.zeros(n, dtype=bool) if self.done is None
                     else np.asarray(self.done, dtype=bool).reshape(-1))
        problems = []
        for name in ("act", "cost", "episode", "done"):
            if len(getattr(self, name)) != n:
                problems.append(f"{name} has {len(getattr(self, name))} rows, obs has {n}")
        if self.behaviour_log_prob is not None:
            self.behaviour_log_prob = np.asarray(self.behaviour_log_prob,
                                                 dtype=np.float64).reshape(-1)
            if len(self.behaviour_log_prob) != n:
                problems.append("behaviour_log_prob must have one value per frame")
        if n == 0:
            problems.append("no frames")
        if not problems:
            if not (np.all(np.isfinite(self.obs)) and np.all(np.isfinite(self.act))
                    and np.all(np.isfinite(self.cost))):
                problems.append("obs, act and cost must be finite")
            change = np.flatnonzero(np.diff(self.episode) != 0) + 1
            if len(np.unique(self.episode)) != len(change) + 1:
                problems.append("every episode's frames must be one contiguous block, in order")
        if problems:
            raise ConfigError([f"Transitions: {p}" for p in problems])

    @property
    def starts(self) -> NDArray[np.int64]:
        """Index of every episode's first frame (E,)."""
        change = np.flatnonzero(np.diff(self.episode) != 0) + 1
        return np.concatenate([[0], change]).astype(np.int64)

    @property
    def n_episodes(self) -> int:
        return len(self.starts)

    def step_index(self) -> NDArray[np.int64]:
        """t within the episode per frame (N,)."""
        idx = np.arange(len(self.obs))
        start_of = np.repeat(self.starts, np.diff(np.append(self.starts, len(self.obs))))
        return (idx - start_of).astype(np.int64)

    def episode_of(self) -> NDArray[np.int64]:
        """0-based episode number per frame (N,)."""
        lens = np.diff(np.append(self.starts, len(self.obs)))
        return np.repeat(np.arange(len(lens)), lens).astype(np.int64)


# ------------------------------------------------------------------------------------- features


@dataclass
class _Features:
    kind: str
    mean: Array
    scale: Array
    n_states: int = 0
    n_actions: int = 0

    @property
    def size(self) -> int:
        if self.kind == "onehot":
            return self.n_states * self.n_actions
        d = len(self.mean)
        return 1 + d + d * (d + 1) // 2

    def __call__(self, obs: Array, act: Array) -> Array:
        """φ(s, a): (..., size) for obs (..., n_state) and act (..., n_action)."""
        if self.kind == "onehot":
            s = obs[..., 0].astype(np.int64)
            a = act[..., 0].astype(np.int64)
            out = np.zeros((*s.shape, self.size))
            np.put_along_axis(out, (s * self.n_actions + a)[..., None], 1.0, axis=-1)
            return out
        obs_b, _ = np.broadcast_arrays(obs[..., :1], act[..., :1])
        shape = obs_b.shape[:-1]
        z = np.concatenate(
            [np.broadcast_to(obs, (*shape, obs.shape[-1])),
             np.broadcast_to(act, (*shape, act.shape[-1]))], axis=-1
        )
        z = (z - self.mean) / self.scale
        iu = np.triu_indices(z.shape[-1])
        quad = (z[..., :, None] * z[..., None, :])[..., iu[0], iu[1]]
        return np.concatenate([np.ones((*shape, 1)), z, quad], axis=-1)


def _features(data: Transitions, kind: str, n_states: int | None,
              n_actions: int | None) -> _Features:
    if kind == "onehot":
        ns = int(n_states if n_states is not None else data.obs[:, 0].max() + 1)
        na = int(n_actions if n_actions is not None else data.act[:, 0].max() + 1)
        return _Features("onehot", np.zeros(0), np.ones(0), ns, na)
    if kind != "poly2":
        raise ConfigError(f"FQE features {kind!r}: expected poly2 or onehot")
    z = np.concatenate([data.obs, data.act], axis=1)
    sd = z.std(axis=0)
    return _Features("poly2", z.mean(axis=0), np.where(sd > 0, sd, 1.0))


# ------------------------------------------------------------------------------------- the fit


@dataclass
class _Prepared:
    """Everything the estimators need that does not depend on the bootstrap replicate."""

    phi: Array  # (N, p) φ(s_t, a_t)
    phi_next: Array  # (N, p) E_π φ(s_{t+1}, a') (0 after a terminal frame)
    phi_pi: Array  # (N, p) E_π φ(s_t, a)
    has_next: NDArray[np.bool_]  # (N,) the frame's successor is known (or it is terminal)
    ep: NDArray[np.int64]  # (N,) episode number
    t: NDArray[np.int64]  # (N,)
    cost: Array
    log_rho: Array | None  # (N,) log π/μ per frame, None without IS
    n_ep: int


def _prepare(data: Transitions, target: Policy, behaviour: Policy | None, feats: _Features,
             n_samples: int, rng: np.random.Generator) -> _Prepared:
    n = len(data.obs)
    ep = data.episode_of()
    t = data.step_index()
    last = np.append(ep[1:] != ep[:-1], True)
    done = np.asarray(data.done, dtype=bool)
    has_next = ~last | done
    nxt = np.minimum(np.arange(n) + 1, n - 1)
    if isinstance(target, TabularPolicy) and feats.kind == "onehot":  # exact expectation
        s = data.obs[:, 0].astype(np.int64)
        phi_pi = np.zeros((n, feats.size))
        cols = s[:, None] * feats.n_actions + np.arange(feats.n_actions)[None, :]
        np.put_along_axis(phi_pi, cols, target.probs[s], axis=1)
    else:
        k = 1 if target.deterministic else n_samples
        a_pi = target.sample(data.obs, rng, k)  # (k, N, m)
        phi_pi = feats(np.broadcast_to(data.obs, (k, *data.obs.shape)), a_pi).mean(axis=0)
    phi_next = phi_pi[nxt] * (~done & ~last)[:, None]
    log_rho = None
    if not target.deterministic and (behaviour is not None or data.behaviour_log_prob is not None):
        lb = (data.behaviour_log_prob if data.behaviour_log_prob is not None
              else behaviour.log_prob(data.obs, data.act))  # type: ignore[union-attr]
        log_rho = target.log_prob(data.obs, data.act) - lb
    return _Prepared(feats(data.obs, data.act), phi_next, phi_pi, has_next, ep, t,
                     data.cost, log_rho, int(ep.max()) + 1)


def _fit(prep: _Prepared, weights: Array, gamma: float, ridge: float) -> tuple[Array, float]:
    """FQE with per-frame weights (bootstrap counts): the fixed point ``w`` of the iteration
    ``w ← M c + γ M Φ̄' w`` (``M`` the ridge least-squares operator), solved directly, and the
    spectral radius of ``γ M Φ̄'`` (below 1: the FQE iteration contracts to that point)."""
    wt = weights * prep.has_next
    a = prep.phi.T @ (prep.phi * wt[:, None])
    p = a.shape[0]
    m = np.linalg.solve(a + ridge * max(float(wt.sum()), 1.0) * np.eye(p),
                        (prep.phi * wt[:, None]).T)  # (p, N)
    mc = m @ prep.cost
    mn = gamma * (m @ prep.phi_next)  # (p, p)
    w: Array
    try:
        w = np.asarray(np.linalg.solve(np.eye(p) - mn, mc), dtype=np.float64)
    except np.linalg.LinAlgError:
        w = np.asarray(np.linalg.lstsq(np.eye(p) - mn, mc, rcond=None)[0], dtype=np.float64)
    return w, float(np.max(np.abs(np.linalg.eigvals(mn))))


def _estimates(prep: _Prepared, w: Array, gamma: float,
               ep_weight: Array) -> tuple[float, float, float, float, float]:
    """(FQE, PDIS, DR, WPDIS, WDR) as means over episodes weighted by ``ep_weight`` (E,)."""
    first = prep.t == 0
    v_pi = prep.phi_pi @ w
    fqe_ep = np.zeros(prep.n_ep)
    fqe_ep[prep.ep[first]] = v_pi[first]
    tot = ep_weight.sum()
    fqe_v = float(ep_weight @ fqe_ep / tot)
    nan = float("nan")
    if prep.log_rho is None:
        return fqe_v, nan, nan, nan, nan
    # cumulative log weights per episode (frames are contiguous per episode)
    cs = np.cumsum(prep.log_rho)
    starts = np.flatnonzero(first)
    offset = np.repeat(cs[starts] - prep.log_rho[starts], np.diff(np.append(starts, len(cs))))
    cum = cs - offset
    wt = np.exp(cum)
    wt_prev = np.exp(cum - prep.log_rho)
    disc = gamma ** prep.t
    q = prep.phi @ w
    pdis_ep = np.bincount(prep.ep, disc * wt * prep.cost, minlength=prep.n_ep)
    dr_ep = np.bincount(prep.ep, disc * (wt * (prep.cost - q) + wt_prev * v_pi),
                        minlength=prep.n_ep)
    # self-normalised per-decision weights: w_{i,t} over their (episode-weighted) mean at step t
    fw = ep_weight[prep.ep]
    n_t = int(prep.t.max()) + 1
    mean_t = np.bincount(prep.t, fw * wt, minlength=n_t) / np.maximum(
        np.bincount(prep.t, fw, minlength=n_t), 1e-300)
    mean_prev = np.append(1.0, mean_t[:-1])
    nt = wt / np.maximum(mean_t[prep.t], 1e-300)
    nt_prev = wt_prev / np.maximum(mean_prev[prep.t], 1e-300)
    wpdis_ep = np.bincount(prep.ep, disc * nt * prep.cost, minlength=prep.n_ep)
    wdr_ep = np.bincount(prep.ep, disc * (nt * (prep.cost - q) + nt_prev * v_pi),
                         minlength=prep.n_ep)
    return (fqe_v, float(ep_weight @ pdis_ep / tot), float(ep_weight @ dr_ep / tot),
            float(ep_weight @ wpdis_ep / tot), float(ep_weight @ wdr_ep / tot))


@dataclass
class OPEResult:
    """Estimates of J(π) (see the module doc) with bootstrap intervals over episodes; ``pdis`` and
    ``dr`` are None without a logging policy or with a deterministic target. ``overlap``: the
    support overlap; ``ess_fraction``: the effective sample size of the episodes' final
    importance weights over the number of episodes (None without IS)."""

    fqe: Interval
    pdis: Interval | None
    dr: Interval | None
    overlap: float
    ess_fraction: float | None
    n_episodes: int
    n_frames: int
    gamma: float
    features: str
    contraction: float
    behaviour: str
    wpdis: Interval | None = None
    wdr: Interval | None = None
    details: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "estimand": "expected discounted cost from the logged initial states (FQE: "
                        "stationary, infinite horizon; PDIS / DR: over the logged horizon; equal "
                        "up to gamma**horizon times the value)",
            "fqe": self.fqe.to_dict(),
            "pdis": None if self.pdis is None else self.pdis.to_dict(),
            "dr": None if self.dr is None else self.dr.to_dict(),
            "wpdis": None if self.wpdis is None else self.wpdis.to_dict(),
            "wdr": None if self.wdr is None else self.wdr.to_dict(),
            "support_overlap": self.overlap,
            "ess_fraction": self.ess_fraction,
            "episodes": self.n_episodes,
            "frames": self.n_frames,
            "gamma": self.gamma,
            "features": self.features,
            "fqe_contraction": self.contraction,
            "behaviour_policy": self.behaviour,
            **self.details,
        }


def estimate_behaviour(data: Transitions, kind: str = "poly2",
                       n_actions: int | None = None) -> Policy:
    """The logging policy estimated from the data: empirical action frequencies per state
    (``onehot``), else a linear-Gaussian ``a | s ~ N(A s + b, diag(σ²))`` by least squares."""
    if kind == "onehot":
        s = data.obs[:, 0].astype(np.int64)
        a = data.act[:, 0].astype(np.int64)
        na = int(n_actions if n_actions is not None else a.max() + 1)
        counts = np.zeros((int(s.max()) + 1, na))
        np.add.at(counts, (s, a), 1.0)
        tot = counts.sum(axis=1, keepdims=True)
        probs = np.where(tot > 0, counts / np.maximum(tot, 1), 1.0 / na)
        return TabularPolicy(probs)
    x = np.concatenate([data.obs, np.ones((len(data.obs), 1))], axis=1)
    coef, *_ = np.linalg.lstsq(x, data.act, rcond=None)
    resid = data.act - x @ coef
    sd = np.maximum(resid.std(axis=0), 1e-9)

    def mean(obs: Array) -> Array:
        return np.asarray(np.concatenate([obs, np.ones((len(obs), 1))], axis=1) @ coef)

    return GaussianPolicy(mean, sd)


def fqe(data: Transitions, target: Policy, *, gamma: float, features: str = "poly2",
        n_states: int | None = None, n_actions: int | None = None, ridge: float = 1e-6,
        n_samples: int = 16, seed: int = 0) -> float:
    """The FQE estimate of J(π) alone (no interval)."""
    feats = _features(data, features, n_states, n_actions)
    prep = _prepare(data, target, None, feats, n_samples, np.random.default_rng(seed))
    w, _ = _fit(prep, np.ones(len(data.obs)), gamma, ridge)
    return _estimates(prep, w, gamma, np.ones(prep.n_ep))[0]


def evaluate_policy(
    data: Transitions,
    target: Policy,
    *,
    gamma: float,
    behaviour: Policy | str | None = "estimate",
    features: str = "poly2",
    n_states: int | None = None,
    n_actions: int | None = None,
    ridge: float = 1e-6,
    n_samples: int = 16,
    n_boot: int = 200,
    confidence: float = 0.95,
    seed: int = 0,
    min_overlap: float = 0.9,
) -> OPEResult:
    """FQE, PDIS and DR estimates of J(π) with percentile-bootstrap intervals over episodes.

    ``behaviour``: the logging policy (a :class:`Policy`), ``"estimate"`` (when the data carry no
    ``behaviour_log_prob``: :func:`estimate_behaviour`), or None (FQE only). Seeds: one
    ``default_rng(seed)`` for the target's action samples, ``default_rng(seed + 1)`` for the
    bootstrap. Raises :class:`CoverageError` when the support overlap is below ``min_overlap``."""
    if not 0 < gamma <= 1:
        raise ConfigError(f"gamma must be in (0, 1], got {gamma!r}")
    if not 0 < confidence < 1 or n_boot < 1:
        raise ConfigError("confidence must be in (0, 1) and n_boot at least 1")
    feats = _features(data, features, n_states, n_actions)
    label = "none"
    beh: Policy | None = None
    if data.behaviour_log_prob is not None:
        label = "known (logged log-probabilities)"
    elif isinstance(behaviour, str):
        if behaviour != "estimate":
            raise ConfigError(f"behaviour {behaviour!r}: expected a policy, 'estimate' or None")
        beh = estimate_behaviour(data, features, n_actions)
        label = "estimated (empirical frequencies)" if features == "onehot" else \
            "estimated (linear-Gaussian least squares)"
    elif behaviour is not None:
        beh = behaviour
        label = "known (given)"
    rng = np.random.default_rng(seed)
    overlap = _overlap(data, target, beh, rng, n_samples)
    if overlap < min_overlap:
        raise CoverageError(
            f"off-policy evaluation: the logged actions cover {100 * overlap:.1f} % of the "
            f"policy's actions at the logged states, below the {100 * min_overlap:.0f} % needed "
            "(support overlap); log data nearer this policy, or evaluate it in closed loop"
        )
    prep = _prepare(data, target, beh, feats, n_samples, rng)
    n = len(data.obs)
    w, radius = _fit(prep, np.ones(n), gamma, ridge)
    point = _estimates(prep, w, gamma, np.ones(prep.n_ep))
    boot = np.empty((n_boot, 5))
    brng = np.random.default_rng(seed + 1)
    for b in range(n_boot):
        counts = np.bincount(brng.integers(0, prep.n_ep, prep.n_ep),
                             minlength=prep.n_ep).astype(np.float64)
        wb, _ = _fit(prep, counts[prep.ep], gamma, ridge)
        boot[b] = _estimates(prep, wb, gamma, counts)
    a = 1.0 - confidence
    q = np.quantile(boot, [a / 2, 1 - a / 2], axis=0)

    def iv(j: int, name: str) -> Interval:
        return Interval(point[j], float(q[0, j]), float(q[1, j]), confidence,
                        f"percentile-bootstrap over episodes ({name})")

    has_is = prep.log_rho is not None
    ess = None
    if has_is:
        assert prep.log_rho is not None
        tot_log = np.bincount(prep.ep, prep.log_rho, minlength=prep.n_ep)
        wf = np.exp(tot_log - tot_log.max())
        ess = float(wf.sum() ** 2 / (wf * wf).sum() / prep.n_ep)
    return OPEResult(
        fqe=iv(0, "FQE"),
        pdis=iv(1, "PDIS") if has_is else None,
        dr=iv(2, "DR") if has_is else None,
        wpdis=iv(3, "WPDIS") if has_is else None,
        wdr=iv(4, "WDR") if has_is else None,
        overlap=overlap,
        ess_fraction=ess,
        n_episodes=prep.n_ep,
        n_frames=n,
        gamma=float(gamma),
        features=features,
        contraction=radius,
        behaviour=label,
        details={"gamma_pow_horizon": float(gamma ** int(np.max(data.step_index()) + 1)),
                 "bootstrap_replicates": n_boot, "seed": seed, "ridge": ridge,
                 "target_action_samples": 1 if target.deterministic else n_samples},
    )


def _overlap(data: Transitions, target: Policy, beh: Policy | None, rng: np.random.Generator,
             k: int) -> float:
    """Support overlap (module doc); without any logging policy, the share of the target's
    actions inside the per-dimension range of the logged actions."""
    a_pi = target.sample(data.obs, np.random.default_rng(rng.integers(2**31)), k)
    if beh is None and data.behaviour_log_prob is None:
        lo, hi = data.act.min(axis=0), data.act.max(axis=0)
        return float(np.mean(np.all((a_pi >= lo) & (a_pi <= hi), axis=2)))
    model = beh if beh is not None else estimate_behaviour(data)
    own = model.log_prob(data.obs, data.act)
    own = own[np.isfinite(own)]
    if own.size == 0:
        return 0.0
    floor = float(np.quantile(own, 0.005))
    lp = np.stack([model.log_prob(data.obs, a_pi[j]) for j in range(len(a_pi))])
    return float(np.mean(lp >= floor))
