"""One policy per FSM phase, saved and used as one: the knee's 12-parameter update rule.

The paper fits Algorithm 1 separately for each of the four phases (Fig. 2 (a)–(d)); each phase's
policy maps that phase's state ``[peak_error_rad, duration_error]`` to that phase's impedance
increments ``[ΔK, ΔB, Δθe]``. :class:`PhasedPolicy` fits a clone of a base learner per phase and
exposes the concatenation: ``predict(x)`` with ``x`` (P·dx,) or (B, P·dx), phase-major (for the
knee: ``[STF.peak_error_rad, STF.duration_error, STE.peak_error_rad, …]``, (8,)), returns (P·du,)
or (B, P·du), phase-major (for the knee: its 12 impedance parameters, ``STF.stiffness_nm_per_rad``
…), in physical SI units within each phase's bounds.

Safe-range projection (optional, ``safe_range``): with a table phase -> (du, 2) physical bounds
on the *settings* the increments are added to (for the knee the impedance in force inside the
problem spec's ``safe_range``), ``predict(x, settings=s)`` solves each phase's eq. (17) over
the box ``[max(u₋, lo − s), min(u₊, hi − s)]``, so the updates never leave the safe range (a
setting already outside it is moved back by at most one bounded step). Without ``settings``
``predict`` is the plain policy. The projection is part of the artifact's config.

Per-phase configuration (optional, ``phase_params``): a table phase -> {parameter: value} of the
base learner's parameters that differ in that phase (e.g. ``{"SWF": {"Ru": (0.1, 0.1, 1.0)}}``: a
cheaper stiffness and damping step in swing flexion); each phase's clone is ``base.clone(**row)``,
validated by the base learner, and the table is part of the artifact's config.

Phase order: ``phases`` when given; else the phases of the problem the tuples were extracted for
(``provenance["problem"]``, a registered :class:`~gaitdata.problems.ProblemSpec`) when every
phase of the tuples is one of them; else the tuples' own order.

Per-phase action bounds, first match wins: ``action_bounds[phase]``; the base learner's own
``action_bounds``; the rows ``"<phase>.<action name>"`` of that problem's per-update
``action_bounds`` (for the knee Table I) when it names every action of the phase; otherwise none.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError, DatasetFormatError
from gaitdata.problems import ProblemSpec, get_problem, problem_names
from learners.base import (
    REGISTRY,
    ExampleData,
    Invalid,
    Learner,
    Param,
    as_tuples,
    bounds_param,
    check_keys,
    data_hash,
    register,
)
from learners.qpi import QuadraticPolicyIteration

__all__ = ["PhasedPolicy", "from_config"]

Array = NDArray[np.float64]


def _base_param() -> Param:
    text = (
        "an unfitted learner (e.g. QuadraticPolicyIteration()) or "
        "{'learner': name, 'config': {...}}"
    )

    def check(v: Any) -> Learner:
        if isinstance(v, Mapping) and isinstance(v.get("learner"), str):
            cls = REGISTRY.get(v["learner"])
            if cls is None or cls is PhasedPolicy:
                raise Invalid(text)
            return cls(**dict(v.get("config") or {}))
        if isinstance(v, Learner) and not isinstance(v, PhasedPolicy):
            return v.clone()
        raise Invalid(text)

    return Param(check)


def _phase_bounds_param() -> Param:
    inner = bounds_param()
    text = "None or a mapping phase -> (m, 2) array of (low, high) pairs"

    def check(v: Any) -> dict[str, Array] | None:
        if v is None:
            return None
        if not isinstance(v, Mapping):
            raise Invalid(text)
        out = {}
        for k, b in v.items():
            try:
                checked = inner.check(b)
            except Invalid as err:
                raise Invalid(f"{text} (phase {k!r}: {err})") from None
            if checked is None:
                raise Invalid(text)
            out[str(k)] = checked
        return out

    return Param(check)


def _phase_params_param() -> Param:
    text = "None or a mapping phase -> {parameter: value} of the base learner's parameters"

    def check(v: Any) -> dict[str, dict[str, Any]] | None:
        if v is None:
            return None
        if not isinstance(v, Mapping) or not all(
            isinstance(k, str)
            and k
            and isinstance(row, Mapping)
            and all(isinstance(n, str) for n in row)
            for k, row in v.items()
        ):
            raise Invalid(text)
        return {str(k): dict(row) for k, row in v.items()}

    return Param(check)


def _phases_param() -> Param:
    text = "None or a list of distinct phase names"

    def check(v: Any) -> list[str] | None:
        if v is None:
            return None
        if isinstance(v, str) or not all(isinstance(p, str) and p for p in v):
            raise Invalid(text)
        out = list(v)
        if len(set(out)) != len(out) or not out:
            raise Invalid(text)
        return out

    return Param(check)


@register
class PhasedPolicy(Learner):
    """A base learner fitted per FSM phase, predicting the phase-major concatenated update.

    Parameters: ``base`` the unfitted template learner (cloned per phase); ``action_bounds``
    optional mapping phase -> (du, 2) physical bounds; ``phase_params`` optional mapping phase ->
    {parameter: value} overrides of ``base``'s configuration in that phase (module docstring);
    ``safe_range`` optional mapping phase -> (du, 2) setting bounds (the projection); ``phases``
    the order of the concatenation
    (default: the order of the tuples' problem's phases when every phase is one of them, else
    order of first appearance; module docstring).

    Fitted: ``policies_`` dict phase -> fitted learner; ``phases_``; ``state_names_`` /
    ``action_names_`` phase-major (``"STF.peak_error_rad"``…); ``data_hash_``.
    """

    params: ClassVar[dict[str, Param]] = {
        "base": _base_param(),
        "action_bounds": _phase_bounds_param(),
        "phases": _phases_param(),
        "safe_range": _phase_bounds_param(),
        "phase_params": _phase_params_param(),
    }
    _fitted_attrs: ClassVar[tuple[str, ...]] = ("policies_", "phases_")

    base: Learner
    action_bounds: dict[str, Array] | None
    phases: list[str] | None
    safe_range: dict[str, Array] | None
    phase_params: dict[str, dict[str, Any]] | None

    def __init__(
        self,
        *,
        base: Any = None,
        action_bounds: Any = None,
        phases: Any = None,
        safe_range: Any = None,
        phase_params: Any = None,
    ) -> None:
        if base is None:
            from learners.qpi import QuadraticPolicyIteration

            base = QuadraticPolicyIteration()
        self._set_params(
            base=base,
            action_bounds=action_bounds,
            phases=phases,
            safe_range=safe_range,
            phase_params=phase_params,
        )
        if self.phase_params:
            for phase, row in self.phase_params.items():
                bad = sorted(set(row) - set(self.base.params) | set(row) & {"action_bounds"})
                if bad:
                    raise ConfigError(
                        f"PhasedPolicy: phase_params[{phase!r}] has {', '.join(map(repr, bad))}; "
                        f"expected parameters of {type(self.base).__name__} "
                        f"({', '.join(k for k in self.base.params if k != 'action_bounds')}); "
                        "per-phase action bounds go in action_bounds"
                    )
                self.base.clone(**row)  # validated by the base learner now, not at fit

    @property
    def uses_settings(self) -> bool:
        """``predict`` takes ``settings=`` (those in force) to project onto the safe range."""
        return self.safe_range is not None

    def config_json(self) -> dict[str, Any]:
        from gaitdata.util import to_jsonable

        return {
            "base": {"learner": type(self.base).__name__, "config": self.base.config_json()},
            "action_bounds": to_jsonable(self.action_bounds),
            "phases": self.phases,
            "safe_range": to_jsonable(self.safe_range),
            "phase_params": to_jsonable(self.phase_params),
        }

    # ------------------------------------------------------------------ fitting
    def fit(self, data: Any) -> PhasedPolicy:
        """Fit one clone of ``base`` per phase of a :class:`TupleSet` with a phase column."""
        ts = as_tuples(data, type(self).__name__)
        present = ts.phases
        if self.phases is not None:
            order = list(self.phases)
            missing = [p for p in order if p not in present]
            if missing:
                raise DatasetFormatError(
                    f"PhasedPolicy: no tuples for phase(s) {', '.join(missing)}; the tuples have "
                    f"{', '.join(repr(p) for p in present)}"
                )
        else:
            spec = tuples_problem(ts)
            if spec is not None and spec.phases and all(p in spec.phases for p in present):
                order = [p for p in spec.phases if p in present]
            else:
                order = present
        spec = tuples_problem(ts)
        own = self.base.get_params().get("action_bounds")
        policies: dict[str, Learner] = {}
        unknown = sorted(set(self.phase_params or {}) - set(order))
        if unknown:
            raise ConfigError(
                f"PhasedPolicy: phase_params for phase(s) {', '.join(unknown)} that the tuples do "
                f"not have (they have {', '.join(order)})"
            )
        for phase in order:
            overrides: dict[str, Any] = dict((self.phase_params or {}).get(phase, {}))
            if "action_bounds" in self.base.params:
                if self.action_bounds is not None and phase in self.action_bounds:
                    overrides["action_bounds"] = self.action_bounds[phase]
                elif own is None and spec is not None:
                    box = phase_rows(spec.action_names, spec.action_bounds, phase, ts.action_names)
                    if box is not None:
                        overrides["action_bounds"] = box
            policies[phase] = self.base.clone(**overrides).fit(ts.select(phase))
        self.policies_ = policies
        self.phases_ = order
        self.state_names_ = [f"{p}.{n}" for p in order for n in ts.state_names]
        self.action_names_ = [f"{p}.{n}" for p in order for n in ts.action_names]
        self.state_units_ = [
            u for _ in order for u in (ts.state_units or [None] * len(ts.state_names))
        ]
        self.action_units_ = [
            u for _ in order for u in (ts.action_units or [None] * len(ts.action_names))
        ]
        self._dims = (len(ts.state_names), len(ts.action_names))
        self.data_hash_ = data_hash(ts)
        return self

    # ------------------------------------------------------------------ prediction
    def predict(self, x: Any, *, settings: Any = None) -> Array:
        """Per-phase actions, concatenated: x (P·dx,) or (B, P·dx) -> (P·du,) or (B, P·du), SI.

        ``settings`` (P·du,) or (B, P·du), the settings in force (phase-major, as the actions):
        with ``safe_range`` configured, each phase's update is the minimiser of its Q̂ over the
        room left to the safe range (module docstring); ignored without ``safe_range``.
        """
        self._check_fitted("predict")
        a = np.asarray(x, dtype=np.float64)
        dx = self._dims[0]
        width = dx * len(self.phases_)
        if a.ndim not in (1, 2) or a.shape[-1] != width:
            from gaitdata.errors import ConfigError

            raise ConfigError(
                f"PhasedPolicy: predict expects x of shape ({width},) or (B, {width}) — "
                f"phase-major {', '.join(self.phases_)} × {dx} states — got {a.shape}"
            )
        xx = np.atleast_2d(a)
        rooms = self._rooms(settings, xx.shape[0])
        parts = []
        for k, p in enumerate(self.phases_):
            xk = xx[:, k * dx : (k + 1) * dx]
            pol = self.policies_[p]
            if rooms is None or p not in rooms:
                parts.append(np.atleast_2d(pol.predict(xk)))
                continue
            lo, hi = rooms[p]
            if isinstance(pol, QuadraticPolicyIteration):  # the exact per-state box QP
                parts.append(np.atleast_2d(pol.predict(xk, low=lo, high=hi)))
            else:
                parts.append(np.clip(np.atleast_2d(pol.predict(xk)), lo, hi))
        out = np.hstack(parts)
        return out[0] if a.ndim == 1 else out

    def _rooms(self, settings: Any, n: int) -> dict[str, tuple[Array, Array]] | None:
        """Per phase the (n, du) box of increments that keeps ``settings`` inside the safe range,
        intersected with the phase's action bounds (never empty, see the module docstring)."""
        if settings is None or self.safe_range is None:
            return None
        du = self._dims[1]
        width = du * len(self.phases_)
        s = np.atleast_2d(np.asarray(settings, dtype=np.float64))
        if s.shape != (n, width) or not np.all(np.isfinite(s)):
            raise ConfigError(
                f"PhasedPolicy: predict settings must be finite with shape ({width},) or "
                f"({n}, {width}), phase-major {', '.join(self.phases_)} x {du}; got "
                f"{np.shape(settings)}"
            )
        out = {}
        for k, p in enumerate(self.phases_):
            box = self.safe_range.get(p)
            if box is None:
                continue
            if box.shape != (du, 2):
                raise ConfigError(
                    f"PhasedPolicy: safe_range[{p!r}] has shape {box.shape}, expected ({du}, 2)"
                )
            sk = s[:, k * du : (k + 1) * du]
            b = _phase_action_bounds(self.policies_[p], du)
            lo = np.clip(box[:, 0] - sk, b[:, 0], b[:, 1])
            hi = np.clip(box[:, 1] - sk, b[:, 0], b[:, 1])
            out[p] = (lo, np.maximum(hi, lo))
        return out

    # ------------------------------------------------------------------ reports
    def summary(self) -> dict[str, Any]:
        self._check_fitted("summarise")
        return {
            "learner": type(self).__name__,
            "base": type(self.base).__name__,
            "phases": {p: self.policies_[p].summary() for p in self.phases_},
        }

    def report_lines(self, tag: str = "") -> list[str]:
        self._check_fitted("report")
        head = f"{tag}." if tag else ""
        return [ln for p in self.phases_ for ln in self.policies_[p].report_lines(tag=head + p)]

    def plots(self) -> dict[str, Callable[[Path], None]]:
        from learners.plots import convergence_plot

        got = {p: self.policies_[p].history() for p in self.phases_}
        hist = {p: h for p, h in got.items() if h is not None}
        if not any(h.size for h in hist.values()):
            return {}
        return {"convergence.png": lambda path: convergence_plot(hist, path)}

    # ------------------------------------------------------------------ persistence
    def _fitted_state(self) -> tuple[dict[str, Any], dict[str, NDArray[Any]]]:
        sub: dict[str, Any] = {}
        arrays: dict[str, NDArray[Any]] = {}
        for p in self.phases_:
            pol = self.policies_[p]
            fields, arr = pol._fitted_state()
            sub[p] = {"learner": type(pol).__name__, "config": pol.config_json(), **fields}
            arrays.update({f"{p}/{k}": v for k, v in arr.items()})
        evaluation = {sub[p].get("evaluation") for p in self.phases_}
        fields = {
            "features": {"state": self.state_names_, "action": self.action_names_},
            "units": {
                "state": self.state_units_,
                "action": self.action_units_,
            },
            "normaliser": {p: sub[p].get("normaliser") for p in self.phases_},
            "data_hash": self.data_hash_,
            "evaluation": (
                evaluation.pop() if len(evaluation) == 1 else sorted(map(str, evaluation))
            ),
            "phases": self.phases_,
            "dims": list(self._dims),
            "policies": sub,
        }
        return fields, arrays

    @classmethod
    def _restore(
        cls, config: dict[str, Any], doc: Mapping[str, Any], arrays: Mapping[str, NDArray[Any]]
    ) -> PhasedPolicy:
        obj = cls(**config)
        phases = [str(p) for p in doc["phases"]]
        policies: dict[str, Learner] = {}
        for p in phases:
            sd = doc["policies"][p]
            sub_cls = REGISTRY[str(sd["learner"])]
            pre = f"{p}/"
            sub_arrays = {k[len(pre) :]: v for k, v in arrays.items() if k.startswith(pre)}
            policies[p] = sub_cls._restore(dict(sd["config"]), sd, sub_arrays)
        obj.policies_ = policies
        obj.phases_ = phases
        obj.state_names_ = list(doc["features"]["state"])
        obj.action_names_ = list(doc["features"]["action"])
        obj.state_units_ = list(doc["units"]["state"])
        obj.action_units_ = list(doc["units"]["action"])
        dims = [int(d) for d in doc["dims"]]
        obj._dims = (dims[0], dims[1])
        obj.data_hash_ = str(doc["data_hash"])
        return obj

    @classmethod
    def example_data(cls, seed: int = 0) -> ExampleData:
        """Two phases ``A``, ``B`` of 24 tuples each (x 2 states, u 3 actions in ±0.3, a stable
        linear stand-in), 5 concatenated states (5, 4), the default base learner."""
        from gaitdata.tuples import TupleSet

        rng = np.random.default_rng(seed)
        xs, us, xns, ph = [], [], [], []
        for phase in ("A", "B"):
            x = rng.uniform(-0.1, 0.1, (24, 2))
            u = rng.uniform(-0.3, 0.3, (24, 3))
            xn = 0.7 * x + u @ np.array([[0.02, 0.0, 0.9], [0.0, 0.5, 0.05]]).T
            xs.append(x)
            us.append(u)
            xns.append(xn + 1e-3 * rng.normal(size=x.shape))
            ph += [phase] * 24
        data = TupleSet(x=np.vstack(xs), u=np.vstack(us), x_next=np.vstack(xns),
                        state_names=["e0", "e1"], action_names=["a0", "a1", "a2"],
                        phase=np.asarray(ph))
        states = np.random.default_rng(seed + 6).uniform(-0.05, 0.05, (5, 4))
        return ExampleData(data, states, {"action_bounds": {p: [[-0.3, 0.3]] * 3
                                                              for p in ("A", "B")}})


