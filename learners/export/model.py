"""What is exported: a fitted policy reduced to arrays and one evaluation rule, plus its envelope.

:func:`export_model` turns a fitted learner (or a Bayesian-optimisation session) into an
:class:`ExportModel` — the numbers the generated C needs, the rule that combines them (``kind``)
and the validated envelope (:class:`Envelope`) — and keeps the Python policy beside it so that
the test vectors are the Python policy's own outputs:

- ``"quadratic"`` — :class:`~learners.QuadraticPolicyIteration`, alone or per phase in a
  :class:`~learners.PhasedPolicy`: per phase the improvement terms ``H = S_uu + δI``, ``G = S_ux``
  (papers/offline-policy-iteration-knee-prosthesis.txt eq. 16–17), the scales, the action box and
  the inverse of every active-set system of the exact box QP (:mod:`learners.qp`: 3^m patterns);
  with a ``safe_range`` projection the per-phase safe box, applied to the settings in force;
- ``"gmr"`` — :class:`~learners.GMR`'s conditional mean (papers/therapist-taught-gmm-gmr-foot-drop
  .txt eq. 9–10): per component μ_I, L⁻¹ (inverse Cholesky of Σ_II), A = Σ_OI Σ_II⁻¹, μ_O and
  log π − ½ log det(2π Σ_II); optionally the conditional covariances;
- ``"mlp"`` — :class:`~learners.BehaviourCloning`: the layers, the activation, the standardisation;
- ``"actor"`` — :class:`~learners.ADHDP`'s actor with its width mapping
  d = d_min + (ρ − d_min)·sigmoid(·) (papers/rl-aan-gait-training-adhdp.txt eq. 13);
- ``"constant"`` — a Bayesian-optimisation session's recommendation, clamped to its bounds.

The envelope comes from the registered problem whose action (or, for increments, setting) names
are the policy's (:func:`gaitdata.problems.problem_by_names`), or is given explicitly.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError, PolicyFormatError
from gaitdata.problems import ProblemSpec, get_problem, problem_by_names, problem_names
from gaitdata.util import VERSION, file_sha256, tree_sha256

__all__ = [
    "FLAG_ACTION_BOUND",
    "FLAG_INPUT_NONFINITE",
    "FLAG_OUTPUT_NONFINITE",
    "FLAG_RATE_LIMIT",
    "FLAG_SAFE_RANGE",
    "Envelope",
    "ExportModel",
    "apply_envelope",
    "envelope_from_problem",
    "export_model",
    "source_sha256",
]

Array = NDArray[np.float64]
PredictFn = Callable[[Array, Array | None], Array]

FLAG_INPUT_NONFINITE = 1
"""A state (or a setting in force) was NaN or ±inf: the safe output was returned."""
FLAG_OUTPUT_NONFINITE = 2
"""The policy's output was not finite: the safe output was returned."""
FLAG_ACTION_BOUND = 4
"""An action was clamped to the per-update action bounds."""
FLAG_RATE_LIMIT = 8
"""An action was clamped to the per-update rate limit."""
FLAG_SAFE_RANGE = 16
"""An action was clamped so that the setting stays inside the safe range."""


@dataclass(frozen=True)
class Envelope:
    """The validated envelope compiled into the export, per action (n_out,), SI.

    ``mode``: ``"increment"`` (the action is added to the setting in force; the safe range
    applies to setting + action, the rate limit to the action) or ``"absolute"`` (the action is
    the setting; the rate limit applies to the change from the previous output, in ``step``).
    ``action_low``/``action_high``, ``rate`` and ``safe_low``/``safe_high`` are ±inf / inf where
    absent. ``safe_output``: what a non-finite input gives (increment: zeros = hold the settings;
    absolute: the nominal setting, else the middle of the safe range or of the bounds, else 0).
    ``problem``: the problem it was taken from (``None``: none).
    """

    mode: str
    action_low: Array
    action_high: Array
    rate: Array
    safe_low: Array
    safe_high: Array
    safe_output: Array
    problem: str | None = None

    @classmethod
    def none(cls, n_out: int, mode: str = "absolute") -> Envelope:
        """No clamps at all (``n_out`` actions)."""
        inf = np.full(n_out, np.inf)
        return cls(mode, -inf, inf.copy(), inf.copy(), -inf, inf.copy(), np.zeros(n_out))

    def intersect_bounds(self, low: Array, high: Array) -> Envelope:
        """The same envelope with the action bounds narrowed to ``[low, high]`` as well."""
        from dataclasses import replace

        return replace(self, action_low=np.maximum(self.action_low, low),
                       action_high=np.minimum(self.action_high, high))

    def to_dict(self) -> dict[str, Any]:
        """JSON values (``null`` for an infinite limit)."""

        def show(a: Array) -> list[float | None]:
            return [float(v) if math.isfinite(v) else None for v in a]

        return {"mode": self.mode, "problem": self.problem,
                "action_low": show(self.action_low), "action_high": show(self.action_high),
                "rate": show(self.rate), "safe_low": show(self.safe_low),
                "safe_high": show(self.safe_high), "safe_output": show(self.safe_output)}


