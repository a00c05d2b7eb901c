"""Safety gates: checks a policy's closed-loop trajectories must pass before it goes onto a device.

Every gate is a pure function of a :class:`Trajectories` record (what a closed-loop run
produced) and a :class:`GateConfig`; it returns a :class:`GateResult` with *every* violation found
(episode, update, parameter, value, limit, message) and summary
metrics. :func:`evaluate_gates` runs all of them.

Update indexing (the same in every array): update 0 is the initial impedance, observed before the
policy acts; after observing update ``k - 1`` the policy's increment ``actions[:, k - 1]`` is
applied, giving ``impedance[:, k]``, which is held for ``cycles_per_update`` gait cycles
(update ``k``).

The gates (names as they appear in reports):

- ``action_bounds``: every increment inside the per-update box (Table I of
  papers/offline-policy-iteration-knee-prosthesis.txt by default), per parameter, SI units;
- ``rate_limit``: every applied impedance change per update ``|I(k) − I(k−1)|`` at most the
  configured slew limit per parameter (default: the Table I magnitude; a device team sets its
  firmware slew limit here — the gate is on the *applied* trajectory, so it also catches an
  impedance set that jumps for any other reason);
- ``safe_range``: every impedance in force inside the simulator's safe range ``SAFE_RANGE`` (12, 2);
- ``knee_range_of_motion``: every simulated cycle's knee angle inside ``knee_rom_deg`` (−5°…80°);
- ``torque_limit``: every cycle's peak knee torque (before the device clips it) at most the limit;
- ``finite``: no NaN/inf in the policy's actions, the impedances, the errors or the simulation;
- ``convergence``: per episode, every phase's update-mean errors inside the tolerance band (peak
  ±2°, duration ±2 % of the cycle by default; the paper's success band, Sec. IV) from some update
  ``k ≤ converge_within`` (10 by default, the paper's result) through the last update of the run.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from gaitdata.knee import ACTION_NAMES, PHASES, STATE_NAMES, all_action_bounds

__all__ = [
    "GATE_NAMES",
    "GateConfig",
    "GateResult",
    "Trajectories",
    "Violation",
    "evaluate_gates",
    "gate_action_bounds",
    "gate_convergence",
    "gate_finite",
    "gate_knee_rom",
    "gate_rate_limit",
    "gate_safe_range",
    "gate_torque_limit",
    "table_i_box",
    "verdict_lines",
]

GATE_NAMES: tuple[str, ...] = (
    "action_bounds",
    "rate_limit",
    "safe_range",
    "knee_range_of_motion",
    "torque_limit",
    "finite",
    "convergence",
)
"""Every gate, in the order reports list them."""

ERROR_NAMES: tuple[str, ...] = tuple(f"{p}.{s}" for p in PHASES for s in STATE_NAMES)
"""Names of the 8 per-phase error columns (phase-major), e.g. ``SWF.peak_error_rad``."""

# Relative slack for float comparisons against a limit: an action exactly at a Table I bound that
# went through a normalise/denormalise round trip must not count as a violation.
_REL_TOL = 1e-9


def table_i_box() -> NDArray[np.float64]:
    """Table I per-update action bounds of the 12 parameters, shape (12, 2) (low, high), SI."""
    return all_action_bounds()


@dataclass(frozen=True)
class Violation:
    """One breach of one gate.

    ``episode``/``update`` index the run (``update`` is ``None`` for whole-episode findings such as
    non-convergence); ``what`` names the parameter, error or signal; ``value`` and ``limit`` are in
    SI units (``limit`` is the bound that was crossed); ``message`` is one human line.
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