def _phase_action_bounds(pol: Learner, du: int) -> Array:
    """A fitted phase policy's (du, 2) action bounds (±inf when it has none)."""
    b = getattr(pol, "bounds_", None)
    if b is None:
        b = pol.get_params().get("action_bounds")
    if b is None:
        return np.column_stack([np.full(du, -np.inf), np.full(du, np.inf)])
    return np.asarray(b, dtype=np.float64)


def tuples_problem(ts: Any) -> ProblemSpec | None:
    """The registered problem the tuples were extracted for (``provenance["problem"]``), or
    ``None`` when they name none or it is not registered."""
    name = (getattr(ts, "provenance", None) or {}).get("problem")
    if not isinstance(name, str) or name not in problem_names():
        return None
    return get_problem(name)


def phase_rows(
    names: Sequence[str], table: NDArray[np.float64] | None, phase: str, dims: Sequence[str]
) -> NDArray[np.float64] | None:
    """The rows ``"<phase>.<dim>"`` of ``table`` (one row per name of ``names``) for each of
    ``dims``, shape (len(dims), …), a copy; ``None`` when ``table`` is None or a name is missing."""
    if table is None:
        return None
    where = {n: i for i, n in enumerate(names)}
    rows = [where.get(f"{phase}.{d}") for d in dims]
    if any(r is None for r in rows):
        return None
    return np.asarray(table, dtype=np.float64)[[r for r in rows if r is not None]].copy()