def envelope_from_problem(spec: ProblemSpec | None, n_out: int) -> Envelope:
    """The envelope of ``spec`` (its action bounds, rate limits, safe range, nominal)."""
    if spec is None:
        return Envelope.none(n_out)
    if spec.n_action != n_out:
        raise ConfigError(
            f"gait export: problem {spec.name!r} has {spec.n_action} actions, the policy "
            f"{n_out}; give --problem none or the policy's problem"
        )
    inf = np.full(n_out, np.inf)
    ab = spec.action_bounds
    lo, hi = (ab[:, 0].copy(), ab[:, 1].copy()) if ab is not None else (-inf, inf.copy())
    rl = spec.rate_limits()
    rate = np.asarray(rl, dtype=np.float64).copy() if rl is not None else inf.copy()
    same = spec.n_settings == n_out
    sr = spec.safe_range if same else None
    s_lo, s_hi = (sr[:, 0].copy(), sr[:, 1].copy()) if sr is not None else (-inf, inf.copy())
    if spec.action_mode == "increment":
        safe = np.zeros(n_out)
    elif spec.nominal is not None and same:
        safe = np.asarray(spec.nominal, dtype=np.float64).copy()
    else:
        with np.errstate(invalid="ignore"):
            mid_s = 0.5 * (s_lo + s_hi)
            mid_b = 0.5 * (lo + hi)
        safe = np.where(np.isfinite(mid_s), mid_s, np.where(np.isfinite(mid_b), mid_b, 0.0))
    return Envelope(spec.action_mode, lo, hi, rate, s_lo, s_hi, safe, spec.name)


def apply_envelope(env: Envelope, u: Array, settings: Array | None) -> tuple[Array, int]:
    """The C ``predict``'s clamps in numpy, one output ``u`` (n_out,): the safe range (on
    settings + u for increments, when ``settings`` are given; on u for absolute actions), then the
    rate limit (increments), then the action bounds — the bounds always hold. Returns
    ``(clamped u, flags)``."""
    v = np.array(u, dtype=np.float64)
    flags = 0
    if not np.all(np.isfinite(v)):
        return env.safe_output.copy(), FLAG_OUTPUT_NONFINITE
    if env.mode == "increment":
        if settings is not None:
            lo, hi = env.safe_low - settings, env.safe_high - settings
            w = np.minimum(np.maximum(v, lo), hi)
            flags |= FLAG_SAFE_RANGE if np.any(w != v) else 0
            v = w
        w = np.minimum(np.maximum(v, -env.rate), env.rate)
        flags |= FLAG_RATE_LIMIT if np.any(w != v) else 0
        v = w
    else:
        w = np.minimum(np.maximum(v, env.safe_low), env.safe_high)
        flags |= FLAG_SAFE_RANGE if np.any(w != v) else 0
        v = w
    w = np.minimum(np.maximum(v, env.action_low), env.action_high)
    flags |= FLAG_ACTION_BOUND if np.any(w != v) else 0
    return w, flags


