"""Safety gates: checks a policy's closed-loop trajectories must pass before it goes onto a device.

Every gate is a pure function of a :class:`Trajectories` record (what a closed-loop run produced)
and the :class:`~gaitdata.problems.ProblemSpec` of the problem (its names, units and limits); it
returns a :class:`GateResult` with *every* violation found (episode, update, dimension, value,
limit, message) and summary metrics. Nothing here knows one system's sizes.

Update indexing (the same in every array): update 0 is the initial setting, observed before the
policy acts; after observing update ``k − 1`` the policy's output ``actions[:, k − 1]`` is applied,
giving ``settings[:, k]``, which is in force during update ``k``.

The generic gates (names as they appear in reports), each run when the spec defines its limits:

- ``action_bounds``: every action inside the per-update box ``spec.action_bounds``;
- ``rate_limit``: every applied change of the settings per update ``|s(k) − s(k−1)|`` at most
  ``spec.rate_limits()`` (a device team sets its firmware slew limit here; the gate is on the
  *applied* trajectory, so it also catches settings that jump for any other reason);
- ``safe_range``: every setting in force inside ``spec.safe_range``;
- one gate per :class:`~gaitdata.problems.SignalRange` of the spec (e.g. the knee's
  ``knee_range_of_motion``): every cycle's signal inside its range;
- then the gates the simulator declares for itself (e.g. the knee's ``torque_limit``);
- ``finite`` (always): no NaN/inf in actions, settings, states or the simulation;
- ``convergence`` (with ``spec.tolerance``): per episode, every state dimension inside its band from
  some update ``k ≤ spec.converge_within`` through the last update of the run.

:class:`GateConfig` holds a user's overrides of the spec's limits (display units where a person
types them); :meth:`GateConfig.apply` gives the spec the gates run against.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from gaitdata.problems import Dim, ProblemSpec, SignalRange

__all__ = [
    "Gate",
    "GateConfig",
    "GateResult",
    "Trajectories",
    "Violation",
    "convergence_updates",
    "evaluate_gates",
    "gate_action_bounds",
    "gate_convergence",
    "gate_finite",
    "gate_names",
    "gate_rate_limit",
    "gate_safe_range",
    "gate_signal_range",
    "verdict_lines",
]

Array = NDArray[np.float64]

# Relative slack for float comparisons against a limit: an action exactly at a bound that went
# through a normalise/denormalise round trip must not count as a violation.
_REL_TOL = 1e-9


@dataclass(frozen=True)
class Violation:
    """One breach of one gate.

    ``episode``/``update`` index the run (``update`` is ``None`` for whole-episode findings);
    ``what`` names the dimension or signal; ``value`` and ``limit`` are SI (``limit`` is the bound
    that was crossed); ``message`` is one human line in display units.
    """

    gate: str
    episode: int
    update: int | None
    what: str
    value: float
    limit: float
    message: str

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class GateResult:
    """The outcome of one gate: ``passed`` iff ``violations`` is empty; ``metrics`` summarise it."""

    name: str
    passed: bool
    description: str
    violations: list[Violation] = field(default_factory=list)
    metrics: dict[str, Any] = field(default_factory=dict)

    def to_dict(self, max_violations: int | None = 200) -> dict[str, Any]:
        """JSON-ready dict; at most ``max_violations`` violations listed (all are counted)."""
        listed = self.violations if max_violations is None else self.violations[:max_violations]
        return {
            "name": self.name,
            "passed": self.passed,
            "description": self.description,
            "n_violations": len(self.violations),
            "violations": [v.to_dict() for v in listed],
            "violations_truncated": len(listed) < len(self.violations),
            "metrics": self.metrics,
        }

    def failed_episodes(self) -> set[int]:
        return {v.episode for v in self.violations}


class Gate(Protocol):
    """A gate a simulator declares: ``name`` and ``(traj, spec) -> GateResult``."""

    name: str

    def __call__(self, traj: Trajectories, spec: ProblemSpec) -> GateResult: ...


@dataclass
class Trajectories:
    """What a closed-loop run produced, for E episodes, U updates, C cycles per update.

    ``state`` (E, U+1, n_state): the update-mean state the policy saw (spec order).
    ``settings`` (E, U+1, n_settings): the settings in force during each update, SI.
    ``actions`` (E, U, n_action): the policy's outputs (``actions[:, k-1]`` led to
    ``settings[:, k]``).
    ``signals``: per-cycle signals by name, each (E, U+1, C) (e.g. ``knee_min_rad``); ``finite``
    (E, U+1, C) bool per cycle. ``extras``: anything else a simulator records for its report
    (arrays or JSON-able values; not gated generically).
    """

    state: Array
    settings: Array
    actions: Array
    signals: dict[str, NDArray[Any]] = field(default_factory=dict)
    finite: NDArray[np.bool_] | None = None
    extras: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.state = np.asarray(self.state, dtype=np.float64)
        self.settings = np.asarray(self.settings, dtype=np.float64)
        self.actions = np.asarray(self.actions, dtype=np.float64)
        problems = []
        if self.state.ndim != 3:
            problems.append(f"state shape {self.state.shape}, expected (E, U+1, n_state)")
            raise ConfigError([f"Trajectories: {p}" for p in problems])
        e, u1 = self.state.shape[:2]
        if self.settings.ndim != 3 or self.settings.shape[:2] != (e, u1):
            problems.append(
                f"settings shape {self.settings.shape}, expected ({e}, {u1}, n_settings)"
            )
        if self.actions.ndim != 3 or self.actions.shape[:2] != (e, u1 - 1):
            problems.append(
                f"actions shape {self.actions.shape}, expected ({e}, {u1 - 1}, n_action)"
            )
        if self.finite is None:
            self.finite = np.ones((e, u1, 1), dtype=bool)
        self.finite = np.asarray(self.finite, dtype=bool)
        for name, arr in (("finite", self.finite), *self.signals.items()):
            if np.ndim(arr) != 3 or np.shape(arr)[:2] != (e, u1):
                problems.append(
                    f"{name} shape {np.shape(arr)}, expected (E, U+1, C) = ({e}, {u1}, C)"
                )
        if problems:
            raise ConfigError([f"Trajectories: {p}" for p in problems])

    @property
    def n_episodes(self) -> int:
        return int(self.state.shape[0])

    @property
    def n_updates(self) -> int:
        return int(self.state.shape[1] - 1)

    def check_spec(self, spec: ProblemSpec) -> None:
        """ConfigError unless the arrays have the spec's widths."""
        problems = []
        for name, arr, n in (
            ("state", self.state, spec.n_state),
            ("settings", self.settings, spec.n_settings),
            ("actions", self.actions, spec.n_action),
        ):
            if arr.shape[2] != n:
                problems.append(
                    f"Trajectories: {name} has {arr.shape[2]} dimensions, the problem "
                    f"{spec.name!r} has {n}"
                )
        if problems:
            raise ConfigError(problems)


