"""Offline approximate policy iteration with a quadratic Q-function (the paper's Algorithm 1).

papers/offline-policy-iteration-knee-prosthesis.txt, Sec. III-B:

- cost ``U(x, u) = xᵀ Rx x + uᵀ Ru u`` (eq. 7);
- ``Q̂(x, u) = μᵀ S μ``, ``μ = [x; u]``, ``S ⪰ 0`` (eq. 13);
- **policy evaluation** (eq. 14–15) from *all* tuples, off-policy:
  ``μ_nᵀ S μ_n − γ μ'_nᵀ S μ'_n ≈ U_n`` with ``μ'_n = [x'_n; π⁽ⁱ⁾(x'_n)]``; S ⪰ 0;
- **policy improvement** (eq. 16–17): ``π⁽ⁱ⁺¹⁾(x) = argmin_u Q̂⁽ⁱ⁾(x, u)`` within the box
  ``u₋ ≤ u ≤ u₊`` (Table I for the knee);
- initial policy: zero (the paper: "a zero output policy is sufficient"); convergence monitored by
  ``‖S⁽ⁱ⁺¹⁾ − S⁽ⁱ⁾‖_F`` (Fig. 2).

Three evaluations (``evaluation=``); the first two solved as ``min ‖A svec(S) − b‖² s.t. S ⪰ 0``:

- ``"residual"`` — the paper's eq. (15), least squares on the Bellman residual of every tuple:
  ``A = Φ − γΦ'``, ``b = U`` (rows of Φ are φ(μ_n), :mod:`learners._quad`). Exact on noise-free
  data, but biased by transition noise (double sampling; see DESIGN.md, Learner notes).
- ``"lstd"`` (default) — LSTD-Q, the least-squares fixed point with the tuples' own features as
  instruments: ``Φᵀ(Φ − γΦ') svec(S) = Φᵀ U``, i.e. ``A = Φᵀ(Φ − γΦ')/n``, ``b = ΦᵀU/n``. Consistent
  under noise. When its solution is not PSD, the PSD-constrained minimiser of the same equation's
  residual is taken.
- ``"model"`` — beyond the paper: identify a linear model of the tuples (``model="linear"``:
  ``x' = Ax + Bu``; ``"increment"``: ``x' = x + Bu``) by least squares and evaluate every policy on
  it exactly (Hewer's policy iteration to the discounted Riccati kernel), :mod:`learners._lqmodel`.
  Same Q̂ = μᵀSμ, same improvement and ``predict``; far fewer numbers estimated from the tuples
  (dx·du instead of p(p+1)/2 per phase); the expected cost of the model's own parameter error
  is part of Q̂ (``uncertainty``), so levers the tuples determine poorly are used cautiously.
  ``solver`` is not used (no SDP); the improvement inside the iteration is unconstrained (the box
  applies in ``predict``).

Two solvers (``solver=``) for the same programs: ``"exact"`` (numpy: least squares, and when that is
not PSD a FISTA projection solve, :func:`learners._quad.psd_lstsq`; the improvement by enumerating
all 3^m active sets, :class:`learners.qp.BoxQP`) and ``"cvxpy"`` (the paper's way: an SDP and a QP,
built once as DPP problems, :mod:`learners._cvx`). ``predict`` always uses the exact QP, which has
the same minimiser.

Normalisation and the weights. The paper normalises every sample to [−1, 1] *before* Algorithm 1 and
uses ``Rx = diag(10, 1)``, ``Ru = I``; so here ``Rx`` and ``Ru`` weigh the **normalised** state and
action: ``x̃ = x / x_scale``, ``ũ = u / u_scale`` (per-dimension scales: the TupleSet's normaliser
when it has one, otherwise ``max |value|`` over the tuples, x and x' together). ``S_`` lives in
normalised coordinates, and ``q_value`` returns normalised cost units. In physical units the weights
are ``diag(1/x_scale) Rx diag(1/x_scale)`` (likewise Ru). With ``normalize=False`` the scales are 1
and Rx/Ru weigh physical units. Action bounds are given in physical units and divided by
``u_scale`` (a box stays a box); ``predict`` maps physical x to physical u and clips to the physical
bounds (a no-op up to round-off, the QP already respects them).

Improvement needs ``S_uu ≻ 0``. S is PSD by construction, so ``S_uu ⪰ 0``; when it is singular (or
numerically near) a ridge ``δ I`` is added to ``S_uu`` for the improvement only, with
``δ = max(0, 1e-9·max(1, λ_max) − λ_min)`` (recorded as ``ridge_``): among the minimisers of a flat
direction this selects the smallest action.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError, DatasetFormatError
from gaitdata.tuples import TupleSet
from learners._quad import psd_lstsq, quad_features
from learners.base import (
    ExampleData,
    Learner,
    Param,
    as_tuples,
    boolean,
    bounds_param,
    data_hash,
    integer,
    interval,
    one_of,
    register,
    weight_param,
)
from learners.qp import BoxQP

__all__ = ["QuadraticPolicyIteration"]

Array = NDArray[np.float64]
_Evaluate = Callable[[Array, Array], tuple[Array, int]]
_Improve = Callable[[Array, Array, Array], Array]


def _max_abs_scale(*arrays: Array) -> Array:
    s = np.max(np.abs(np.vstack(arrays)), axis=0)
    return np.where(s > 0, s, 1.0)


def _as_weight(w: Array | None, dim: int, name: str, what: str) -> Array:
    if w is None:
        return np.eye(dim)
    m = np.diag(w) if w.ndim == 1 else w
    if m.shape != (dim, dim):
        raise ConfigError(
            f"QuadraticPolicyIteration: {name} is {m.shape[0]}×{m.shape[1]} but the tuples have "
            f"{dim} {what}; pass {name} with {dim} diagonal entries or a {dim}×{dim} matrix"
        )
    return m


@register
class QuadraticPolicyIteration(Learner):
    """Offline approximate policy iteration with ``Q̂ = μᵀSμ`` (Algorithm 1); see the module doc.

    Parameters (keyword-only): ``gamma`` discount in (0, 1) (paper 0.8); ``Rx`` (dx,) diagonal or
    (dx, dx) state weight on the normalised state (paper diag(10, 1)); ``Ru`` action weight (None:
    identity, as the paper); ``action_bounds`` (du, 2) physical (low, high) per action or None;
    ``max_iter`` iterations of Algorithm 1 (paper 100); ``tol`` stop when
    ``‖S⁽ⁱ⁺¹⁾−S⁽ⁱ⁾‖_F ≤ tol·max(1, ‖S⁽ⁱ⁺¹⁾‖_F)`` (0: always run ``max_iter``); ``solver`` "exact" |
    "cvxpy"; ``evaluation`` "lstd" | "residual" | "model"; ``model`` "linear" | "increment" (the
    identified model's form, used with ``evaluation="model"``); ``uncertainty`` ≥ 0 the weight of
    that model's parameter error in Q̂ (1: its expected cost under the least-squares error; 0:
    certainty equivalence); ``normalize`` scale samples to [−1, 1].

    Fitted attributes: ``S_`` (p, p) with p = dx + du, normalised coordinates; ``n_iter_``;
    ``history_`` (n_iter_ − 1,) ‖ΔS‖_F per iteration; ``converged_``; ``x_scale_`` (dx,),
    ``u_scale_`` (du,); ``K_`` (du, dx) unconstrained gain (ũ = −K_ x̃); ``ridge_``; ``psd_active_``
    (iterations where S ⪰ 0 was active); ``psd_capped_`` (of those, solves stopped at their step
    limit: S then approximate); with ``evaluation="model"`` ``model_A_`` (dx, dx), ``model_B_``
    (dx, du), ``model_B_se_`` (dx, du) standard errors and ``model_noise_sd_`` (dx,), normalised
    coordinates (None otherwise); ``state_names_``, ``action_names_``, ``data_hash_``,
    ``n_tuples_``.
    """

    params: ClassVar[dict[str, Param]] = {
        "gamma": interval(0.0, 1.0, doc="discount factor"),
        "Rx": weight_param(optional=False, doc="state weight (normalised units)"),
        "Ru": weight_param(optional=True, doc="action weight (normalised units); None: identity"),
        "action_bounds": bounds_param(doc="physical (low, high) per action"),
        "max_iter": integer(1, doc="iterations of Algorithm 1"),
        "tol": interval(0.0, np.inf, lo_closed=True, doc="relative ‖ΔS‖_F stopping tolerance"),
        "solver": one_of("exact", "cvxpy"),
        "evaluation": one_of("lstd", "residual", "model"),
        "model": one_of("linear", "increment", doc="identified model (evaluation='model')"),
        "uncertainty": interval(
            0.0, np.inf, lo_closed=True,
            doc="weight of the model's parameter error in Q̂ (evaluation='model'; 0: certainty "
            "equivalence)",
        ),
        "normalize": boolean(),
    }
    cli_name: ClassVar[str | None] = "pi"
    data_kind: ClassVar[str] = "tuples"
    description: ClassVar[str] = (
        "quadratic policy iteration (Algorithm 1), one policy per FSM phase when the tuples carry "
        "phases"
    )
    paper: ClassVar[str | None] = "offline-policy-iteration-knee-prosthesis.txt"
    phase_wise: ClassVar[bool] = True
    _fitted_attrs: ClassVar[tuple[str, ...]] = ("S_", "x_scale_", "u_scale_", "n_iter_")

    gamma: float
    Rx: Array
    Ru: Array | None
    action_bounds: Array | None
    max_iter: int
    tol: float
    solver: str
    evaluation: str
    model: str
    uncertainty: float
    normalize: bool

    def __init__(
        self,
        *,
        gamma: float = 0.8,
        Rx: Any = (10.0, 1.0),
        Ru: Any = None,
        action_bounds: Any = None,
        max_iter: int = 100,
        tol: float = 1e-10,
        solver: str = "exact",
        evaluation: str = "lstd",
        model: str = "linear",
        uncertainty: float = 1.0,
        normalize: bool = True,
    ) -> None:
        self._set_params(
            gamma=gamma, Rx=Rx, Ru=Ru, action_bounds=action_bounds, max_iter=max_iter, tol=tol,
            solver=solver, evaluation=evaluation, model=model, uncertainty=uncertainty,
            normalize=normalize,
        )

    # ------------------------------------------------------------------ fitting
    def fit(self, data: Any) -> QuadraticPolicyIteration:
        """Run Algorithm 1 on a :class:`TupleSet` (one phase) or ``(x, u, x_next)`` arrays."""
        ts = as_tuples(data, type(self).__name__)
        if len(ts.phases) > 1:
            raise DatasetFormatError(
                f"QuadraticPolicyIteration: the tuples have {len(ts.phases)} phases "
                f"({', '.join(ts.phases)}); fit one policy per phase with learners.PhasedPolicy"
            )
        dx, du = ts.x.shape[1], ts.u.shape[1]
        rx = _as_weight(self.Rx, dx, "Rx", "states")
        ru = _as_weight(self.Ru, du, "Ru", "actions")
        bounds = self._bounds(du)
        xt, ut, xnt, xs, us = self._normalised(ts)
        lo, hi = bounds[:, 0] / us, bounds[:, 1] / us
        n = len(ts)
        self.model_A_: Array | None = None
        self.model_B_: Array | None = None
        self.model_B_se_: Array | None = None
        self.model_noise_sd_: Array | None = None
        if self.evaluation == "model":
            s, history, it, converged = self._fit_model(xt, ut, xnt, rx, ru)
            psd_active = psd_capped = 0
        else:
            s, history, it, converged, psd_active, psd_capped = self._fit_tuples(
                xt, ut, xnt, rx, ru, lo, hi
            )
        ridge = _improvement_terms(s, dx)[2]

        self.S_ = s
        self.n_iter_ = it
        self.history_ = np.asarray(history, dtype=np.float64)
        self.converged_ = converged
        self.psd_active_ = psd_active
        self.psd_capped_ = psd_capped
        self.ridge_ = ridge
        self.x_scale_, self.u_scale_ = xs, us
        self.bounds_ = bounds
        self.state_names_, self.action_names_ = list(ts.state_names), list(ts.action_names)
        self.state_units_ = ts.state_units
        self.action_units_ = ts.action_units
        self.data_hash_ = data_hash(ts)
        self.n_tuples_ = n
        self._build_policy()
        return self

    def _fit_tuples(
        self, xt: Array, ut: Array, xnt: Array, rx: Array, ru: Array, lo: Array, hi: Array
    ) -> tuple[Array, list[float], int, bool, int, int]:
        """Algorithm 1 on the normalised tuples: (S, history, iterations, converged, PSD active,
        PSD capped)."""
        n, dx = xt.shape
        du = ut.shape[1]
        # eq. (7) on the normalised samples
        cost = np.einsum("ni,ij,nj->n", xt, rx, xt) + np.einsum("ni,ij,nj->n", ut, ru, ut)
        phi = quad_features(np.hstack([xt, ut]))
        p = dx + du
        evaluate, improve = self._solvers(n, p, lo, hi)
        u_next = np.broadcast_to(np.clip(0.0, lo, hi), (n, du)).copy()  # π⁽¹⁾ = 0
        history: list[float] = []
        s_prev: Array | None = None
        psd_active = psd_capped = 0
        converged = False
        s = np.zeros((p, p))
        it = 0
        for it in range(1, self.max_iter + 1):  # noqa: B007 - the count is kept
            phi_next = quad_features(np.hstack([xnt, u_next]))
            if self.evaluation == "residual":  # eq. (15)
                a, b = (phi - self.gamma * phi_next) / np.sqrt(n), cost / np.sqrt(n)
            else:  # LSTD-Q
                a, b = phi.T @ (phi - self.gamma * phi_next) / n, phi.T @ cost / n
            s, status = evaluate(a, b)  # 0: S ⪰ 0 inactive, 1: active, 2: active, solve capped
            psd_active += int(status >= 1)
            psd_capped += int(status == 2)
            h, g, _ = _improvement_terms(s, dx)
            u_next = improve(h, g, xnt)  # eq. (16)–(17) at the next states
            if s_prev is not None:
                d = float(np.linalg.norm(s - s_prev))
                history.append(d)
                if self.tol > 0 and d <= self.tol * max(1.0, float(np.linalg.norm(s))):
                    converged = True
                    break
            s_prev = s
        return s, history, it, converged, psd_active, psd_capped

    def _fit_model(
        self, xt: Array, ut: Array, xnt: Array, rx: Array, ru: Array
    ) -> tuple[Array, list[float], int, bool]:
        """``evaluation="model"``: identify, then policy iteration on the model (module doc)."""
        from learners._lqmodel import identify, model_policy_iteration

        who = type(self).__name__
        if self.solver != "exact":
            raise ConfigError(
                f"{who}: evaluation='model' solves no SDP, so solver={self.solver!r} has nothing "
                "to do; use solver='exact' (the default)"
            )
        m = identify(xt, ut, xnt, self.model, who)
        self.model_A_, self.model_B_ = m.A, m.B
        self.model_B_se_, self.model_noise_sd_ = m.B_se, m.noise_sd
        return model_policy_iteration(
            m, rx, ru, self.gamma, self.max_iter, self.tol, who, self.uncertainty
        )

    def _bounds(self, du: int) -> Array:
        if self.action_bounds is None:
            return np.column_stack([np.full(du, -np.inf), np.full(du, np.inf)])
        if self.action_bounds.shape[0] != du:
            raise ConfigError(
                f"QuadraticPolicyIteration: action_bounds has {self.action_bounds.shape[0]} rows "
                f"but the tuples have {du} actions; give one (low, high) pair per action"
            )
        return self.action_bounds.copy()

    def _normalised(self, ts: TupleSet) -> tuple[Array, Array, Array, Array, Array]:
        """(x̃, ũ, x̃', x_scale, u_scale) following the rules in the module doc."""
        x, u, xn = ts.denormalize()
        if not self.normalize:
            return x, u, xn, np.ones(x.shape[1]), np.ones(u.shape[1])
        if ts.x_scale is not None:
            xs, xt, xnt = np.asarray(ts.x_scale, dtype=np.float64), ts.x, ts.x_next
        else:
            xs = _max_abs_scale(x, xn)
            xt, xnt = x / xs, xn / xs
        if ts.u_scale is not None:
            us, ut = np.asarray(ts.u_scale, dtype=np.float64), ts.u
        else:
            us = _max_abs_scale(u)
            ut = u / us
        return xt, ut, xnt, xs, us

    def _solvers(
        self, n: int, p: int, lo: Array, hi: Array
    ) -> tuple[_Evaluate, _Improve]:
        if self.solver == "exact":
            last: list[Array] = []

            def evaluate(a: Array, b: Array) -> tuple[Array, int]:
                r = psd_lstsq(a, b, p, start=last[0] if last else None)
                last[:] = [r.S]
                return r.S, (2 if not r.converged else 1) if r.constrained else 0

            def improve(h: Array, g: Array, x: Array) -> Array:
                return BoxQP(h, g, lo, hi).solve(x)

            return evaluate, improve

        from learners._cvx import CvxEvaluation, CvxImprovement

        q = p * (p + 1) // 2
        ev = CvxEvaluation(n if self.evaluation == "residual" else q, p)
        im = CvxImprovement(n, lo, hi)

        def evaluate_cvx(a: Array, b: Array) -> tuple[Array, int]:
            s = ev.solve(a, b)
            lam = np.linalg.eigvalsh(s)
            return s, int(lam[0] <= 1e-7 * max(1.0, float(lam[-1])))

        return evaluate_cvx, im.solve

    def _build_policy(self) -> None:
        dx = self.x_scale_.shape[0]
        h, g, _ = _improvement_terms(self.S_, dx)
        self.K_ = np.linalg.solve(h, g)
        b = self.bounds_
        self._qp = BoxQP(h, g, b[:, 0] / self.u_scale_, b[:, 1] / self.u_scale_)

    # ------------------------------------------------------------------ prediction
    def _states(self, x: Any, what: str) -> tuple[Array, bool]:
        self._check_fitted(what)
        a = np.asarray(x, dtype=np.float64)
        dx = self.x_scale_.shape[0]
        if a.ndim not in (1, 2) or a.shape[-1] != dx:
            raise ConfigError(
                f"{type(self).__name__}: {what} expects x of shape ({dx},) or (n, {dx}), "
                f"got {a.shape}"
            )
        if not np.all(np.isfinite(a)):
            raise ConfigError(f"{type(self).__name__}: {what} got non-finite states")
        return np.atleast_2d(a), a.ndim == 1

    def predict(self, x: Any, *, low: Any = None, high: Any = None) -> Array:
        """Bounded action(s) in physical units: x (dx,) or (n, dx) -> (du,) or (n, du).

        ``low`` / ``high`` (du,) or (n, du), physical, optional: a per-state box intersected with
        the action bounds — eq. (17) with state-dependent ``u₋``, ``u₊`` (e.g. the room left to a
        safe range, see :class:`learners.PhasedPolicy`). The minimiser of Q̂ over that box is
        exact (every active set enumerated per state); the box must contain 0 or be non-empty.
        """
        xx, single = self._states(x, "predict")
        b_lo, b_hi = self.bounds_[:, 0], self.bounds_[:, 1]
        if low is None and high is None:
            u = self._qp.solve(xx / self.x_scale_) * self.u_scale_
            u = np.clip(u, b_lo, b_hi)
        else:
            n, du = xx.shape[0], b_lo.shape[0]
            lo = np.maximum(b_lo, _rows(low, n, du, -np.inf, "low"))
            hi = np.minimum(b_hi, _rows(high, n, du, np.inf, "high"))
            if np.any(lo > hi):
                raise ConfigError(
                    f"{type(self).__name__}: predict got a per-state box with low > high after "
                    "intersecting it with the action bounds; give low <= high"
                )
            h, g, _ = _improvement_terms(self.S_, self.x_scale_.shape[0])
            u = box_qp_rows(h, g, xx / self.x_scale_, lo / self.u_scale_, hi / self.u_scale_)
            u = np.clip(u * self.u_scale_, lo, hi)
        return u[0] if single else u

    def q_value(self, x: Any, u: Any) -> Array:
        """Q̂(x, u) = μ̃ᵀ S_ μ̃ (eq. 13) for physical x (n, dx), u (n, du); normalised cost units."""
        xx, single = self._states(x, "q_value")
        uu = np.atleast_2d(np.asarray(u, dtype=np.float64))
        if uu.shape != (xx.shape[0], self.u_scale_.shape[0]):
            raise ConfigError(
                f"{type(self).__name__}: q_value expects u of shape (n, {self.u_scale_.shape[0]}) "
                f"matching x, got {uu.shape}"
            )
        mu = np.hstack([xx / self.x_scale_, uu / self.u_scale_])
        q: Array = np.einsum("ni,ij,nj->n", mu, self.S_, mu)
        return q[0] if single else q

    # ------------------------------------------------------------------ reports
    def summary(self) -> dict[str, Any]:
        self._check_fitted("summarise")
        return {
            "learner": type(self).__name__,
            "evaluation": self.evaluation,
            "solver": self.solver,
            "n_tuples": self.n_tuples_,
            "n_iter": self.n_iter_,
            "converged": self.converged_,
            "history": self.history_.tolist(),
            "psd_constraint_active": self.psd_active_,
            "psd_solve_capped": self.psd_capped_,
            **({"identified_model": self._model_summary()} if self.model_B_ is not None else {}),
        }

    def _model_summary(self) -> dict[str, Any]:
        """The identified model in physical units (B[i, j]: change of state i per unit of action
        j), its |B / standard error| and the residual noise sd (physical state units)."""
        assert self.model_B_ is not None and self.model_B_se_ is not None
        assert self.model_noise_sd_ is not None
        xs, us = self.x_scale_, self.u_scale_
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.abs(self.model_B_) / self.model_B_se_
        return {
            "form": self.model,
            "B": (self.model_B_ * xs[:, None] / us[None, :]).tolist(),
            "B_over_se": np.where(np.isfinite(t), t, np.inf).round(2).tolist(),
            "noise_sd": (self.model_noise_sd_ * xs).tolist(),
        }

    def history(self) -> Array:
        """‖S(i+1) − S(i)‖_F per iteration (Fig. 2)."""
        self._check_fitted("report")
        return np.asarray(self.history_, dtype=np.float64)

    def report_lines(self, tag: str = "") -> list[str]:
        """A summary line and the ‖ΔS‖_F history (first 10, every 10th, the last)."""
        self._check_fitted("report")
        head = f"{tag}: " if tag else ""
        state = "converged" if self.converged_ else "stopped at max_iter"
        if self.model_B_ is not None:
            m = self._model_summary()
            lines = [
                f"{head}{self.n_tuples_} tuples, {self.n_iter_} iterations ({state}), evaluation="
                f"model ({self.model}: x' = {'x' if self.model == 'increment' else 'Ax'} + Bu); "
                "|B / standard error| (a row per state): "
                + "; ".join(" ".join(f"{v:.1f}" for v in row) for row in m["B_over_se"])
            ]
        else:
            lines = [
                f"{head}{self.n_tuples_} tuples, {self.n_iter_} iterations ({state}), evaluation="
                f"{self.evaluation}, solver={self.solver}, PSD constraint active in "
                f"{self.psd_active_}"
            ]
        if self.psd_capped_:
            lines.append(
                f"  warning: in {self.psd_capped_} iteration(s) the PSD-constrained evaluation "
                "stopped at its step limit (ill-conditioned tuples); try solver='cvxpy' or "
                "evaluation='lstd'"
            )
        h = self.history_
        show = [i for i in range(h.size) if i < 10 or (i + 1) % 10 == 0 or i == h.size - 1]
        cells = [f"{i + 2}:{h[i]:.3e}" for i in show]
        for k in range(0, len(cells), 6):
            lines.append(("  ‖ΔS‖F " if k == 0 else "         ") + "  ".join(cells[k:k + 6]))
        return lines

    def plots(self) -> dict[str, Callable[[Path], None]]:
        from learners.plots import convergence_plot

        hist = {"policy": self.history_}
        return {"convergence.png": lambda path: convergence_plot(hist, path)}

    # ------------------------------------------------------------------ persistence
    def _fitted_state(self) -> tuple[dict[str, Any], dict[str, NDArray[Any]]]:
        fields = {
            "features": {"state": self.state_names_, "action": self.action_names_},
            "units": {
                "state": self.state_units_,
                "action": self.action_units_,
            },
            "normaliser": {
                "kind": "scale",
                "rule": "x_normalised = x / x_scale, u_normalised = u / u_scale",
                "x_scale": self.x_scale_.tolist(),
                "u_scale": self.u_scale_.tolist(),
            },
            "data_hash": self.data_hash_,
            "evaluation": self.evaluation,
            "solver": self.solver,
            "n_tuples": self.n_tuples_,
            "n_iter": self.n_iter_,
            "converged": self.converged_,
            "psd_constraint_active": self.psd_active_,
            "psd_solve_capped": self.psd_capped_,
            "ridge": self.ridge_,
        }
        arrays: dict[str, NDArray[Any]] = {
            "S": self.S_,
            "x_scale": self.x_scale_,
            "u_scale": self.u_scale_,
            "bounds": self.bounds_,
            "history": self.history_,
        }
        extra = {"model_A": self.model_A_, "model_B": self.model_B_,
                 "model_B_se": self.model_B_se_, "model_noise_sd": self.model_noise_sd_}
        if self.model_B_ is not None:
            fields["model"] = self.model
            arrays.update({k: v for k, v in extra.items() if v is not None})
        return fields, arrays

    @classmethod
    def _restore(
        cls, config: dict[str, Any], doc: Mapping[str, Any], arrays: Mapping[str, NDArray[Any]]
    ) -> QuadraticPolicyIteration:
        obj = cls(**config)
        obj.S_ = np.asarray(arrays["S"], dtype=np.float64)
        obj.x_scale_ = np.asarray(arrays["x_scale"], dtype=np.float64)
        obj.u_scale_ = np.asarray(arrays["u_scale"], dtype=np.float64)
        obj.bounds_ = np.asarray(arrays["bounds"], dtype=np.float64)
        obj.history_ = np.asarray(arrays["history"], dtype=np.float64)
        for name in ("model_A", "model_B", "model_B_se", "model_noise_sd"):
            setattr(obj, name + "_",
                    np.asarray(arrays[name], dtype=np.float64) if name in arrays else None)
        p = obj.x_scale_.shape[0] + obj.u_scale_.shape[0]
        if obj.S_.shape != (p, p) or obj.bounds_.shape != (obj.u_scale_.shape[0], 2):
            raise ValueError(f"S {obj.S_.shape} / bounds {obj.bounds_.shape} do not fit the scales")
        obj.n_iter_ = int(doc["n_iter"])
        obj.converged_ = bool(doc["converged"])
        obj.psd_active_ = int(doc.get("psd_constraint_active", 0))
        obj.psd_capped_ = int(doc.get("psd_solve_capped", 0))
        obj.ridge_ = float(doc.get("ridge", 0.0))
        obj.state_names_ = list(doc["features"]["state"])
        obj.action_names_ = list(doc["features"]["action"])
        obj.state_units_ = doc["units"]["state"]
        obj.action_units_ = doc["units"]["action"]
        obj.data_hash_ = str(doc["data_hash"])
        obj.n_tuples_ = int(doc["n_tuples"])
        obj._build_policy()
        return obj

    @classmethod
    def example_data(cls, seed: int = 0) -> ExampleData:
        """30 tuples of a stable 2-state, 3-action linear system (generic names), 7 states, and
        a box of ±0.3 per action."""
        rng = np.random.default_rng(seed)
        x = rng.uniform(-1, 1, (30, 2))
        u = rng.uniform(-1, 1, (30, 3))
        xn = x @ np.array([[0.5, 0.1], [0.0, 0.4]]).T + u @ rng.normal(size=(3, 2)) * 0.5
        states = np.random.default_rng(seed + 5).uniform(-1, 1, (7, 2))
        return ExampleData((x, u, xn), states, {"action_bounds": [[-0.3, 0.3]] * 3})


def _rows(v: Any, n: int, du: int, fill: float, name: str) -> Array:
    if v is None:
        return np.full((n, du), fill)
    a = np.asarray(v, dtype=np.float64)
    if a.shape not in ((du,), (n, du)) or np.any(np.isnan(a)):
        raise ConfigError(
            f"QuadraticPolicyIteration: predict {name} must be ({du},) or ({n}, {du}) without NaN, "
            f"got shape {a.shape}"
        )
    return np.broadcast_to(a, (n, du))


def box_qp_rows(h: Array, g: Array, x: Array, lo: Array, hi: Array) -> Array:
    """``argmin_u uᵀHu + 2uᵀGx`` s.t. ``lo_n ≤ u ≤ hi_n`` for every row n, with its own box.

    ``h`` (m, m) positive definite, ``g`` (m, dx), ``x`` (n, dx), ``lo``/``hi`` (n, m) finite.
    Exact: every one of the 3^m active sets (free / at low / at high) is solved for every row and
    the feasible candidate with the smallest objective is kept (m ≤ 7, as :class:`BoxQP`).
    """
    from learners.qp import MAX_EXACT_ACTIONS, patterns

    m = h.shape[0]
    if m > MAX_EXACT_ACTIONS:
        raise ConfigError(
            f"QuadraticPolicyIteration: a per-state box needs m <= {MAX_EXACT_ACTIONS} actions, "
            f"got {m}"
        )
    codes = patterns(m)  # (P, m)
    free = codes == 0
    both = free[:, :, None] & free[:, None, :]
    mat = np.where(both, h, np.where(np.eye(m, dtype=bool), 1.0, 0.0))  # (P, m, m)
    inv = np.linalg.inv(mat)
    c = codes[:, None, :]
    fixed = np.where(c == 1, lo[None], np.where(c == 2, hi[None], 0.0))  # (P, n, m)
    lin = x @ g.T  # (n, m)
    rhs = np.where(free[:, None, :], -(lin[None] + fixed @ h.T), fixed)  # (P, n, m)
    cand = np.einsum("pij,pnj->pni", inv, rhs)
    obj = np.sum(cand * (cand @ h + 2.0 * lin[None]), axis=2)
    tol = 1e-9 * (1.0 + np.abs(lo) + np.abs(hi))
    ok = np.all((cand >= lo[None] - tol) & (cand <= hi[None] + tol), axis=2)
    best = np.argmin(np.where(ok, obj, np.inf), axis=0)
    u: Array = cand[best, np.arange(x.shape[0])]
    return np.asarray(np.clip(u, lo, hi))


def _improvement_terms(s: Array, dx: int) -> tuple[Array, Array, float]:
    """(H, G, δ): ``H = S_uu + δI`` positive definite and ``G = S_ux`` for ``min uᵀHu + 2uᵀGx``."""
    suu = 0.5 * (s[dx:, dx:] + s[dx:, dx:].T)
    lam = np.linalg.eigvalsh(suu)
    floor = 1e-9 * max(1.0, float(lam[-1]))
    delta = max(0.0, floor - float(lam[0]))
    return suu + delta * np.eye(suu.shape[0]), s[dx:, :dx], delta