def problem_safe_range(
    name: str, ts: Any, where: str
) -> dict[str, NDArray[np.float64]]:
    """Per phase of ``ts`` the safe range (du, 2) of the settings its actions change, from the
    problem ``name``: a registered problem, or the one whose name starts with ``name + "-"``."""
    known = problem_names()
    matches = [name] if name in known else [p for p in known if p.startswith(name + "-")]
    if len(matches) != 1:
        raise ConfigError(
            f"{where}: config safe_range must be a problem's name (one of {', '.join(known)}) or "
            f"a per-phase table of (m, 2) setting bounds, got {name!r}"
        )
    spec = get_problem(matches[0])
    out: dict[str, NDArray[np.float64]] = {}
    for phase in [p for p in ts.phases if p]:
        box = phase_rows(spec.setting_names, spec.safe_range, phase, ts.action_names)
        if box is None:
            raise ConfigError(
                f"{where}: config safe_range {name!r}: problem {spec.name!r} has no safe range "
                f"for phase {phase!r} and actions {', '.join(ts.action_names)}"
            )
        out[phase] = box
    return out


def from_config(cls: type[Learner], config: Mapping[str, Any], data: Any) -> Learner:
    """The learner ``gait fit`` builds for ``cls`` from a TOML ``config`` and the loaded ``data``.

    A learner with ``phase_wise = True`` (e.g. quadratic policy iteration) fitted on tuples that
    carry FSM phases becomes a :class:`PhasedPolicy` over it — one policy per phase, saved as one
    artifact; its ``action_bounds`` may then be a table of per-phase (m, 2) arrays (default per
    phase: the tuples' problem's bounds, e.g. Table I for the knee). ``safe_range`` (phased only): a
    per-phase table of (m, 2) setting bounds, or a problem's name (``"knee-fsm"``, or a prefix
    before its dash such as ``"knee"``) for that problem spec's ``safe_range``: the
    :class:`PhasedPolicy` safe-range projection. ``phase_params`` (phased only): a table phase ->
    {parameter: value} of per-phase overrides (e.g. ``[phase_params.SWF] Ru = [0.1, 0.1, 1.0]``).
    Every other learner: its own
    :meth:`~learners.base.Learner.from_cli_config`.
    """
    name = cls.cli_name or cls.__name__
    if not cls.phase_wise or cls.data_kind != "tuples":
        return cls.from_cli_config(config, data)
    check_keys(
        f"gait fit {name}: config", list(config), [*cls.params, "safe_range", "phase_params"]
    )
    ts = as_tuples(data, f"gait fit {name}")
    bounds = config.get("action_bounds")
    safe = config.get("safe_range")
    per_phase = config.get("phase_params")
    if isinstance(safe, str):
        safe = problem_safe_range(safe, ts, f"gait fit {name}")
    if not [p for p in ts.phases if p]:
        if isinstance(bounds, Mapping) or safe is not None or per_phase is not None:
            raise ConfigError(
                f"gait fit {name}: config action_bounds as a per-phase table, safe_range and "
                "phase_params need tuples with phase labels; give one (m, 2) array and neither "
                "safe_range nor phase_params"
            )
        return cls(**dict(config))
    rest: dict[str, Any] = {
        k: v for k, v in config.items() if k not in ("action_bounds", "safe_range", "phase_params")
    }
    if bounds is None or isinstance(bounds, Mapping):
        return PhasedPolicy(
            base=cls(**rest), action_bounds=bounds, safe_range=safe, phase_params=per_phase
        )
    rest["action_bounds"] = bounds
    return PhasedPolicy(base=cls(**rest), safe_range=safe, phase_params=per_phase)