@dataclass(frozen=True)
class GateConfig:
    """A user's overrides of the problem's limits (everything ``None``/empty: the spec's own).

    ``converge_within`` / ``hold_updates``: the convergence deadline and the updates after it over
    which the state must stay in the band. ``tolerance``: band half-widths by state name or base
    name (``"peak_error_rad"`` for every phase), in the dim's **display unit** (° for angles, % for
    fractions). ``signal_limits``: gate name -> (low, high) in display units (``None`` keeps that
    side). ``action_bounds`` (n_action, 2), ``rate_limit`` (n_settings,), ``safe_range``
    (n_settings, 2): SI. ``sim``: parameters of simulator-declared gates, by gate name
    (e.g. ``{"torque_limit": {"limit_nm": 90.0}}``).
    """

    converge_within: int | None = None
    hold_updates: int | None = None
    tolerance: Mapping[str, float] = field(default_factory=dict)
    signal_limits: Mapping[str, tuple[float | None, float | None]] = field(default_factory=dict)
    action_bounds: Any = None
    rate_limit: Any = None
    safe_range: Any = None
    sim: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        problems: list[str] = []
        for name, lo in (("converge_within", 1), ("hold_updates", 0)):
            v = getattr(self, name)
            if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < lo):
                problems.append(f"GateConfig: {name} must be an integer >= {lo}, got {v!r}")
        for k, v in self.tolerance.items():
            if not (
                isinstance(v, int | float)
                and not isinstance(v, bool)
                and math.isfinite(v)
                and v > 0
            ):
                problems.append(f"GateConfig: tolerance {k} must be a positive number, got {v!r}")
        for k, lim in self.signal_limits.items():
            if not (isinstance(lim, tuple | list) and len(lim) == 2):
                problems.append(f"GateConfig: signal_limits {k} must be (low, high), got {lim!r}")
        if problems:
            raise ConfigError(problems)

    def apply(self, spec: ProblemSpec) -> ProblemSpec:
        """The spec with these overrides applied (a new spec; ConfigError for unknown names)."""
        out = spec.with_deadline(self.converge_within, self.hold_updates)
        out = out.with_tolerance(dict(self.tolerance))
        problems: list[str] = []
        for gate, (lo, hi) in self.signal_limits.items():
            try:
                rng = out.signal_range(gate)
            except KeyError as err:
                problems.append(str(err.args[0]))
                continue
            d = rng.dim
            new_lo = rng.low if lo is None else d.from_display(float(lo))
            new_hi = rng.high if hi is None else d.from_display(float(hi))
            if new_lo is not None and new_hi is not None and not new_lo < new_hi:
                problems.append(f"gates.{gate}: low {lo} must be below high {hi}")
                continue
            out = out.with_signal_limits(gate, new_lo, new_hi)
        boxes: dict[str, Any] = {}
        for attr in ("action_bounds", "rate_limit", "safe_range"):
            if getattr(self, attr) is not None:
                boxes[attr] = getattr(self, attr)
        if problems:
            raise ConfigError(problems)
        if boxes:
            out = replace(out, **boxes)
        return out

    def to_dict(self) -> dict[str, Any]:
        from gaitdata.util import to_jsonable

        d: dict[str, Any] = to_jsonable(asdict(self))
        return d