@dataclass
class ExportModel:
    """A policy reduced for code generation (see the module docstring).

    ``arrays``: named float64 arrays of the evaluation rule; ``meta``: its integers and strings
    (dims, activation); ``predict``: the Python policy, ``(x (n, n_in), settings (n, n_out) or
    None) -> (n, n_out)``; ``uses_settings``: the rule reads the settings in force (a safe-range
    projection); ``extra``: manifest fields the loader needs beyond the C (the ADHDP tier law).
    """

    kind: str
    learner: str
    n_in: int
    n_out: int
    state_names: list[str]
    action_names: list[str]
    arrays: dict[str, Array]
    meta: dict[str, Any]
    envelope: Envelope
    predict: PredictFn
    uses_settings: bool = False
    sha256: str = ""
    source: str = ""
    toolkit_version: str = VERSION
    sample_states: Array | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def problem(self) -> str | None:
        """The problem whose envelope is compiled in."""
        return self.envelope.problem


def source_sha256(path: Path) -> str:
    """``"sha256:…"`` of a policy artifact directory (every non-dot file) or of a file."""
    if path.is_file():
        return "sha256:" + file_sha256(path)
    return "sha256:" + tree_sha256(path, lambda rel: not (rel.startswith(".") or "/." in rel))


# --------------------------------------------------------------------------- per learner


def _improvement(s: Array, dx: int) -> tuple[Array, Array]:
    """``(H, G)`` of ``min uᵀHu + 2uᵀGx`` from Q̂'s kernel S (eq. 16–17), with the ridge of
    :mod:`learners.qpi` (``δ = max(0, 1e-9·max(1, λ_max) − λ_min)`` added to S_uu)."""
    suu = 0.5 * (s[dx:, dx:] + s[dx:, dx:].T)
    lam = np.linalg.eigvalsh(suu)
    delta = max(0.0, 1e-9 * max(1.0, float(lam[-1])) - float(lam[0]))
    return suu + delta * np.eye(suu.shape[0]), s[dx:, :dx]


def _quadratic(pol: Any) -> tuple[dict[str, Array], dict[str, Any], bool]:
    from learners.qp import MAX_EXACT_ACTIONS, patterns

    parts = getattr(pol, "policies_", None)
    if isinstance(parts, dict):
        phases = list(pol.phases_)
        members = [parts[p] for p in phases]
        safe = pol.safe_range or {}
    else:
        phases, members, safe = [""], [pol], {}
    dx, du = members[0].x_scale_.shape[0], members[0].u_scale_.shape[0]
    if du > MAX_EXACT_ACTIONS:
        raise ConfigError(f"gait export: the exact box QP supports at most {MAX_EXACT_ACTIONS} "
                          f"actions per phase, this policy has {du}")
    codes = patterns(du)
    free = codes == 0
    both = free[:, :, None] & free[:, None, :]
    eye = np.eye(du, dtype=bool)
    h_all, g_all, inv_all, xs, us, bounds, s_box, has_safe = [], [], [], [], [], [], [], []
    for p, q in zip(phases, members, strict=True):
        if type(q).__name__ != "QuadraticPolicyIteration":
            raise ConfigError(f"gait export: phase {p!r} holds a {type(q).__name__}; only "
                              "QuadraticPolicyIteration phases are exported")
        h, g = _improvement(np.asarray(q.S_, dtype=np.float64), dx)
        mat = np.where(both, h, np.where(eye, 1.0, 0.0))
        h_all.append(h)
        g_all.append(g)
        inv_all.append(np.linalg.inv(mat))
        xs.append(q.x_scale_)
        us.append(q.u_scale_)
        bounds.append(q.bounds_)
        box = safe.get(p)
        has_safe.append(1.0 if box is not None else 0.0)
        s_box.append(np.asarray(box, dtype=np.float64) if box is not None
                     else np.column_stack([np.full(du, -np.inf), np.full(du, np.inf)]))
    arrays = {
        "H": np.stack(h_all), "G": np.stack(g_all), "INV": np.stack(inv_all),
        "XS": np.stack(xs), "US": np.stack(us), "BOUNDS": np.stack(bounds),
        "SAFE": np.stack(s_box), "HAS_SAFE": np.asarray(has_safe), "CODES": codes.astype(float),
    }
    meta = {"phases": phases, "dx": dx, "du": du, "n_patterns": int(codes.shape[0])}
    return arrays, meta, bool(safe)


