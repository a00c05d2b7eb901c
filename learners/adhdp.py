"""ADHDP actor–critic assist-as-needed control (papers/rl-aan-gait-training-adhdp.txt, III-C).

Per stride k the state is S(k) = [e_φ, e_p, e_rms] (eq. 5) and the stage cost r(k) (eq. 6). The
*critic* approximates the discounted cost-to-go (eq. 7) as an action-dependent value
Ṽ = Q(S, d̃); the *actor* maps S to d̃ = sigmoid(·) ∈ (0, 1), scaled to the force-field width
d = ρ·d̃ (eq. 13) that the impedance law (eq. 1) uses. One stride gives the tuple
(x = S(k−1), u = d_k the width in force during stride k, cost = r(k), x' = S(k)) and
:meth:`ADHDP.partial_fit` then

1. updates the control goal Ū_c by the three-tier law (eq. 10–11, :class:`learners.tiers.TierLaw`);
2. trains the critic ``critic_iters`` times on E_c = ½δ² (eq. 8) with the TD error
   δ(k) = r(k) + γ Ṽ(k) − Ṽ(k−1) (eq. 9), Ṽ(k−1) = Q(x, u), Ṽ(k) = Q(x', π(x')): semi-gradient
   descent (the target r + γṼ(k) is held fixed within a stride, the usual TD(0) rule);
3. trains the actor ``actor_iters`` times on E_a = ½(Ṽ(k) − Ū_c(k))² (eq. 12) at x', the gradient
   flowing through the critic into the actor's weights (ADHDP: no model of the subject).

Goal timing (``goal_timing``): eq. 10 computes Ū_c(k+1) from the costs up to r(k), and eq. 12
pairs Ṽ(k) with Ū_c(k), the goal computed one stride earlier (from the costs up to r(k−1)). So
the actor of stride k aims at the goal in force *before* step 1 (``"eq12"``, the default); the
first implementation aimed at the goal step 1 had just computed, Ū_c(k+1) (``"updated"``, one
stride ahead of eq. 12; artifacts written before this option existed load with it). ``history_``
records the tier law's output after the stride, Ū_c(k+1), either way (the lag is measured on it).

The paper does not give the network sizes or learning rates (it refers to its ref. [24]); the
defaults here are the classic ADHDP ones of Si & Wang (one hidden tanh layer of 6 units per
network) with learning rates chosen on the ``ankle-aan`` simulator, and all of them are
parameters. γ = 0.2 (the paper), ρ = 20° expressed in rad (d is an angle, SI inside).

Networks are numpy (explicit backpropagation): each is ~30 weights fed one stride at a time, where
a framework's per-call overhead would dominate; numpy keeps the learner dependency-free,
bit-for-bit deterministic for a seed, and its weights are plain arrays for the artifact.

Scaling: the critic sees x / ``x_scale`` and d / ``action_scale`` (4°), and predicts value /
``value_scale``. Why the action needs its own scale (measured): with the critic fed d̃ = d/ρ (the
first version), the exploration moves d̃ by ~±0.04 while the scaled states move by ~±1, so the
critic's ∂Ṽ/∂d — the only path from Ū_c to d in ADHDP — stayed near zero (median 0.01 cost/° over
the demo's strides, against ~1–2 cost/° that a regression of the strides' cost on their exploration
noise gives) and d drifted on noise instead of following Ū_c. Fed d/4°, the critic's slope is
0.8 cost/° (median), and Ṽ holds at Ū_c while Ū_c is within the field's reach. 4° is a typical
width. 1°, 2° and 4° were tried, all three before the floor below existed, and all three learned
the slope (medians 0.8–2.2 cost/°).

Width floor ``d_min`` (1°): d = d_min + (ρ − d_min)·d̃, eq. 13 with the floor added. Below ~1° the
field of eq. 1 is nearly bang-bang (τ_max = 5 N·m across a 1° excess) and the 100 Hz loop
chatters: on ``ankle-aan`` the stride cost at a held d = 0.5° is 24 against 10 at 1° and 30 at
20°. Tier 1's ceiling ζ_1 = 10 lies below the lowest Ṽ the field can give (≈ 1.25 × 10), so the
actor, once its critic works, is driven to the stiff end; without the floor it went into the
chattering zone, whose high cost lowers Ū_c further (eq. 10), the sigmoid saturated and d stayed
at ~0 (|e_p| in P 4.9–5.7° against 4.3° in B). ``d_min = 0`` is the paper's eq. 13 exactly.

Anti-windup ``windup_margin`` (0.5°; 0 = off, the paper's update): conditional integration
(Åström & Hägglund, *Advanced PID Control*, ISA 2006, Sec. 3.5; Åström & Murray, *Feedback
Systems*, 2008, Sec. 10.4). Gradient descent integrates the actor's error E_a into its weights,
and the sigmoid of eq. 13 is a saturating actuator: while Ū_c stays below anything the field can
reach (tier 1's ζ_1 = 10 against a lowest Ṽ ≈ 12.5), every stride pushes the pre-sigmoid output
further out although d is already at its floor, and once Ū_c is back at 20 the way back is slow
because the gradient carries the factor σ(1 − σ) ≈ 0 (measured: d took 20–30 strides to climb
back; lag median 14 strides). The guard holds an actor iteration — no weight changes — when d̃
lies outside the band [d_min + m, ρ − m] mapped to d̃ and the step would move it further out
(a descent step changes the pre-sigmoid output by −lr·go·‖∂o/∂θ‖², so its sign is that of −go);
steps back into the band are the paper's, unchanged. So the pre-activation stops within one
step of the band's edge, and with m = 0.5° (d̃ = 0.026 for ρ − d_min = 19°) σ(1 − σ) there is
~10 % of its peak — the margin was set from that ratio, before measuring. Bounding (clipping)
the pre-activation instead was not used: a hard clip zeroes the gradient outside the band (the
actor would stick), and a straight-through clip keeps integrating outward, which is the windup
itself. Measured on ``gait demo ankle-aan`` (seed 0): lag median 14 → 6 strides, |e_p| in P
2.43° → 2.05°, control unchanged (4.33° → 4.36°); strides with the pre-sigmoid output below −6
17 % → 6 %. Over seeds 0–3 the lag went 14 → 6, 8 → 7, 16.5 → 22, 9.5 → 5 and the time d takes
to climb back after Ū_c regains 20 did not change, so windup is not the main cause of the lag
that remains (README's ankle-aan section has the tables). These numbers were measured with the
actor aiming at Ū_c(k+1) (``goal_timing="updated"``, the timing before eq. 12's became the
default). Why d climbs back slowly (measured, README): not saturation (σ(1 − σ) ≈ 0.07 at the
floor) and not slacking, but a critic that, after the costly strides around a fall of Ū_c, puts
Ṽ = Ū_c = 20 only a degree or two above the floor; eq. 12 drives Ṽ, not d, to Ū_c.

:meth:`ADHDP.fit` learns offline from a :class:`~gaitdata.tuples.TupleSet` with a cost column
(tuples in episode order, the tier law restarted per episode, ``epochs`` passes). A saved artifact
holds the weights, the tier law's state and the stride counter, so learning resumes exactly.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError, DatasetFormatError
from gaitdata.tuples import TupleSet
from learners.base import ExampleData, Invalid, Learner, Param, integer, interval, one_of, register
from learners.exactmath import affine_in_order, libm
from learners.tiers import TierLaw

__all__ = ["ADHDP", "CostTuples", "as_cost_tuples"]

Array = NDArray[np.float64]


def _positive_vector_or_none(doc: str = "") -> Param:
    def check(v: Any) -> Any:
        if v is None:
            return None
        try:
            a = np.asarray(v, dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise Invalid("None or a vector of positive scales") from err
        if a.ndim != 1 or a.size == 0 or not np.all(np.isfinite(a)) or np.any(a <= 0):
            raise Invalid("None or a vector of positive scales")
        return [float(s) for s in a]

    return Param(check, doc)


def _tiers_param(doc: str = "") -> Param:
    keys = ("beta_up", "beta_down", "m_up", "eta_up", "zeta", "m_down", "eta_down", "uc0")

    def check(v: Any) -> Any:
        if v is None:
            return None
        if not isinstance(v, Mapping) or any(k not in keys for k in v):
            raise Invalid(f"None or a mapping with keys from {', '.join(keys)}")
        try:
            TierLaw(**dict(v))
        except ConfigError as err:
            raise Invalid("valid tier-law settings (" + "; ".join(err.problems) + ")") from err
        return {k: (list(x) if isinstance(x, list | tuple) else x) for k, x in v.items()}

    return Param(check, doc)


# ------------------------------------------------------------------------------- data adapter


class CostTuples:
    """Stride tuples with their cost: ``x`` (n, dx), ``u`` (n, 1), ``cost`` (n,), ``x_next``
    (n, dx), ``episode`` (n,), names; the physical (de-normalised) values."""

    def __init__(self, ts: TupleSet, cost: Array) -> None:
        x, u, xn = ts.denormalize() if (ts.x_scale is not None or ts.u_scale is not None
                                        or ts.phase_x_scale or ts.phase_u_scale) else (
            ts.x, ts.u, ts.x_next)
        self.x = np.asarray(x, dtype=np.float64)
        self.u = np.asarray(u, dtype=np.float64)
        self.x_next = np.asarray(xn, dtype=np.float64)
        self.cost = np.asarray(cost, dtype=np.float64).reshape(-1)
        self.episode = np.asarray(ts.episode, dtype=np.int64)
        self.state_names = list(ts.state_names)
        self.action_names = list(ts.action_names)
        self.tuples = ts

    def __len__(self) -> int:
        return int(self.x.shape[0])


def as_cost_tuples(data: Any, who: str, cost: Any = None) -> CostTuples:
    """Stride tuples with a cost from any of: a TupleSet with a ``cost`` column; ``(TupleSet,
    cost)``; a TupleSet plus ``cost=``; arrays ``(x, u, cost, x_next)``.

    :class:`DatasetFormatError` when there is no cost, shapes disagree or values are not finite.
    """
    if isinstance(data, tuple | list) and len(data) == 2 and isinstance(data[0], TupleSet):
        data, cost = data
    if isinstance(data, TupleSet):
        ts = data
        if cost is None:
            cost = getattr(ts, "cost", None)
        if cost is None or np.asarray(cost).size == 0 or np.all(np.isnan(np.asarray(cost))):
            raise DatasetFormatError(
                f"{who}: the tuples have no cost column; ADHDP learns from (x, u, cost, x') — "
                "write tuples with a cost (eq. 6) or pass cost= (n,)"
            )
    elif isinstance(data, tuple | list) and len(data) == 4:
        x, u, c, xn = (np.asarray(a, dtype=np.float64) for a in data)
        x, u, xn = (a.reshape(-1, 1) if a.ndim == 1 else a for a in (x, u, xn))
        ts = TupleSet(x=x, u=u, x_next=xn,
                      state_names=[f"x{j}" for j in range(x.shape[1])],
                      action_names=[f"u{j}" for j in range(u.shape[1])])
        cost = c
    else:
        raise DatasetFormatError(
            f"{who}: fit expects a TupleSet with a cost column, (TupleSet, cost) or arrays "
            f"(x, u, cost, x_next), got {type(data).__name__}"
        )
    out = CostTuples(ts, np.asarray(cost, dtype=np.float64))
    problems = []
    if len(out) == 0:
        problems.append(f"{who}: no tuples to fit")
    if out.cost.shape != (len(out),):
        problems.append(f"{who}: cost has {out.cost.size} values for {len(out)} tuples")
    if out.u.shape[1:] != (1,):
        problems.append(f"{who}: expected one action (the width d), got {out.u.shape[1]}")
    for name, a in (("x", out.x), ("u", out.u), ("cost", out.cost), ("x_next", out.x_next)):
        if a.size and not np.all(np.isfinite(a)):
            problems.append(f"{who}: non-finite values in {name}; drop those strides first")
    if problems:
        raise DatasetFormatError(problems)
    return out


# ------------------------------------------------------------------------------- the networks


def _sigmoid(z: Array | float) -> Any:
    return 1.0 / (1.0 + np.exp(-np.clip(z, -60.0, 60.0)))


@register
class ADHDP(Learner):
    """Action-dependent heuristic dynamic programming with the three-tier control goal.

    Keyword-only parameters: ``gamma`` (0.2), ``rho`` width scale of eq. 13 (20° = 0.349 rad),
    ``d_min`` the width floor (1°; 0 = eq. 13 exactly), ``action_scale`` the critic's width
    input scale (4°), ``windup_margin`` the actor's anti-windup band (0.5°: updates that push d̃
    further out of [d_min + m, ρ − m] are held; 0 = off, the paper's update),
    ``goal_timing`` which goal the actor aims at (``"eq12"``: Ū_c(k) as in eq. 12;
    ``"updated"``: Ū_c(k+1), one stride earlier), ``hidden_critic`` / ``hidden_actor`` hidden
    units, ``lr_critic`` / ``lr_actor`` learning rates, ``critic_iters`` / ``actor_iters``
    updates per stride, ``x_scale`` (dx,) state scales (``None``: max |x| of the first fit
    data, ones online), ``value_scale`` (cost units per
    critic output unit), ``init_scale`` initial weight spread, ``d0`` the initial width (rad) the
    untrained actor outputs, ``tiers`` overrides of :class:`~learners.tiers.TierLaw`, ``epochs``
    offline passes, ``seed``.

    Fitted state: ``critic_`` / ``actor_`` weight dicts, ``x_scale_``, ``tiers_`` (a TierLaw),
    ``n_updates_`` strides learned, ``state_names_``, ``action_names_``, ``history_`` (per stride
    uc, d, value, td_error, tier, capped, held — 1 where the windup guard held the actor; in
    memory only).
    """

    params: ClassVar[dict[str, Param]] = {
        "gamma": interval(0.0, 1.0, hi_closed=False, doc="discount γ of eq. 7"),
        "rho": interval(0.0, math.inf, doc="d = ρ·sigmoid (eq. 13), rad"),
        "hidden_critic": integer(1, 256),
        "hidden_actor": integer(1, 256),
        "lr_critic": interval(0.0, math.inf),
        "lr_actor": interval(0.0, math.inf),
        "critic_iters": integer(1, 10_000),
        "actor_iters": integer(0, 10_000),
        "x_scale": _positive_vector_or_none(),
        "value_scale": interval(0.0, math.inf),
        "action_scale": interval(0.0, math.inf, doc="the critic sees d / action_scale, rad"),
        "init_scale": interval(0.0, math.inf),
        "d0": interval(0.0, math.inf),
        "d_min": interval(0.0, math.inf, lo_closed=True,
                          doc="the narrowest width the actor outputs, rad"),
        "windup_margin": interval(0.0, math.inf, lo_closed=True,
                                  doc="anti-windup band inside [d_min, rho], rad; 0 = off"),
        "tiers": _tiers_param(),
        "goal_timing": one_of("eq12", "updated",
                              doc="the actor aims at Ū_c(k) (eq. 12) or Ū_c(k+1)"),
        "explore": interval(0.0, math.inf, lo_closed=True),
        "epochs": integer(1, 100_000),
        "seed": integer(0),
    }
    cli_name: ClassVar[str | None] = "adhdp"
    data_kind: ClassVar[str] = "tuples"
    description: ClassVar[str] = (
        "ADHDP actor-critic setting a bounded action d = ρ·sigmoid per cycle towards the "
        "three-tier control goal; offline from tuples with a cost, online with partial_fit"
    )
    paper: ClassVar[str | None] = "rl-aan-gait-training-adhdp.txt"
    _fitted_attrs: ClassVar[tuple[str, ...]] = ("critic_", "actor_", "x_scale_", "tiers_")

    gamma: float
    rho: float
    hidden_critic: int
    hidden_actor: int
    lr_critic: float
    lr_actor: float
    critic_iters: int
    actor_iters: int
    x_scale: list[float] | None
    value_scale: float
    action_scale: float
    init_scale: float
    d0: float
    d_min: float
    windup_margin: float
    tiers: dict[str, Any] | None
    goal_timing: str
    explore: float
    epochs: int
    seed: int

    def __init__(
        self,
        *,
        gamma: float = 0.2,
        rho: float = math.radians(20.0),
        hidden_critic: int = 6,
        hidden_actor: int = 6,
        lr_critic: float = 0.1,
        lr_actor: float = 0.1,
        critic_iters: int = 5,
        actor_iters: int = 5,
        x_scale: Any = None,
        value_scale: float = 10.0,
        action_scale: float = math.radians(4.0),
        init_scale: float = 0.3,
        d0: float = math.radians(5.0),
        d_min: float = math.radians(1.0),
        windup_margin: float = math.radians(0.5),
        tiers: Mapping[str, Any] | None = None,
        goal_timing: str = "eq12",
        explore: float = 0.3,
        epochs: int = 1,
        seed: int = 0,
    ) -> None:
        self._set_params(
            gamma=gamma, rho=rho, hidden_critic=hidden_critic, hidden_actor=hidden_actor,
            lr_critic=lr_critic, lr_actor=lr_actor, critic_iters=critic_iters,
            actor_iters=actor_iters, x_scale=x_scale, value_scale=value_scale,
            action_scale=action_scale, init_scale=init_scale, d0=d0, d_min=d_min,
            windup_margin=windup_margin,
            tiers=None if tiers is None else dict(tiers),
            goal_timing=goal_timing, explore=explore, epochs=epochs, seed=seed,
        )
        if not self.d_min < self.d0 < self.rho:
            raise ConfigError(
                f"ADHDP: d0 must be below rho and above d_min (rad): got d_min {self.d_min:g}, "
                f"d0 {self.d0:g}, rho {self.rho:g}")
        if not 2.0 * self.windup_margin < self.rho - self.d_min:
            raise ConfigError(
                f"ADHDP: windup_margin {self.windup_margin:g} rad leaves no band inside "
                f"[d_min, rho] = [{self.d_min:g}, {self.rho:g}] rad; use less than half its width")

    # --------------------------------------------------------------------------- set-up
    def new_tier_law(self) -> TierLaw:
        """A fresh :class:`TierLaw` with this learner's ``tiers`` settings."""
        return TierLaw(**(self.tiers or {}))

    def initialize(
        self,
        state_names: list[str],
        action_name: str = "action",
        x_scale: Any = None,
        *,
        state_units: list[str | None] | None = None,
        action_unit: str | None = None,
    ) -> ADHDP:
        """Seeded initial networks for online learning from scratch (``partial_fit`` calls this
        on first use); ``x_scale`` overrides the configured scales; the units (SI) are recorded
        in the artifact (``None``: not declared). Returns ``self``."""
        dx = len(state_names)
        scale = x_scale if x_scale is not None else self.x_scale
        xs = np.ones(dx) if scale is None else np.asarray(scale, dtype=np.float64).reshape(-1)
        if xs.shape != (dx,):
            raise ConfigError(f"ADHDP: x_scale has {xs.size} entries for {dx} state dimensions")
        rng = np.random.default_rng(self.seed)
        s = self.init_scale
        hc, ha = self.hidden_critic, self.hidden_actor
        self.critic_ = {
            "W1": rng.uniform(-s, s, (hc, dx + 1)), "b1": rng.uniform(-s, s, hc),
            "w2": rng.uniform(-s, s, hc), "b2": np.zeros(1),
        }
        p0 = (self.d0 - self.d_min) / (self.rho - self.d_min)
        self.actor_ = {
            "W1": rng.uniform(-s, s, (ha, dx)), "b1": rng.uniform(-s, s, ha),
            "w2": rng.uniform(-s, s, ha) * 0.1, "b2": np.array([math.log(p0 / (1.0 - p0))]),
        }
        self.x_scale_ = xs
        self.rng_ = np.random.default_rng(np.random.SeedSequence(self.seed).spawn(1)[0])
        self.tiers_ = self.new_tier_law()
        self.n_updates_ = 0
        self.state_names_ = list(state_names)
        self.action_names_ = [action_name]
        if state_units is not None and len(state_units) != dx:
            raise ConfigError(f"ADHDP: {len(state_units)} state units for {dx} state dimensions")
        self.state_units_: list[str | None] | None = (
            None if state_units is None else list(state_units))
        self.action_units_: list[str | None] | None = (
            None if action_unit is None else [action_unit])
        self.data_hash_ = "sha256:" + hashlib.sha256(b"adhdp").hexdigest()
        self.history_: dict[str, list[float]] = {
            k: [] for k in ("uc", "d", "value", "td_error", "tier", "capped", "held")
        }
        return self

    # --------------------------------------------------------------------------- networks
    def _actor(self, xs: Array) -> tuple[Array, Array]:
        """The frozen actor's evaluation (``predict``, ``explore_action`` with ``explore=0``):
        d̃ (B,) and hidden activations (B, ha) for scaled states xs (B, dx).

        It performs the IEEE operations of the exported C (:mod:`learners.export.c`, the actor's
        ``policy_core``) in the same order, so the export is bit-identical to it: each hidden
        pre-activation is ``v = b1_i; v += W1_ij·xs_j`` for j = 0…dx−1, the output
        ``z = 0; z += tanh(v_i)·w2_i`` for i = 0…ha−1, then ``z += b2``, clipped to ±60, and
        d̃ = 1 / (1 + exp(−z)); ``tanh`` and ``exp`` are the C library's (``math``), the ones
        the C calls (:mod:`learners.exactmath`). Vectorised over the batch and the hidden units
        only: numpy's elementwise + and × are correctly rounded, so every entry is the scalar
        loop's result, whereas a matrix product (BLAS: its own summation order and fused
        multiply-adds) and numpy's SIMD ``tanh`` differ from the C by an ulp now and then — and
        the saturated, bang-bang actor of ``ankle-aan`` turns one ulp into a width switching a
        stride earlier in the closed loop (measured, docs/export.md). Learning (:meth:`_a1`,
        :meth:`_logit1`) keeps the numpy products."""
        a = self.actor_
        h = libm(math.tanh, affine_in_order(xs, a["W1"], a["b1"]))
        z = affine_in_order(h, a["w2"].reshape(1, -1), np.zeros(1))[:, 0]
        z = np.clip(z + a["b2"][0], -60.0, 60.0)
        return 1.0 / (1.0 + libm(math.exp, -z)), h

    def _critic(self, xs: Array, ut: Array) -> tuple[Array, Array, Array]:
        """Q (B,) in value units, hidden activations (B, hc) and inputs (B, dx+1)."""
        c = self.critic_
        z = np.column_stack([xs, ut])
        h = np.tanh(z @ c["W1"].T + c["b1"])
        return h @ c["w2"] + c["b2"][0], h, z

    def _scaled(self, x: Any, who: str) -> Array:
        a = np.asarray(x, dtype=np.float64)
        dx = self.x_scale_.size
        if a.shape[-1:] != (dx,) or a.ndim > 2:
            raise ConfigError(
                f"ADHDP: {who} expects x of shape ({dx},) or (B, {dx}), got {a.shape}")
        return np.atleast_2d(a) / self.x_scale_

    def predict(self, x: Any) -> Array:
        """d (rad) for state(s) x: (dx,) -> (1,), (B, dx) -> (B, 1)."""
        self._check_fitted("predict")
        a = np.asarray(x, dtype=np.float64)
        dt, _ = self._actor(self._scaled(a, "predict"))
        out = np.asarray(self._width(dt), dtype=np.float64).reshape(-1, 1)
        return out[0] if a.ndim == 1 else out

    def explore_action(self, x: Any) -> float:
        """The width d (rad) to apply online at state x (dx,): the actor's output with Gaussian
        noise of std ``explore`` on its pre-sigmoid output (seeded; ``explore=0``: ``predict``).

        Exploration keeps the critic's action input varied so that it learns ∂Ṽ/∂d, which the
        actor's gradient (eq. 12) needs; the paper leaves exploration implicit (its subjects'
        stride-to-stride variability), the simulator's is smaller."""
        self._check_fitted("act")
        xs = self._scaled(np.asarray(x, dtype=np.float64).reshape(-1), "explore_action")
        if self.explore == 0.0:
            p, _ = self._actor(xs)
            return float(self._width(p[0]))
        logit = self._logit1(xs[0]) + self.explore * float(self.rng_.normal())
        return float(self._width(_sigmoid(logit)))

    def value(self, x: Any, u: Any) -> Array:
        """Critic Ṽ = Q(x, d) in cost units; x (B, dx), d (B,) rad -> (B,)."""
        self._check_fitted("evaluate")
        xs = self._scaled(x, "value")
        ut = np.asarray(u, dtype=np.float64).reshape(-1) / self.action_scale
        q, _, _ = self._critic(xs, ut)
        return np.asarray(q * self.value_scale, dtype=np.float64)

    @property
    def uc_(self) -> float:
        """The current control goal Ū_c (cost units)."""
        self._check_fitted("read the control goal")
        return float(self.tiers_.uc)

    # --------------------------------------------------------------------------- learning
    def partial_fit(self, x: Any, u: Any, cost: float, x_next: Any) -> ADHDP:
        """Learn from one stride (x = S(k−1), u = d_k rad, cost = r(k), x' = S(k)); see the module
        docstring for the three steps. Returns ``self``."""
        xv = np.asarray(x, dtype=np.float64).reshape(-1)
        xn = np.asarray(x_next, dtype=np.float64).reshape(-1)
        uv = float(np.asarray(u, dtype=np.float64).reshape(-1)[0])
        c = float(cost)
        if not (np.all(np.isfinite(xv)) and np.all(np.isfinite(xn)) and math.isfinite(uv)
                and math.isfinite(c)):
            raise DatasetFormatError("ADHDP: partial_fit got non-finite x, u, cost or x_next")
        if not self.is_fitted:
            self.initialize([f"x{j}" for j in range(xv.size)])
        if xv.size != self.x_scale_.size or xn.size != self.x_scale_.size:
            raise ConfigError(
                f"ADHDP: partial_fit expects states of {self.x_scale_.size} values, got "
                f"{xv.size} and {xn.size}"
            )
        self._stride(xv, uv, c, xn)
        return self

    def _width(self, p: Any) -> Any:
        """d = d_min + (ρ − d_min)·d̃ (eq. 13 with d_min = 0) for actor outputs d̃ ∈ (0, 1)."""
        return self.d_min + (self.rho - self.d_min) * p

    def _guard_band(self) -> tuple[float, float]:
        """The actor outputs d̃ ∈ [p_lo, p_hi] that map to [d_min + m, ρ − m] (m =
        ``windup_margin``); ``(0, 1)`` when m = 0, which no sigmoid output reaches with a non-zero
        gradient, so the guard is off (the paper's update)."""
        m = self.windup_margin / (self.rho - self.d_min)
        return m, 1.0 - m

    def _logit1(self, xs: Array) -> float:
        """The actor's pre-sigmoid output on one scaled state (dx,)."""
        a = self.actor_
        return float(a["w2"] @ np.tanh(a["W1"] @ xs + a["b1"])) + float(a["b2"][0])

    def _a1(self, xs: Array) -> tuple[float, Array]:
        """Actor on one scaled state (dx,): d̃ and the hidden activations (the fast path)."""
        a = self.actor_
        h = np.tanh(a["W1"] @ xs + a["b1"])
        o = float(a["w2"] @ h) + float(a["b2"][0])
        return 1.0 / (1.0 + math.exp(-min(max(o, -60.0), 60.0))), h

    def _c1(self, xs: Array, ut: float) -> tuple[float, Array, Array]:
        """Critic on one scaled state and d̃: Q (value units), hidden activations, input."""
        c = self.critic_
        z = np.append(xs, ut)
        h = np.tanh(c["W1"] @ z + c["b1"])
        return float(c["w2"] @ h) + float(c["b2"][0]), h, z

    def _critic_step(self, xs: Array, ut: float, target: float, shrink: float = 1.0) -> float:
        """``critic_iters`` semi-gradient steps on E_c = ½ δ² (eq. 8–9) toward ``target`` at the
        scaled state ``xs`` and critic input ``ut``; returns the first δ (value units).
        ``shrink`` multiplies W1 and w2 before each step's increment (weight decay, for the
        diagnostic bench/bench_ankle_forget.py; 1 = the paper's update, bit for bit)."""
        cw, lr_c = self.critic_, self.lr_critic
        delta0 = math.nan
        for it in range(self.critic_iters):
            q, h, z = self._c1(xs, ut)
            delta = target - q
            if it == 0:
                delta0 = delta
            gh = delta * cw["w2"] * (1.0 - h**2)  # −∂E_c/∂(pre-activation)
            if shrink != 1.0:
                cw["w2"] *= shrink
                cw["W1"] *= shrink
            cw["w2"] += lr_c * delta * h
            cw["b2"] += lr_c * delta
            cw["W1"] += lr_c * np.outer(gh, z)
            cw["b1"] += lr_c * gh
        return delta0

    def _stride(self, xv: Array, uv: float, c: float, xn: Array) -> None:
        uc_before = self.tiers_.uc  # Ū_c(k), computed from the costs up to r(k − 1)
        step = self.tiers_.step(c)  # Ū_c(k + 1), eq. 10–11 with r(k)
        uc = (uc_before if self.goal_timing == "eq12" else step.uc) / self.value_scale
        xs = xv / self.x_scale_
        xns = xn / self.x_scale_
        # the critic sees d / action_scale; d = d_min + (ρ − d_min)·d̃
        k_u = (self.rho - self.d_min) / self.action_scale  # ∂(critic input)/∂d̃
        u0 = self.d_min / self.action_scale
        ut = min(max(uv, self.d_min), self.rho) / self.action_scale
        r = c / self.value_scale
        cw = self.critic_
        lr_a = self.lr_actor
        un, _ = self._a1(xns)
        target = r + self.gamma * self._c1(xns, u0 + un * k_u)[0]
        delta0 = self._critic_step(xs, ut, target)
        # actor: E_a = ½ (Ṽ(k) − Ū_c(k))² (eq. 12) at x' through the critic
        aw = self.actor_
        p_lo, p_hi = self._guard_band()
        held = False
        for _ in range(self.actor_iters):
            p, ha = self._a1(xns)
            q, hc, _ = self._c1(xns, u0 + p * k_u)
            dq_du = float((cw["w2"] * (1.0 - hc**2)) @ cw["W1"][:, -1]) * k_u
            go = (q - uc) * dq_du * p * (1.0 - p)  # ∂E_a/∂(actor output pre-sigmoid)
            # conditional integration: a descent step moves the pre-sigmoid output by
            # −lr·go·‖∂o/∂θ‖² (sign −go); hold it when that pushes d further out of the band
            if (p <= p_lo and go > 0.0) or (p >= p_hi and go < 0.0):
                held = True
                break
            gh = go * aw["w2"] * (1.0 - ha**2)
            aw["w2"] -= lr_a * go * ha
            aw["b2"] -= lr_a * go
            aw["W1"] -= lr_a * np.outer(gh, xns)
            aw["b1"] -= lr_a * gh
        self.n_updates_ += 1
        sha = hashlib.sha256(self.data_hash_.encode())
        sha.update(np.array([*xv, uv, c, *xn], dtype="<f8").tobytes())
        self.data_hash_ = "sha256:" + sha.hexdigest()
        d_next, _ = self._a1(xns)
        v_next = self._c1(xns, u0 + d_next * k_u)[0]
        hist = self.history_
        hist["uc"].append(step.uc)
        hist["d"].append(float(self._width(d_next)))
        hist["value"].append(v_next * self.value_scale)
        hist["td_error"].append(delta0 * self.value_scale)
        hist["tier"].append(float(step.tier))
        hist["capped"].append(float(step.capped))
        hist["held"].append(float(held))

    def reset_goal(self) -> None:
        """Restart the control goal (tier law) for a new subject/session; weights are kept."""
        self._check_fitted("reset the control goal")
        self.tiers_ = self.new_tier_law()

    def fit(self, data: Any, cost: Any = None) -> ADHDP:
        """Offline learning from stride tuples with costs (see :func:`as_cost_tuples`): fresh
        seeded networks, ``epochs`` passes over the tuples in order, the tier law restarted at each
        episode. Returns ``self``."""
        ct = as_cost_tuples(data, "ADHDP", cost)
        if ct.u.shape[1] != 1:
            raise DatasetFormatError("ADHDP: expected one action column (the width d)")
        if self.x_scale is None:
            m = np.max(np.abs(np.vstack([ct.x, ct.x_next])), axis=0)
            scale: Any = np.where(m > 0, m, 1.0)
        else:
            scale = self.x_scale
        self.initialize(ct.state_names, ct.action_names[0], scale,
                        state_units=ct.tuples.state_units,
                        action_unit=(ct.tuples.action_units or [None])[0])
        for _ in range(self.epochs):
            last = None
            for i in range(len(ct)):
                if ct.episode[i] != last:
                    self.tiers_ = self.new_tier_law()
                    last = ct.episode[i]
                self._stride(ct.x[i], float(ct.u[i, 0]), float(ct.cost[i]), ct.x_next[i])
        return self

    # --------------------------------------------------------------------------- reports
    def summary(self) -> dict[str, Any]:
        self._check_fitted("summarise")
        hist = self.history_
        return {
            "learner": type(self).__name__,
            "strides_learned": int(self.n_updates_),
            "uc": float(self.tiers_.uc),
            "tier": int(self.tiers_.tier),
            "tier_cap_hits": int(self.tiers_.cap_hits),
            "actor_holds": int(sum(hist["held"])),
            "last_action": float(hist["d"][-1]) if hist["d"] else None,
            "td_error_rms": (float(np.sqrt(np.mean(np.square(hist["td_error"]))))
                             if hist["td_error"] else None),
        }

    def report_lines(self, tag: str = "") -> list[str]:
        s = self.summary()
        pre = f"{tag}: " if tag else ""
        lines = [pre + repr(self), f"{pre}learned from {s['strides_learned']} strides; control "
                 f"goal Ū_c = {s['uc']:.1f} (tier {s['tier']}, {s['tier_cap_hits']} cap hits)"]
        if s["last_action"] is not None:
            name = self.action_names_[0]
            unit = (self.action_units_ or [None])[0]
            value = (f"{math.degrees(s['last_action']):.2f} deg" if unit == "rad"
                     else f"{s['last_action']:.4g}" + (f" {unit}" if unit else ""))
            lines.append(f"{pre}last action {name} = {value}; TD error rms "
                         f"{s['td_error_rms']:.3g} (cost units)")
        return lines

    def plots(self) -> dict[str, Callable[[Path], None]]:
        """``training.png``: Ū_c, the critic's value, d and the TD error per stride learned."""
        from learners.plots import adhdp_history_plot

        self._check_fitted("plot")
        hist = self.history_
        if not hist["uc"]:
            return {}
        return {"training.png": lambda path: adhdp_history_plot(hist, path)}

    # --------------------------------------------------------------------------- persistence
    def _fitted_state(self) -> tuple[dict[str, Any], dict[str, NDArray[Any]]]:
        fields = {
            "features": {"state": self.state_names_, "action": self.action_names_},
            "units": {"state": self.state_units_, "action": self.action_units_},
            "normaliser": {"x_scale": self.x_scale_.tolist(), "rho": self.rho,
                           "value_scale": self.value_scale},
            "data_hash": self.data_hash_,
            "evaluation": "td0-semi-gradient",
            "n_updates": int(self.n_updates_),
            "tier_state": self.tiers_.state(),
            "tier_config": self.tiers_.config(),
            "rng_state": self.rng_.bit_generator.state,
        }
        arrays: dict[str, NDArray[Any]] = {"x_scale": self.x_scale_}
        for net, w in (("critic", self.critic_), ("actor", self.actor_)):
            for k, v in w.items():
                arrays[f"{net}.{k}"] = v
        return fields, arrays

    @classmethod
    def _restore(
        cls, config: dict[str, Any], doc: Mapping[str, Any], arrays: Mapping[str, NDArray[Any]]
    ) -> ADHDP:
        # artifacts written before action_scale / d_min existed: the critic saw d/ρ, d_min was 0
        # and windup_margin (no anti-windup guard); before goal_timing, the actor aimed at
        # Ū_c(k+1)
        config = {"action_scale": config.get("rho", math.radians(20.0)), "d_min": 0.0,
                  "windup_margin": 0.0, "goal_timing": "updated", **config}
        obj = cls(**config)
        names = list(doc["features"]["state"])
        units = doc["units"]
        obj.initialize(names, str(doc["features"]["action"][0]), np.asarray(arrays["x_scale"]),
                       state_units=units["state"],
                       action_unit=None if units["action"] is None else units["action"][0])
        for net, w in (("critic", obj.critic_), ("actor", obj.actor_)):
            for k in list(w):
                a = np.asarray(arrays[f"{net}.{k}"], dtype=np.float64)
                if a.shape != w[k].shape:
                    raise ValueError(f"{net}.{k} has shape {a.shape}, expected {w[k].shape}")
                w[k] = a.copy()
        obj.tiers_.set_state(dict(doc["tier_state"]))
        obj.n_updates_ = int(doc["n_updates"])
        obj.rng_.bit_generator.state = dict(doc["rng_state"])
        obj.data_hash_ = str(doc["data_hash"])
        return obj

    @classmethod
    def example_data(cls, seed: int = 0) -> ExampleData:
        """40 stride tuples (x = S, u = d rad, cost, x' = S') of a toy subject whose error grows
        with d, 6 states, 2 epochs."""
        rng = np.random.default_rng(seed)
        n = 40
        x = rng.normal(0.0, 0.03, (n, 3))
        u = rng.uniform(0.01, 0.33, (n, 1))
        xn = np.column_stack([rng.normal(0, 0.02, n), -0.02 - 0.1 * u[:, 0],
                              0.02 + 0.05 * u[:, 0]])
        cost = 1e4 * xn[:, 0] ** 2 + 3282 * 1.5 * (xn[:, 1] ** 2 + xn[:, 2] ** 2)
        states = np.random.default_rng(seed + 7).normal(0.0, 0.03, (6, 3))
        return ExampleData((x, u, cost, xn), states,
                           {"x_scale": [0.05, 0.05, 0.05], "epochs": 2, "seed": 3})