# ------------------------------------------------------------------------------------- helpers


def _slack(limit: Array) -> Array:
    return _REL_TOL * np.maximum(np.abs(limit), 1e-12)


def _si_and_display(d: Dim, value: float) -> str:
    """A value in SI and, where the display unit differs, in display units."""
    if d.shown_unit == d.unit:
        return d.show(value, 6)
    unit = "" if d.unit == "1" else f" {d.unit}"
    return f"{value:.6g}{unit} ({d.show(value)})"


def _fixed(d: Dim, value: float, fmt: str) -> str:
    """``value`` in display units with a fixed format (``"+.2f"``) and the unit."""
    unit = d.shown_unit
    sep = "" if unit == "°" else " "
    suffix = "" if unit == "1" else sep + unit
    return f"{format(value * d.display_scale, fmt)}{suffix}"


def _box_violations(
    gate: str,
    values: Array,
    box: Array,
    dims: Sequence[Dim],
    update_offset: int,
    what: str,
) -> list[Violation]:
    """Violations of ``box`` (n, 2) by ``values`` (E, k, n); NaN is left to the finite gate."""
    lo, hi = box[:, 0], box[:, 1]
    below = values < lo - _slack(lo)
    above = values > hi + _slack(hi)
    out: list[Violation] = []
    for e, k, j in np.argwhere(below | above):
        v = float(values[e, k, j])
        is_low = bool(below[e, k, j])
        lim = float(lo[j] if is_low else hi[j])
        d = dims[j]
        out.append(
            Violation(
                gate=gate,
                episode=int(e),
                update=int(k) + update_offset,
                what=d.name,
                value=v,
                limit=lim,
                message=(
                    f"episode {e}, update {int(k) + update_offset}: {what} {d.name} = "
                    f"{_si_and_display(d, v)} {'below' if is_low else 'above'} the "
                    f"{'low' if is_low else 'high'} limit {_si_and_display(d, lim)}"
                ),
            )
        )
    return out


# ------------------------------------------------------------------------------------- gates


def _gate_note(problem: str, gate: str) -> str:
    """The suffix of ``gate``'s description a system registers (``"gate.<name>"`` of its hook
    ``<problem>.report_captions``, e.g. the paper's table the bounds come from), else ``""``."""
    from gaitdata import registry

    own = registry.hook(problem, "report_captions")
    return str(dict(own or {}).get(f"gate.{gate}", ""))