@dataclass(frozen=True)
class GateConfig:
    """Limits of the safety gates. User-facing tolerances in degrees and percent, the rest SI.

    ``tolerance_peak_deg`` / ``tolerance_duration_pct``: the success band (paper: ±2°, ±2 %).
    ``converge_within``: the band must be entered at an update ``≤`` this and kept to the end
    (paper: 10 updates). ``hold_updates``: how many updates the closed-loop run continues after
    ``converge_within`` to check the errors *stay* in the band (total run = the two added).
    ``knee_rom_deg``: allowed knee angle (min, max) in every simulated cycle, degrees.
    ``torque_limit_nm``: peak-torque limit; ``None`` takes the simulator's device limit.
    ``action_bounds``: (12, 2) per-update increment box, SI; ``None`` = Table I.
    ``rate_limit``: (12,) largest applied change per update, SI; ``None`` = Table I magnitude.
    ``safe_range``: (12, 2) impedance box, SI; ``None`` takes the simulator's ``SAFE_RANGE``.
    """

    tolerance_peak_deg: float = 2.0
    tolerance_duration_pct: float = 2.0
    converge_within: int = 10
    hold_updates: int = 10
    knee_rom_deg: tuple[float, float] = (-5.0, 80.0)
    torque_limit_nm: float | None = None
    action_bounds: tuple[tuple[float, float], ...] | None = None
    rate_limit: tuple[float, ...] | None = None
    safe_range: tuple[tuple[float, float], ...] | None = None

    def __post_init__(self) -> None:
        problems: list[str] = []
        for name in ("tolerance_peak_deg", "tolerance_duration_pct"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                problems.append(f"GateConfig: {name} must be a positive number, got {v!r}")
        for name, lo in (("converge_within", 1), ("hold_updates", 0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < lo:
                problems.append(f"GateConfig: {name} must be an integer >= {lo}, got {v!r}")
        rom = self.knee_rom_deg
        if len(rom) != 2 or not all(math.isfinite(float(r)) for r in rom) or rom[0] >= rom[1]:
            problems.append(
                f"GateConfig: knee_rom_deg must be (min, max) with min < max, got {rom!r}"
            )
        t = self.torque_limit_nm
        if t is not None and not (math.isfinite(t) and t > 0):
            problems.append(f"GateConfig: torque_limit_nm must be positive or None, got {t!r}")
        for name, shape in (
            ("action_bounds", (12, 2)),
            ("rate_limit", (12,)),
            ("safe_range", (12, 2)),
        ):
            v = getattr(self, name)
            if v is None:
                continue
            arr = np.asarray(v, dtype=np.float64)
            if arr.shape != shape or not np.all(np.isfinite(arr)):
                problems.append(
                    f"GateConfig: {name} must be finite with shape {shape} in "
                    f"gaitdata.knee.ACTION_NAMES order, got shape {arr.shape}"
                )
            elif len(shape) == 2 and np.any(arr[:, 0] > arr[:, 1]):
                problems.append(f"GateConfig: {name} has a low above its high")
            elif len(shape) == 1 and np.any(arr < 0):
                problems.append(f"GateConfig: {name} must be non-negative")
        if problems:
            raise ConfigError(problems)

    @property
    def total_updates(self) -> int:
        """Updates in a closed-loop run: ``converge_within + hold_updates``."""
        return self.converge_within + self.hold_updates

    @property
    def tolerance(self) -> NDArray[np.float64]:
        """Band half-widths (8,), SI: peak in rad, duration as a fraction of the cycle."""
        return np.tile(
            [math.radians(self.tolerance_peak_deg), self.tolerance_duration_pct / 100.0], 4
        )

    def action_box(self) -> NDArray[np.float64]:
        return (
            table_i_box() if self.action_bounds is None else np.asarray(self.action_bounds, float)
        )

    def rate_limits(self) -> NDArray[np.float64]:
        if self.rate_limit is not None:
            return np.asarray(self.rate_limit, dtype=np.float64)
        out: NDArray[np.float64] = np.abs(table_i_box()).max(axis=1)
        return out

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["total_updates"] = self.total_updates
        return d


@dataclass
class Trajectories:
    """What a closed-loop run produced, for E episodes, U updates, C cycles per update.

    ``errors`` (E, U+1, 8): update-mean per-phase [peak_error_rad, duration_error], phase-major.
    ``impedance`` (E, U+1, 12): impedance in force during each update, SI, ACTION_NAMES order.
    ``actions`` (E, U, 12): the policy's increments; ``actions[:, k-1]`` led to ``impedance[:, k]``.
    ``knee_min_rad``/``knee_max_rad``/``peak_torque_nm`` (E, U+1, C) per cycle; ``finite`` and
    ``clipped`` (E, U+1, C) bool per cycle. ``safe_range`` (12, 2) and ``torque_limit_nm``: the
    simulator's limits, used when the :class:`GateConfig` leaves them ``None``.
    """

    errors: NDArray[np.float64]
    impedance: NDArray[np.float64]
    actions: NDArray[np.float64]
    knee_min_rad: NDArray[np.float64]
    knee_max_rad: NDArray[np.float64]
    peak_torque_nm: NDArray[np.float64]
    finite: NDArray[np.bool_]
    clipped: NDArray[np.bool_]
    safe_range: NDArray[np.float64]
    torque_limit_nm: float

    def __post_init__(self) -> None:
        e, u1 = self.errors.shape[:2]
        problems = []
        if self.errors.shape != (e, u1, 8):
            problems.append(f"errors shape {self.errors.shape}, expected (E, U+1, 8)")
        if self.impedance.shape != (e, u1, 12):
            problems.append(f"impedance shape {self.impedance.shape}, expected {(e, u1, 12)}")
        if self.actions.shape != (e, u1 - 1, 12):
            problems.append(f"actions shape {self.actions.shape}, expected {(e, u1 - 1, 12)}")
        for name in ("knee_min_rad", "knee_max_rad", "peak_torque_nm", "finite", "clipped"):
            arr = getattr(self, name)
            if arr.ndim != 3 or arr.shape[:2] != (e, u1):
                problems.append(f"{name} shape {arr.shape}, expected (E, U+1, C) = ({e}, {u1}, C)")
        if self.safe_range.shape != (12, 2):
            problems.append(f"safe_range shape {self.safe_range.shape}, expected (12, 2)")
        if problems:
            raise ConfigError([f"Trajectories: {p}" for p in problems])

    @property
    def n_episodes(self) -> int:
        return int(self.errors.shape[0])

    @property
    def n_updates(self) -> int:
        return int(self.errors.shape[1] - 1)


# ------------------------------------------------------------------------------------- helpers


def _slack(limit: NDArray[np.float64]) -> NDArray[np.float64]:
    return _REL_TOL * np.maximum(np.abs(limit), 1e-12)


_DISPLAY = (
    ("N·m/rad", "N·m/°", math.pi / 180),
    ("N·m·s/rad", "N·m·s/°", math.pi / 180),
    ("rad", "°", 180 / math.pi),
)


def show_parameter(j: int, value: float) -> str:
    """Impedance parameter j (ACTION_NAMES order) in SI and in the paper's per-degree units."""
    si, disp, factor = _DISPLAY[j % 3]
    sep = "" if disp == "°" else " "
    return f"{value:.6g} {si} ({value * factor:.4g}{sep}{disp})"


def _box_violations(
    gate: str,
    values: NDArray[np.float64],
    box: NDArray[np.float64],
    update_offset: int,
    what: str,
) -> list[Violation]:
    """Violations of ``box`` (12, 2) by ``values`` (E, n, 12); NaN is left to the finite gate."""
    lo, hi = box[:, 0], box[:, 1]
    below = values < lo - _slack(lo)
    above = values > hi + _slack(hi)
    out: list[Violation] = []
    for e, k, j in np.argwhere(below | above):
        v = float(values[e, k, j])
        is_low = bool(below[e, k, j])
        lim = float(lo[j] if is_low else hi[j])
        name = ACTION_NAMES[j]
        out.append(
            Violation(
                gate=gate,
                episode=int(e),
                update=int(k) + update_offset,
                what=name,
                value=v,
                limit=lim,
                message=(
                    f"episode {e}, update {int(k) + update_offset}: {what} {name} = "
                    f"{show_parameter(j, v)} {'below' if is_low else 'above'} the "
                    f"{'low' if is_low else 'high'} limit {show_parameter(j, lim)}"
                ),
            )
        )
    return out


# ------------------------------------------------------------------------------------- gates


def gate_action_bounds(traj: Trajectories, cfg: GateConfig) -> GateResult:
    """Every increment ``actions[e, k]`` inside the per-update box (Table I by default)."""
    box = cfg.action_box()
    viol = _box_violations("action_bounds", traj.actions, box, 1, "increment")
    finite = np.isfinite(traj.actions)
    width = np.maximum(np.abs(box).max(axis=1), 1e-12)
    frac = np.where(finite, np.abs(traj.actions) / width, 0.0)
    return GateResult(
        name="action_bounds",
        passed=not viol,
        description="each update's impedance increment inside the per-update bounds (Table I)",
        violations=viol,
        metrics={
            "max_fraction_of_bound": float(frac.max()) if frac.size else 0.0,
            "fraction_of_updates_at_bound": float((frac >= 1.0 - 1e-6).any(axis=2).mean())
            if frac.size
            else 0.0,
        },
    )


def gate_rate_limit(traj: Trajectories, cfg: GateConfig) -> GateResult:
    """Every applied change ``|impedance[k] − impedance[k−1]|`` at most the slew limit."""
    lim = cfg.rate_limits()
    step = np.abs(np.diff(traj.impedance, axis=1))  # (E, U, 12)
    over = step > lim + _slack(lim)
    viol = []
    for e, k, j in np.argwhere(over):
        v = float(step[e, k, j])
        viol.append(
            Violation(
                gate="rate_limit",
                episode=int(e),
                update=int(k) + 1,
                what=ACTION_NAMES[j],
                value=v,
                limit=float(lim[j]),
                message=(
                    f"episode {e}, update {int(k) + 1}: {ACTION_NAMES[j]} changed by "
                    f"{show_parameter(int(j), v)} in one update, above the rate limit "
                    f"{show_parameter(int(j), float(lim[j]))}"
                ),
            )
        )
    fin = np.where(np.isfinite(step), step, 0.0)
    ratio = fin / np.maximum(lim, 1e-12)
    return GateResult(
        name="rate_limit",
        passed=not viol,
        description="applied impedance change per update within the slew limit",
        violations=viol,
        metrics={"max_fraction_of_limit": float(ratio.max()) if ratio.size else 0.0},
    )


def gate_safe_range(traj: Trajectories, cfg: GateConfig) -> GateResult:
    """Every impedance in force inside the safe range (simulator ``SAFE_RANGE`` by default)."""
    box = traj.safe_range if cfg.safe_range is None else np.asarray(cfg.safe_range, float)
    viol = _box_violations("safe_range", traj.impedance, box, 0, "impedance")
    span = np.maximum(box[:, 1] - box[:, 0], 1e-12)
    imp = np.where(np.isfinite(traj.impedance), traj.impedance, np.nan)
    rel = (imp - box[:, 0]) / span
    margin = np.nanmin(np.minimum(rel, 1.0 - rel)) if np.isfinite(rel).any() else float("nan")
    return GateResult(
        name="safe_range",
        passed=not viol,
        description="every impedance in force inside the safe range",
        violations=viol,
        metrics={"min_margin_fraction_of_range": float(margin)},
    )


def gate_knee_rom(traj: Trajectories, cfg: GateConfig) -> GateResult:
    """Every cycle's knee angle inside ``knee_rom_deg``."""
    lo, hi = (math.radians(float(v)) for v in cfg.knee_rom_deg)
    viol = []
    for e, k, c in np.argwhere(traj.knee_min_rad < lo):
        v = float(traj.knee_min_rad[e, k, c])
        viol.append(
            Violation(
                "knee_range_of_motion",
                int(e),
                int(k),
                "knee_min_rad",
                v,
                lo,
                f"episode {e}, update {k}, cycle {c}: knee reached {math.degrees(v):.1f}° "
                f"(extension), beyond the limit {cfg.knee_rom_deg[0]:g}°",
            )
        )
    for e, k, c in np.argwhere(traj.knee_max_rad > hi):
        v = float(traj.knee_max_rad[e, k, c])
        viol.append(
            Violation(
                "knee_range_of_motion",
                int(e),
                int(k),
                "knee_max_rad",
                v,
                hi,
                f"episode {e}, update {k}, cycle {c}: knee reached {math.degrees(v):.1f}° "
                f"(flexion), beyond the limit {cfg.knee_rom_deg[1]:g}°",
            )
        )
    kmin = traj.knee_min_rad[np.isfinite(traj.knee_min_rad)]
    kmax = traj.knee_max_rad[np.isfinite(traj.knee_max_rad)]
    return GateResult(
        name="knee_range_of_motion",
        passed=not viol,
        description=(
            f"knee angle within {cfg.knee_rom_deg[0]:g}°…{cfg.knee_rom_deg[1]:g}° in every cycle"
        ),
        violations=viol,
        metrics={
            "knee_min_deg": math.degrees(float(kmin.min())) if kmin.size else None,
            "knee_max_deg": math.degrees(float(kmax.max())) if kmax.size else None,
        },
    )


def gate_torque_limit(traj: Trajectories, cfg: GateConfig) -> GateResult:
    """Every cycle's peak torque (before clipping) at most the limit; clipping is a breach."""
    lim = traj.torque_limit_nm if cfg.torque_limit_nm is None else float(cfg.torque_limit_nm)
    over = (traj.peak_torque_nm > lim * (1 + _REL_TOL)) | traj.clipped
    viol = []
    for e, k, c in np.argwhere(over):
        v = float(traj.peak_torque_nm[e, k, c])
        viol.append(
            Violation(
                "torque_limit",
                int(e),
                int(k),
                "peak_torque_nm",
                v,
                lim,
                f"episode {e}, update {k}, cycle {c}: peak knee torque {v:.1f} N·m "
                f"above the limit {lim:g} N·m",
            )
        )
    pt = traj.peak_torque_nm[np.isfinite(traj.peak_torque_nm)]
    return GateResult(
        name="torque_limit",
        passed=not viol,
        description=f"peak knee torque at most {lim:g} N·m in every cycle",
        violations=viol,
        metrics={
            "peak_torque_nm": float(pt.max()) if pt.size else None,
            "limit_nm": lim,
            "clipped_cycles": int(traj.clipped.sum()),
        },
    )


def gate_finite(traj: Trajectories, cfg: GateConfig) -> GateResult:
    """No NaN/inf anywhere: actions, impedances, errors, simulated cycles."""
    del cfg
    viol: list[Violation] = []
    for e, k, j in np.argwhere(~np.isfinite(traj.actions)):
        viol.append(
            Violation(
                "finite",
                int(e),
                int(k) + 1,
                f"action {ACTION_NAMES[j]}",
                float(traj.actions[e, k, j]),
                0.0,
                f"episode {e}, update {int(k) + 1}: the policy returned "
                f"{traj.actions[e, k, j]} for {ACTION_NAMES[j]}",
            )
        )
    for e, k in np.argwhere(~np.isfinite(traj.impedance).all(axis=2)):
        viol.append(
            Violation(
                "finite",
                int(e),
                int(k),
                "impedance",
                float("nan"),
                0.0,
                f"episode {e}, update {k}: non-finite impedance",
            )
        )
    for e, k in np.argwhere(~np.isfinite(traj.errors).all(axis=2)):
        viol.append(
            Violation(
                "finite",
                int(e),
                int(k),
                "errors",
                float("nan"),
                0.0,
                f"episode {e}, update {k}: non-finite per-phase errors",
            )
        )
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
        description="no NaN/inf in actions, impedances, errors or the simulation",
        violations=viol,
        metrics={"non_finite_cycles": int((~traj.finite).sum())},
    )


def convergence_updates(
    errors: NDArray[np.float64], tolerance: NDArray[np.float64]
) -> NDArray[np.int64]:
    """First update from which every error stays inside the band to the end, per episode (E,).

    ``errors`` (E, U+1, 8), ``tolerance`` (8,). ``-1`` when the last update is itself outside.
    """
    inside = np.all(np.abs(errors) <= tolerance, axis=2)  # (E, U+1); NaN counts as outside
    # suffix "all inside": reversed cumulative product
    stays = np.flip(np.cumprod(np.flip(inside, axis=1), axis=1), axis=1).astype(bool)
    any_stay = stays.any(axis=1)
    first = np.argmax(stays, axis=1).astype(np.int64)
    return np.where(any_stay, first, -1)


def gate_convergence(traj: Trajectories, cfg: GateConfig) -> GateResult:
    """Per episode: all 8 errors inside the band from an update ``≤ converge_within`` to the end."""
    tol = cfg.tolerance
    first = convergence_updates(traj.errors, tol)
    viol: list[Violation] = []
    final = traj.errors[:, -1, :]
    for e in range(traj.n_episodes):
        if 0 <= first[e] <= cfg.converge_within:
            continue
        # name the error dimensions responsible: outside the band at some update after the deadline
        after = traj.errors[e, min(cfg.converge_within, traj.n_updates) :, :]
        bad = np.flatnonzero(~np.all(np.abs(after) <= tol, axis=0))
        for j in bad:
            worst_k = (
                int(np.nanargmax(np.abs(after[:, j]))) if np.isfinite(after[:, j]).any() else 0
            )
            k_abs = worst_k + min(cfg.converge_within, traj.n_updates)
            v = float(after[worst_k, j])
            shown, unit, lim_shown = _error_in_report_units(int(j), v, float(tol[j]))
            when = (
                f"entered the band only at update {first[e]}"
                if first[e] > 0
                else "never settled inside the band"
            )
            viol.append(
                Violation(
                    "convergence",
                    e,
                    k_abs,
                    ERROR_NAMES[j],
                    v,
                    float(tol[j]),
                    f"episode {e}: {ERROR_NAMES[j].split('.')[0]} "
                    f"{'peak' if j % 2 == 0 else 'duration'} error {shown:+.2f}{unit} "
                    f"at update {k_abs} outside ±{lim_shown:g}{unit} ({when}; required by "
                    f"update {cfg.converge_within} "
                    f"and kept to update {traj.n_updates})",
                )
            )
        if not bad.size:  # converged late but inside at/after the deadline cannot happen; be safe
            viol.append(
                Violation(
                    "convergence",
                    e,
                    None,
                    "errors",
                    float(first[e]),
                    float(cfg.converge_within),
                    f"episode {e}: entered the band at update {first[e]}, after "
                    f"{cfg.converge_within}",
                )
            )
    per_phase_final = (
        {
            p: {
                "peak_error_deg_max_abs": float(np.degrees(np.nanmax(np.abs(final[:, 2 * i])))),
                "duration_error_pct_max_abs": float(100 * np.nanmax(np.abs(final[:, 2 * i + 1]))),
            }
            for i, p in enumerate(PHASES)
        }
        if np.isfinite(final).any()
        else {}
    )
    return GateResult(
        name="convergence",
        passed=not viol,
        description=(
            f"all per-phase errors within ±{cfg.tolerance_peak_deg:g}° peak and "
            f"±{cfg.tolerance_duration_pct:g} % duration by update {cfg.converge_within} and "
            f"staying there to update {traj.n_updates}"
        ),
        violations=viol,
        metrics={
            "updates_to_converge": [int(v) if v >= 0 else None for v in first],
            "episodes_converged": int(np.sum((first >= 0) & (first <= cfg.converge_within))),
            "episodes": traj.n_episodes,
            "final_errors": per_phase_final,
        },
    )


def _error_in_report_units(j: int, value: float, tol: float) -> tuple[float, str, float]:
    """An error value and its band in degrees (peak) or percent (duration) for messages."""
    if j % 2 == 0:
        return math.degrees(value), "°", round(math.degrees(tol), 6)
    return 100.0 * value, " %", round(100.0 * tol, 6)


_GATES = {
    "action_bounds": gate_action_bounds,
    "rate_limit": gate_rate_limit,
    "safe_range": gate_safe_range,
    "knee_range_of_motion": gate_knee_rom,
    "torque_limit": gate_torque_limit,
    "finite": gate_finite,
    "convergence": gate_convergence,
}


def evaluate_gates(traj: Trajectories, cfg: GateConfig | None = None) -> list[GateResult]:
    """Run every gate of :data:`GATE_NAMES` on ``traj``; one :class:`GateResult` each, in order."""
    cfg = cfg or GateConfig()
    with np.errstate(invalid="ignore"):
        return [_GATES[name](traj, cfg) for name in GATE_NAMES]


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
