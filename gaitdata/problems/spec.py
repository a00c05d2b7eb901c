"""A declarative, typed description of one tuning problem: what a policy sees, what it may do, and
what must hold while it does it.

Everything above the data layer that depends on a system's sizes — the safety gates, the closed-loop
validation, the report's tables and plots — reads it from a :class:`ProblemSpec` instead of
hard-coding it. All numbers are SI; each :class:`Dim` carries the display unit (and the factor from
SI) that reports and user-facing tolerances use.

Vocabulary (one update = one step of the tuning loop: an impedance update held for a few gait
cycles, one trial, one stride)::

    state     x (n_state,)     what the policy observes after an update (e.g. per-phase errors)
    action    u (n_action,)    what the policy returns
    settings  s (n_settings,)  the parameters in force on the device during an update
              action_mode "increment": s(k) = s(k−1) + u(k)   (n_settings == n_action)
                          "absolute":  s(k) = u(k)
    signals                    per-cycle measurements of a simulator (knee angle extremes, torque)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError

__all__ = ["Dim", "ProblemSpec", "SignalRange", "dims"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Dim:
    """One named dimension: ``name`` (with its SI unit in the name where it has one), ``unit`` (SI,
    ``"1"`` for dimensionless), and how reports show it: ``display_unit`` and ``display_scale``
    (display value = SI value × scale; e.g. rad → ° is 180/π, a fraction → % is 100)."""

    name: str
    unit: str = "1"
    display_unit: str | None = None
    display_scale: float = 1.0
    label: str | None = None
    """A short human name for plots and tables ("stiffness K"); default: from the base name."""

    @property
    def title(self) -> str:
        """``label``, else the base name without its unit suffix, with spaces."""
        if self.label:
            return self.label
        base = self.base
        for suffix in ("_nms_per_rad", "_nm_per_rad", "_rad", "_nm", "_deg", "_m", "_s", "_n"):
            if base.endswith(suffix):
                base = base[: -len(suffix)]
                break
        return base.replace("_", " ")

    @property
    def shown_unit(self) -> str:
        """The unit reports use (the display unit, else the SI unit)."""
        return self.display_unit if self.display_unit is not None else self.unit

    @property
    def phase(self) -> str | None:
        """The phase prefix of a per-phase name (``"SWF.peak_error_rad"`` -> ``"SWF"``)."""
        return self.name.split(".", 1)[0] if "." in self.name else None

    @property
    def base(self) -> str:
        """The name without its phase prefix (``"SWF.peak_error_rad"`` -> ``"peak_error_rad"``)."""
        return self.name.split(".", 1)[1] if "." in self.name else self.name

    def show(self, value_si: float, digits: int = 4) -> str:
        """``value`` in display units with the unit, e.g. ``"2.31°"`` or ``"0.57 N·m/°"``."""
        v = float(value_si) * self.display_scale
        unit = self.shown_unit
        sep = "" if unit == "°" else " "
        return f"{v:.{digits}g}{sep}{unit}" if unit != "1" else f"{v:.{digits}g}"

    def to_display(self, value_si: Any) -> Any:
        """SI value(s) -> display units (arrays broadcast)."""
        return np.asarray(value_si, dtype=np.float64) * self.display_scale

    def from_display(self, value: float) -> float:
        """A display-unit value -> SI."""
        return float(value) / self.display_scale

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "unit": self.unit,
            "display_unit": self.shown_unit,
            "display_scale": self.display_scale,
            "label": self.title,
        }


@dataclass(frozen=True)
class SignalRange:
    """A range a simulated signal must stay inside in every cycle: one gate named ``gate``.

    ``low`` / ``high`` SI (``None``: unbounded on that side) apply to the per-cycle signal
    ``low_signal`` (its minimum over the cycle) and ``high_signal`` (its maximum); both default to
    ``signal``. ``what`` is the human name used in messages ("knee angle").
    """

    gate: str
    what: str
    signal: str
    unit: str = "1"
    low: float | None = None
    high: float | None = None
    low_signal: str | None = None
    high_signal: str | None = None
    display_unit: str | None = None
    display_scale: float = 1.0

    def __post_init__(self) -> None:
        if self.low is None and self.high is None:
            raise ConfigError(f"SignalRange {self.gate!r}: give low, high or both")
        if self.low is not None and self.high is not None and not self.low < self.high:
            raise ConfigError(
                f"SignalRange {self.gate!r}: low {self.low} must be below high {self.high}"
            )

    @property
    def dim(self) -> Dim:
        return Dim(self.signal, self.unit, self.display_unit, self.display_scale)

    @property
    def signals(self) -> tuple[str | None, str | None]:
        """The signal names checked against (low, high); ``None`` where that side is unbounded."""
        lo = (self.low_signal or self.signal) if self.low is not None else None
        hi = (self.high_signal or self.signal) if self.high is not None else None
        return lo, hi

    def describe(self) -> str:
        d = self.dim
        if self.low is not None and self.high is not None:
            return f"{self.what} within {d.show(self.low)}…{d.show(self.high)} in every cycle"
        if self.low is not None:
            return f"{self.what} at least {d.show(self.low)} in every cycle"
        assert self.high is not None
        return f"{self.what} at most {d.show(self.high)} in every cycle"

    def with_limits(self, low: float | None, high: float | None) -> SignalRange:
        """The same range with other limits (SI)."""
        from dataclasses import replace

        return replace(self, low=low, high=high)

    def to_dict(self) -> dict[str, Any]:
        return {
            "gate": self.gate,
            "what": self.what,
            "signal": self.signal,
            "unit": self.unit,
            "low": self.low,
            "high": self.high,
            "low_signal": self.signals[0],
            "high_signal": self.signals[1],
            "display_unit": self.dim.shown_unit,
            "display_scale": self.display_scale,
        }


def _array(v: Any, shape: tuple[int, ...], name: str, problems: list[str]) -> Array | None:
    if v is None:
        return None
    arr = np.array(v, dtype=np.float64)
    if arr.shape != shape or not np.all(np.isfinite(arr)):
        problems.append(f"{name} must be finite with shape {shape}, got shape {arr.shape}")
        return None
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class ProblemSpec:
    """One tuning problem (see the module docstring for state / action / settings).

    ``phases``: the controller's phases in order (``()`` for none); per-phase dims are named
    ``"PHASE.name"``. ``action_bounds`` (n_action, 2): the per-update box of the policy's output.
    ``rate_limit`` (n_settings,): the largest applied change of the settings per update (default:
    the largest magnitude of ``action_bounds`` for increments, none for absolute actions).
    ``safe_range`` (n_settings, 2) and ``nominal`` (n_settings,): the settings' safe box and a
    nominal point (validation draws initial settings around it). ``tolerance`` (n_state,): the
    success band half-widths; with it the convergence gate requires every state dimension inside the
    band by update ``converge_within`` and kept through ``hold_updates`` more. ``signal_ranges``:
    ranges simulated signals must stay in. ``paper``: the file in ``papers/`` the problem is from.
    """

    name: str
    description: str
    state: tuple[Dim, ...]
    action: tuple[Dim, ...]
    paper: str | None = None
    phases: tuple[str, ...] = ()
    settings: tuple[Dim, ...] | None = None
    action_mode: Literal["increment", "absolute"] = "absolute"
    action_bounds: Array | None = None
    rate_limit: Array | None = None
    safe_range: Array | None = None
    nominal: Array | None = None
    tolerance: Array | None = None
    converge_within: int = 10
    hold_updates: int = 10
    signal_ranges: tuple[SignalRange, ...] = field(default_factory=tuple)
    phase_titles: dict[str, str] = field(default_factory=dict)
    """Optional long names of the phases for plots ("swing flexion (SWF)")."""

    def __post_init__(self) -> None:
        problems: list[str] = []
        if not self.state or not self.action:
            problems.append("state and action need at least one Dim each")
        if self.action_mode not in ("increment", "absolute"):
            problems.append(
                f"action_mode must be 'increment' or 'absolute', got {self.action_mode!r}"
            )
        setting_dims = self.settings if self.settings is not None else self.action
        object.__setattr__(self, "settings", tuple(setting_dims))
        if self.action_mode == "increment" and len(setting_dims) != len(self.action):
            problems.append("with action_mode 'increment' settings and action need the same size")
        na, ns, nx = len(self.action), len(setting_dims), len(self.state)
        for attr, shape in (
            ("action_bounds", (na, 2)),
            ("rate_limit", (ns,)),
            ("safe_range", (ns, 2)),
            ("nominal", (ns,)),
            ("tolerance", (nx,)),
        ):
            object.__setattr__(self, attr, _array(getattr(self, attr), shape, attr, problems))
        for attr in ("action_bounds", "safe_range"):
            box = getattr(self, attr)
            if box is not None and np.any(box[:, 0] > box[:, 1]):
                problems.append(f"{attr} has a low above its high")
        if self.tolerance is not None and np.any(self.tolerance <= 0):
            problems.append("tolerance must be positive")
        if self.rate_limit is not None and np.any(self.rate_limit < 0):
            problems.append("rate_limit must be non-negative")
        for attr, lo in (("converge_within", 1), ("hold_updates", 0)):
            v = getattr(self, attr)
            if isinstance(v, bool) or not isinstance(v, int) or v < lo:
                problems.append(f"{attr} must be an integer >= {lo}, got {v!r}")
        names = [d.name for d in (*self.state, *self.action, *setting_dims)]
        if any(not n for n in names):
            problems.append("every Dim needs a name")
        gates = [r.gate for r in self.signal_ranges]
        if len(set(gates)) != len(gates):
            problems.append(f"signal range gate names repeat: {gates}")
        object.__setattr__(self, "phases", tuple(self.phases))
        object.__setattr__(self, "signal_ranges", tuple(self.signal_ranges))
        if problems:
            raise ConfigError([f"ProblemSpec {self.name!r}: {p}" for p in problems])

    # ----------------------------------------------------------------------------- names
    @property
    def setting_dims(self) -> tuple[Dim, ...]:
        assert self.settings is not None  # filled in __post_init__
        return self.settings

    @property
    def state_names(self) -> list[str]:
        return [d.name for d in self.state]

    @property
    def action_names(self) -> list[str]:
        return [d.name for d in self.action]

    @property
    def setting_names(self) -> list[str]:
        return [d.name for d in self.setting_dims]

    @property
    def n_state(self) -> int:
        return len(self.state)

    @property
    def n_action(self) -> int:
        return len(self.action)

    @property
    def n_settings(self) -> int:
        return len(self.setting_dims)

    # ----------------------------------------------------------------------------- derived limits
    def rate_limits(self) -> Array | None:
        """Largest applied change of each setting per update (SI), or ``None`` (no rate gate)."""
        if self.rate_limit is not None:
            return np.array(self.rate_limit)
        if self.action_mode == "increment" and self.action_bounds is not None:
            out: Array = np.abs(self.action_bounds).max(axis=1)
            return out
        return None

    def signal_range(self, gate: str) -> SignalRange:
        for r in self.signal_ranges:
            if r.gate == gate:
                return r
        raise KeyError(
            f"{self.name}: no signal range {gate!r}; ranges: "
            f"{', '.join(r.gate for r in self.signal_ranges) or 'none'}"
        )

    def with_tolerance(self, overrides: dict[str, float]) -> ProblemSpec:
        """A copy whose tolerance for the named state dims is replaced (values in display units).

        A key is a state name (``"SWF.peak_error_rad"``) or a base name shared by every phase
        (``"peak_error_rad"``). Unknown keys, or a spec without a tolerance, are a ConfigError.
        """
        from dataclasses import replace

        if not overrides:
            return self
        if self.tolerance is None:
            raise ConfigError(f"{self.name}: the problem has no tolerance band to override")
        tol = np.array(self.tolerance)
        problems = []
        for key, value in overrides.items():
            hit = [j for j, d in enumerate(self.state) if key in (d.name, d.base)]
            if not hit:
                problems.append(
                    f"{self.name}: tolerance for unknown state {key!r}; expected one of "
                    f"{', '.join(dict.fromkeys([d.base for d in self.state] + self.state_names))}"
                )
                continue
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                problems.append(
                    f"{self.name}: tolerance {key} must be a positive number, got {value!r}"
                )
                continue
            for j in hit:
                tol[j] = self.state[j].from_display(float(value))
        if problems:
            raise ConfigError(problems)
        return replace(self, tolerance=tol)

    def with_signal_limits(self, gate: str, low: float | None, high: float | None) -> ProblemSpec:
        """A copy with one signal range's limits replaced (SI)."""
        from dataclasses import replace

        rng = self.signal_range(gate).with_limits(low, high)
        ranges = tuple(rng if r.gate == gate else r for r in self.signal_ranges)
        return replace(self, signal_ranges=ranges)

    def with_deadline(
        self, converge_within: int | None = None, hold_updates: int | None = None
    ) -> ProblemSpec:
        from dataclasses import replace

        return replace(
            self,
            converge_within=self.converge_within if converge_within is None else converge_within,
            hold_updates=self.hold_updates if hold_updates is None else hold_updates,
        )

    # ----------------------------------------------------------------------------- sampling
    def initial_settings(self, n: int, rng: np.random.Generator, spread: float) -> Array:
        """``n`` initial settings (n, n_settings), uniform in ``nominal ± spread·(safe − nominal)``
        per side (``spread`` 1.0 = the whole safe range). Needs ``safe_range``."""
        if self.safe_range is None:
            raise ConfigError(f"{self.name}: no safe range to draw initial settings from")
        nominal = self.nominal if self.nominal is not None else self.safe_range.mean(axis=1)
        lo = nominal + spread * (self.safe_range[:, 0] - nominal)
        hi = nominal + spread * (self.safe_range[:, 1] - nominal)
        out: Array = rng.uniform(lo, hi, size=(n, self.n_settings))
        return out

    # ----------------------------------------------------------------------------- reports
    def phase_title(self, phase: str) -> str:
        return self.phase_titles.get(phase, phase)

    def grid(
        self, dims_: Sequence[Dim]
    ) -> tuple[list[str], list[str | None], dict[tuple[int, int], int]]:
        """Lay ``dims_`` out as rows = distinct base names, columns = phases (one column without).

        Returns ``(row base names, column phases, {(row, col): index into dims_})``.
        """
        rows = list(dict.fromkeys(d.base for d in dims_))
        cols: list[str | None] = list(self.phases) if self.phases else [None]
        cell: dict[tuple[int, int], int] = {}
        for j, d in enumerate(dims_):
            c = cols.index(d.phase) if (self.phases and d.phase in self.phases) else 0
            cell[(rows.index(d.base), c)] = j
        return rows, cols, cell

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (``gait replay --list-sims --json``, report.json)."""

        def arr(a: Array | None) -> Any:
            return None if a is None else a.tolist()

        return {
            "name": self.name,
            "description": self.description,
            "paper": self.paper,
            "phases": list(self.phases),
            "state": [d.to_dict() for d in self.state],
            "action": [d.to_dict() for d in self.action],
            "settings": [d.to_dict() for d in self.setting_dims],
            "action_mode": self.action_mode,
            "action_bounds": arr(self.action_bounds),
            "rate_limit": arr(self.rate_limits()),
            "safe_range": arr(self.safe_range),
            "nominal": arr(self.nominal),
            "tolerance": arr(self.tolerance),
            "converge_within": self.converge_within,
            "hold_updates": self.hold_updates,
            "signal_ranges": [r.to_dict() for r in self.signal_ranges],
        }


def dims(
    names: Sequence[str],
    unit: str = "1",
    display_unit: str | None = None,
    display_scale: float = 1.0,
) -> tuple[Dim, ...]:
    """Several dims sharing one unit."""
    return tuple(Dim(n, unit, display_unit, display_scale) for n in names)