def gate_action_bounds(traj: Trajectories, spec: ProblemSpec) -> GateResult:
    """Every action ``actions[e, k]`` inside the per-update box ``spec.action_bounds``."""
    assert spec.action_bounds is not None
    box = np.asarray(spec.action_bounds, dtype=np.float64)
    viol = _box_violations("action_bounds", traj.actions, box, spec.action, 1, "action")
    finite = np.isfinite(traj.actions)
    width = np.maximum(np.abs(box).max(axis=1), 1e-12)
    frac = np.where(finite, np.abs(traj.actions) / width, 0.0)
    return GateResult(
        name="action_bounds",
        passed=not viol,
        description="each update's action inside the per-update bounds"
        + _gate_note(spec.name, "action_bounds"),
        violations=viol,
        metrics={
            "max_fraction_of_bound": float(frac.max()) if frac.size else 0.0,
            "fraction_of_updates_at_bound": float((frac >= 1.0 - 1e-6).any(axis=2).mean())
            if frac.size
            else 0.0,
        },
    )


def gate_rate_limit(traj: Trajectories, spec: ProblemSpec) -> GateResult:
    """Every applied change ``|settings[k] − settings[k−1]|`` at most ``spec.rate_limits()``."""
    lim = spec.rate_limits()
    assert lim is not None
    step = np.abs(np.diff(traj.settings, axis=1))  # (E, U, n_settings)
    over = step > lim + _slack(lim)
    viol = []
    dims = spec.setting_dims
    for e, k, j in np.argwhere(over):
        v = float(step[e, k, j])
        d = dims[j]
        viol.append(
            Violation(
                gate="rate_limit",
                episode=int(e),
                update=int(k) + 1,
                what=d.name,
                value=v,
                limit=float(lim[j]),
                message=(
                    f"episode {e}, update {int(k) + 1}: {d.name} changed by "
                    f"{_si_and_display(d, v)} in one update, above the rate limit "
                    f"{_si_and_display(d, float(lim[j]))}"
                ),
            )
        )
    fin = np.where(np.isfinite(step), step, 0.0)
    ratio = fin / np.maximum(lim, 1e-12)
    return GateResult(
        name="rate_limit",
        passed=not viol,
        description="applied change of the settings per update within the slew limit",
        violations=viol,
        metrics={"max_fraction_of_limit": float(ratio.max()) if ratio.size else 0.0},
    )


def gate_safe_range(traj: Trajectories, spec: ProblemSpec) -> GateResult:
    """Every setting in force inside ``spec.safe_range``."""
    assert spec.safe_range is not None
    box = np.asarray(spec.safe_range, dtype=np.float64)
    viol = _box_violations("safe_range", traj.settings, box, spec.setting_dims, 0, "setting")
    span = np.maximum(box[:, 1] - box[:, 0], 1e-12)
    s = np.where(np.isfinite(traj.settings), traj.settings, np.nan)
    rel = (s - box[:, 0]) / span
    margin = np.nanmin(np.minimum(rel, 1.0 - rel)) if np.isfinite(rel).any() else float("nan")
    return GateResult(
        name="safe_range",
        passed=not viol,
        description="every setting in force inside the safe range",
        violations=viol,
        metrics={"min_margin_fraction_of_range": float(margin)},
    )