def _gmr(pol: Any, covariance: bool) -> tuple[dict[str, Array], dict[str, Any]]:
    """The split factors of :class:`learners.mixture.Mixture` for inputs 0…d_in−1, computed with
    the same numpy operations (so the values are the ones ``predict`` uses)."""
    d_in = int(pol.n_features_in_)
    c = np.asarray(pol.covariances_, dtype=np.float64)
    means = np.asarray(pol.means_, dtype=np.float64)
    i_in = np.arange(d_in)
    i_out = np.arange(d_in, means.shape[1])
    s_ii = c[:, i_in][:, :, i_in]
    s_io = c[:, i_in][:, :, i_out]
    s_oo = c[:, i_out][:, :, i_out]
    chol = np.linalg.cholesky(s_ii)
    l_inv = np.linalg.solve(chol, np.broadcast_to(np.eye(d_in), s_ii.shape))
    w = l_inv @ s_io
    coeffs = np.swapaxes(w, 1, 2) @ l_inv
    cond_cov = s_oo - np.swapaxes(w, 1, 2) @ w
    logdet = 2.0 * np.sum(np.log(np.diagonal(chol, axis1=1, axis2=2)), axis=1)
    with np.errstate(divide="ignore"):
        log_prior = np.log(np.asarray(pol.priors_, dtype=np.float64))
    log_norm = log_prior - 0.5 * (logdet + d_in * float(np.log(2.0 * np.pi)))
    arrays = {"MI": means[:, i_in], "MO": means[:, i_out], "LINV": l_inv, "A": coeffs,
              "LN": log_norm}
    if covariance:
        arrays["CC"] = cond_cov
    return arrays, {"k": int(means.shape[0]), "d_in": d_in, "d_out": int(i_out.size),
                    "covariance": covariance}


def _mlp(pol: Any) -> tuple[dict[str, Array], dict[str, Any]]:
    keys = sorted({int(k.split(".")[0]) for k in pol.weights_})
    arrays: dict[str, Array] = {}
    sizes = []
    for n, i in enumerate(keys):
        w = np.asarray(pol.weights_[f"{i}.weight"], dtype=np.float64)
        arrays[f"W{n}"] = w
        arrays[f"B{n}"] = np.asarray(pol.weights_[f"{i}.bias"], dtype=np.float64)
        sizes.append((int(w.shape[1]), int(w.shape[0])))
    arrays.update(XM=np.asarray(pol.x_mean_, dtype=np.float64),
                  XSD=np.asarray(pol.x_std_, dtype=np.float64),
                  YM=np.asarray(pol.y_mean_, dtype=np.float64),
                  YSD=np.asarray(pol.y_std_, dtype=np.float64))
    return arrays, {"layers": sizes, "activation": str(pol.activation)}


def _actor(pol: Any) -> tuple[dict[str, Array], dict[str, Any]]:
    a = pol.actor_
    arrays = {"W1": np.asarray(a["W1"], dtype=np.float64),
              "B1": np.asarray(a["b1"], dtype=np.float64),
              "W2": np.asarray(a["w2"], dtype=np.float64).reshape(-1),
              "B2": np.asarray(a["b2"], dtype=np.float64).reshape(-1)[:1],
              "XS": np.asarray(pol.x_scale_, dtype=np.float64),
              "DMAP": np.array([float(pol.d_min), float(pol.rho)])}
    return arrays, {"hidden": int(arrays["W1"].shape[0])}


def _problem(names: list[str], problem: str | ProblemSpec | None, auto: bool) -> ProblemSpec | None:
    if isinstance(problem, ProblemSpec):
        return problem
    if isinstance(problem, str):
        if problem == "none":
            return None
        if problem not in problem_names():
            raise ConfigError(f"gait export: unknown problem {problem!r}; expected one of "
                              f"{', '.join(problem_names())} or 'none'")
        return get_problem(problem)
    return problem_by_names(names) if auto else None


def _rows(pol: Any, x: Array, settings: Array | None) -> Array:
    out = pol.predict(x, settings=settings) if settings is not None else pol.predict(x)
    return np.atleast_2d(np.asarray(out, dtype=np.float64)).reshape(x.shape[0], -1)