def gate_signal_range(traj: Trajectories, rng: SignalRange) -> GateResult:
    """Every cycle's low signal at least ``rng.low``, its high signal at most ``rng.high``."""
    d = rng.dim
    lo_name, hi_name = rng.signals
    missing = [n for n in (lo_name, hi_name) if n is not None and n not in traj.signals]
    if missing:
        raise ConfigError(
            f"gate {rng.gate}: the simulator recorded no signal {', '.join(missing)}; it records "
            f"{', '.join(sorted(traj.signals)) or 'none'}"
        )
    viol: list[Violation] = []
    metrics: dict[str, Any] = {"unit": d.shown_unit}
    for side, name, limit in (("low", lo_name, rng.low), ("high", hi_name, rng.high)):
        if name is None or limit is None:
            continue
        arr = np.asarray(traj.signals[name], dtype=np.float64)
        bad = arr < limit if side == "low" else arr > limit
        for e, k, c in np.argwhere(bad):
            v = float(arr[e, k, c])
            viol.append(
                Violation(
                    rng.gate,
                    int(e),
                    int(k),
                    name,
                    v,
                    float(limit),
                    f"episode {e}, update {k}, cycle {c}: {rng.what} reached {_fixed(d, v, '.1f')} "
                    f"{'below' if side == 'low' else 'above'} the limit {d.show(limit)}",
                )
            )
        fin = arr[np.isfinite(arr)]
        key = "min" if side == "low" else "max"
        metrics[f"{name}_{key}"] = (
            float((fin.min() if side == "low" else fin.max()) * d.display_scale)
            if fin.size
            else None
        )
    return GateResult(
        name=rng.gate,
        passed=not viol,
        description=rng.describe(),
        violations=viol,
        metrics=metrics,
    )


def gate_finite(traj: Trajectories, spec: ProblemSpec) -> GateResult:
    """No NaN/inf anywhere: actions, settings, states, simulated cycles."""
    viol: list[Violation] = []
    for e, k, j in np.argwhere(~np.isfinite(traj.actions)):
        name = spec.action[j].name
        viol.append(
            Violation(
                "finite",
                int(e),
                int(k) + 1,
                f"action {name}",
                float(traj.actions[e, k, j]),
                0.0,
                f"episode {e}, update {int(k) + 1}: the policy returned "
                f"{traj.actions[e, k, j]} for {name}",
            )
        )
    for e, k in np.argwhere(~np.isfinite(traj.settings).all(axis=2)):
        viol.append(
            Violation(
                "finite",
                int(e),
                int(k),
                "settings",
                float("nan"),
                0.0,
                f"episode {e}, update {k}: non-finite settings",
            )
        )
    for e, k in np.argwhere(~np.isfinite(traj.state).all(axis=2)):
        viol.append(
            Violation(
                "finite",
                int(e),
                int(k),
                "state",
                float("nan"),
                0.0,
                f"episode {e}, update {k}: non-finite state",
            )
        )
    assert traj.finite is not None
    for e, k, c in np.argwhere(~traj.finite):
        viol.append(
            Violation(
                "finite",
                int(e),
                int(k),
                "simulation",
                float("nan"),
                0.0,
                f"episode {e}, update {k}, cycle {c}: the simulation produced NaN/inf",
            )
        )
    return GateResult(
        name="finite",
        passed=not viol,
        description="no NaN/inf in actions, settings, states or the simulation",
        violations=viol,
        metrics={"non_finite_cycles": int((~traj.finite).sum())},
    )


def convergence_updates(state: Array, tolerance: Array) -> NDArray[np.int64]:
    """First update from which every state dim stays inside the band to the end, per episode (E,).

    ``state`` (E, U+1, n), ``tolerance`` (n,). ``-1`` when the last update is itself outside.
    """
    inside = np.all(np.abs(state) <= tolerance, axis=2)  # (E, U+1); NaN counts as outside
    # suffix "all inside": reversed cumulative product
    stays = np.flip(np.cumprod(np.flip(inside, axis=1), axis=1), axis=1).astype(bool)
    any_stay = stays.any(axis=1)
    first = np.argmax(stays, axis=1).astype(np.int64)
    return np.where(any_stay, first, -1)


def gate_convergence(traj: Trajectories, spec: ProblemSpec) -> GateResult:
    """Per episode: every state dim inside its band from an update ``≤ converge_within`` on."""
    assert spec.tolerance is not None
    tol = np.asarray(spec.tolerance, dtype=np.float64)
    deadline = spec.converge_within
    first = convergence_updates(traj.state, tol)
    viol: list[Violation] = []
    for e in range(traj.n_episodes):
        if 0 <= first[e] <= deadline:
            continue
        # name the dimensions responsible: outside the band at some update after the deadline
        start = min(deadline, traj.n_updates)
        after = traj.state[e, start:, :]
        bad = np.flatnonzero(~np.all(np.abs(after) <= tol, axis=0))
        for j in bad:
            worst = int(np.nanargmax(np.abs(after[:, j]))) if np.isfinite(after[:, j]).any() else 0
            k_abs = worst + start
            v = float(after[worst, j])
            d = spec.state[j]
            when = (
                f"entered the band only at update {first[e]}"
                if first[e] > 0
                else "never settled inside the band"
            )
            band = _band(d, float(tol[j]))
            viol.append(
                Violation(
                    "convergence",
                    e,
                    k_abs,
                    d.name,
                    v,
                    float(tol[j]),
                    f"episode {e}: {d.name} {_fixed(d, v, '+.2f')} at update {k_abs} outside "
                    f"{band} ({when}; required by update {deadline} and kept to update "
                    f"{traj.n_updates})",
                )
            )
    final = traj.state[:, -1, :]
    final_max = {
        d.name: (
            float(np.nanmax(np.abs(final[:, j]))) * d.display_scale
            if np.isfinite(final[:, j]).any()
            else None
        )
        for j, d in enumerate(spec.state)
    }
    tol_text = ", ".join(
        dict.fromkeys(
            f"{d.base} ±{_band(d, float(t))[1:]}" for d, t in zip(spec.state, tol, strict=True)
        )
    )
    return GateResult(
        name="convergence",
        passed=not viol,
        description=(
            f"every state within its band ({tol_text}) by update {deadline} and staying there "
            f"to update {traj.n_updates}"
        ),
        violations=viol,
        metrics={
            "updates_to_converge": [int(v) if v >= 0 else None for v in first],
            "episodes_converged": int(np.sum((first >= 0) & (first <= deadline))),
            "episodes": traj.n_episodes,
            "final_max_abs": final_max,
            "final_max_abs_units": {d.name: d.shown_unit for d in spec.state},
        },
    )


def _band(d: Dim, tol: float) -> str:
    unit = d.shown_unit
    sep = "" if unit == "°" else " "
    suffix = "" if unit == "1" else sep + unit
    return f"±{round(tol * d.display_scale, 6):g}{suffix}"


def gate_names(spec: ProblemSpec, sim_gates: Sequence[Gate] = ()) -> list[str]:
    """The gates that run for ``spec`` (and a simulator's own), in report order."""
    names = []
    if spec.action_bounds is not None:
        names.append("action_bounds")
    if spec.rate_limits() is not None:
        names.append("rate_limit")
    if spec.safe_range is not None:
        names.append("safe_range")
    names += [r.gate for r in spec.signal_ranges]
    names += [g.name for g in sim_gates]
    names.append("finite")
    if spec.tolerance is not None:
        names.append("convergence")
    return names


def evaluate_gates(
    traj: Trajectories, spec: ProblemSpec, sim_gates: Sequence[Gate] = ()
) -> list[GateResult]:
    """Every gate of :func:`gate_names` on ``traj``; one :class:`GateResult` each, in order."""
    traj.check_spec(spec)
    runs: list[Callable[[], GateResult]] = []
    if spec.action_bounds is not None:
        runs.append(lambda: gate_action_bounds(traj, spec))
    if spec.rate_limits() is not None:
        runs.append(lambda: gate_rate_limit(traj, spec))
    if spec.safe_range is not None:
        runs.append(lambda: gate_safe_range(traj, spec))
    for rng in spec.signal_ranges:
        runs.append(lambda rng=rng: gate_signal_range(traj, rng))  # type: ignore[misc]
    for g in sim_gates:
        runs.append(lambda g=g: g(traj, spec))  # type: ignore[misc]
    runs.append(lambda: gate_finite(traj, spec))
    if spec.tolerance is not None:
        runs.append(lambda: gate_convergence(traj, spec))
    with np.errstate(invalid="ignore"):
        return [run() for run in runs]


def verdict_lines(headline: str, gates: list[GateResult]) -> list[str]:
    """``headline -> PASSED`` (or ``FAILED: names``) and one status line per gate, for summaries."""
    failed = [g.name for g in gates if not g.passed]
    lines = [f"{headline} -> " + ("FAILED: " + ", ".join(failed) if failed else "PASSED")]
    for g in gates:
        lines.append(
            f"  {'ok  ' if g.passed else 'FAIL'} {g.name:<22} "
            f"{len(g.violations):>5} violations  {g.description}"
        )
    return lines