def export_model(
    policy: Any,
    *,
    problem: str | ProblemSpec | None = None,
    envelope: Envelope | None = None,
    covariance: bool = False,
    source: str | Path | None = None,
) -> ExportModel:
    """The :class:`ExportModel` of a fitted learner, a policy artifact directory or a BO session
    (a folder with ``state.json``, or that file).

    ``problem``: the problem whose envelope is compiled in (a name, a spec, ``"none"``; default:
    the registered problem with the policy's action names, if exactly one); ``envelope`` replaces
    it outright. ``covariance``: GMR only, also export the conditional covariance.
    """
    sha, src = "", ""
    if isinstance(policy, str | Path):
        path = Path(policy)
        src, sha = str(path), source_sha256(path) if path.exists() else ""
        state = path / "state.json" if path.is_dir() else path
        if state.name == "state.json" and state.is_file():
            return _constant(state, problem, envelope, sha, src)
        from learners.base import load

        policy = load(path)
    elif source is not None:
        src = str(source)
    name = type(policy).__name__
    if not getattr(policy, "is_fitted", False):
        raise ConfigError(f"gait export: the {name} is not fitted; fit it or load an artifact")
    st = [str(s) for s in getattr(policy, "state_names_", None) or getattr(policy, "x_names_", [])]
    ac = [str(s) for s in getattr(policy, "action_names_", None) or getattr(policy, "y_names_", [])]
    uses = False
    extra: dict[str, Any] = {}
    if name in ("QuadraticPolicyIteration", "PhasedPolicy"):
        arrays, meta, uses = _quadratic(policy)
        kind = "quadratic"
    elif name == "GMR":
        arrays, meta = _gmr(policy, covariance)
        kind = "gmr"
    elif name == "BehaviourCloning":
        arrays, meta = _mlp(policy)
        kind = "mlp"
    elif name == "ADHDP":
        arrays, meta = _actor(policy)
        kind = "actor"
        extra["tier_config"] = policy.new_tier_law().config()
        if not ac:
            ac = ["d_rad"]
    else:
        raise ConfigError(
            f"gait export: a {name} cannot be exported; exportable: QuadraticPolicyIteration, "
            "PhasedPolicy (of QuadraticPolicyIteration), GMR, BehaviourCloning, ADHDP and a "
            "gait bo session"
        )
    n_in = len(st) if st else int(arrays.get("XS", np.zeros((1, 0))).shape[-1])
    probe = np.zeros((1, n_in))
    n_out = _rows(policy, probe, None).shape[1]
    ac = ac or [f"u{j}" for j in range(n_out)]
    st = st or [f"x{j}" for j in range(n_in)]
    if envelope is None:
        envelope = envelope_from_problem(_problem(ac, problem, True), n_out)
    if kind == "quadratic":
        b = arrays["BOUNDS"]
        envelope = envelope.intersect_bounds(b[:, :, 0].reshape(-1), b[:, :, 1].reshape(-1))
    return ExportModel(
        kind=kind, learner=name, n_in=n_in, n_out=n_out, state_names=st, action_names=ac,
        arrays=arrays, meta=meta, envelope=envelope,
        predict=lambda x, s: _rows(policy, x, s), uses_settings=uses, sha256=sha, source=src,
        extra=extra,
    )


def _constant(state: Path, problem: str | ProblemSpec | None, envelope: Envelope | None,
              sha: str, src: str) -> ExportModel:
    from learners.optimize import load_optimizer

    opt = load_optimizer(state)
    try:
        rec = np.asarray(opt.recommend(), dtype=np.float64)
    except ConfigError as err:
        raise PolicyFormatError(f"{state}: {err.problems[0]}; observe a trial first") from err
    d = rec.shape[0]
    names = [f"x{j}" for j in range(d)]
    try:
        doc = json.loads(state.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        doc = {}
    spec = _problem(names, problem, False)
    env = envelope or envelope_from_problem(spec, d)
    env = env.intersect_bounds(opt.bounds[:, 0], opt.bounds[:, 1])

    def predict(x: Array, _s: Array | None) -> Array:
        return np.tile(rec, (x.shape[0], 1))

    return ExportModel(
        kind="constant", learner=type(opt).__name__, n_in=0, n_out=d, state_names=[],
        action_names=names, arrays={"REC": rec, "BOUNDS": np.asarray(opt.bounds)},
        meta={"n_trials": len(doc.get("trials", [])) if isinstance(doc, Mapping) else 0},
        envelope=env, predict=predict, sha256=sha, source=src,
    )
