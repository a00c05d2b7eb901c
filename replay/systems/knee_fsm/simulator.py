"""``knee-fsm``: the knee-prosthesis simulator (:mod:`.physics`) through the contract.

One update = one impedance set held for ``cycles_per_update`` gait cycles (4, as in the paper's
online experiment). State, action and settings are :data:`gaitdata.problems.KNEE_FSM`'s. Signals
per cycle: ``knee_min_rad`` / ``knee_max_rad`` (the spec's ``knee_range_of_motion`` range),
``peak_torque_nm`` and ``clipped`` (this simulator's own ``torque_limit`` gate). Report extras: the
knee angle over the normalised cycle before and after tuning (knee.png, paper Fig. 3).

Options: the fields of :class:`.physics.SimConfig` (``cycles_per_update``,
``torque_limit_nm``, ``noise``, ``subject_spread``, ``population_seed``, …).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from gaitdata.gait.targets import normative_knee_curve
from gaitdata.problems import ProblemSpec
from gaitdata.util import atomic_write
from replay.gates import GateResult, Trajectories, Violation
from replay.simulator import Simulator, UpdateResult
from replay.systems.knee_fsm.physics import KneeFSMBatch, SimConfig
from replay.systems.knee_fsm.problem import KNEE_FSM, PHASES
from replay.systems.knee_fsm.targets import target_points

__all__ = ["KneeFSMSimulator", "TorqueLimitGate"]

Array = NDArray[np.float64]

_OPTIONS: dict[str, Any] = {f.name: f.default for f in fields(SimConfig)}


def sim_config(config: Mapping[str, Any]) -> SimConfig:
    """A :class:`SimConfig` from option values (lists become tuples)."""
    values: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in config.items()}
    try:
        return SimConfig(**values)
    except TypeError as err:
        raise ConfigError(f"simulator knee-fsm: {err}") from err


class _Runner:
    def __init__(self, batch: KneeFSMBatch, cycles: int) -> None:
        self._batch = batch
        self._cycles = cycles

    def run(self, settings: Array) -> UpdateResult:
        res = self._batch.run(settings, self._cycles)
        return UpdateResult(
            state=np.asarray(res.errors, dtype=np.float64),
            signals={
                "knee_min_rad": res.knee_min_rad,
                "knee_max_rad": res.knee_max_rad,
                "peak_torque_nm": res.peak_torque_nm,
                "clipped": res.clipped,
            },
            finite=res.finite,
            extras={"knee_norm_rad": res.knee_norm_rad},
        )


@dataclass(frozen=True)
class TorqueLimitGate:
    """Every cycle's peak knee torque (before the device clips it) at most ``limit_nm``;
    a clipped cycle is a breach too."""

    limit_nm: float
    name: str = "torque_limit"

    def __call__(self, traj: Trajectories, spec: ProblemSpec) -> GateResult:
        lim = float(self.limit_nm)
        peak = np.asarray(traj.signals["peak_torque_nm"], dtype=np.float64)
        clipped = np.asarray(traj.signals["clipped"], dtype=bool)
        over = (peak > lim * (1 + 1e-9)) | clipped
        viol = [
            Violation(
                self.name,
                int(e),
                int(k),
                "peak_torque_nm",
                float(peak[e, k, c]),
                lim,
                f"episode {e}, update {k}, cycle {c}: peak knee torque {peak[e, k, c]:.1f} N·m "
                f"above the limit {lim:g} N·m",
            )
            for e, k, c in np.argwhere(over)
        ]
        pt = peak[np.isfinite(peak)]
        return GateResult(
            name=self.name,
            passed=not viol,
            description=f"peak knee torque at most {lim:g} N·m in every cycle",
            violations=viol,
            metrics={
                "peak_torque_nm": float(pt.max()) if pt.size else None,
                "limit_nm": lim,
                "clipped_cycles": int(clipped.sum()),
            },
        )


class KneeFSMSimulator(Simulator):
    """The knee-prosthesis FSM impedance simulator (see the module docstring)."""

    spec: ClassVar[ProblemSpec] = KNEE_FSM
    description: ClassVar[str] = (
        "powered knee prosthesis, 4-phase FSM impedance control (12 parameters), normative thigh "
        "motion, per-phase peak/duration errors"
    )
    paper: ClassVar[str | None] = "offline-policy-iteration-knee-prosthesis.txt"
    options: ClassVar[dict[str, Any]] = _OPTIONS
    plot_names: ClassVar[dict[str, str]] = {"state": "errors", "settings": "impedance"}
    has_recorder: ClassVar[bool] = True

    def __init__(self, config: Mapping[str, Any] | None = None) -> None:
        super().__init__(config)
        self.sim_config = sim_config(self.config)
        self.cycles_per_update = self.sim_config.cycles_per_update

    def make_env(self) -> Any:
        from replay.systems.knee_fsm.env import KneeFSM

        return KneeFSM(config=self.sim_config)

    def batch(self, n_episodes: int, seed: int, subjects: Sequence[int] | None = None) -> _Runner:
        ids = None if subjects is None else [int(s) for s in subjects]
        sim = KneeFSMBatch(n_subjects=n_episodes, seed=seed, config=self.sim_config, subjects=ids)
        return _Runner(sim, self.sim_config.cycles_per_update)

    def gates(self, params: Mapping[str, Mapping[str, Any]] | None = None) -> list[Any]:
        own = dict((params or {}).get("torque_limit", {}))
        unknown = sorted(set(own) - {"limit_nm"})
        if unknown:
            raise ConfigError(f"gates.torque_limit: unknown key(s) {unknown}; expected limit_nm")
        limit = float(own.get("limit_nm", self.sim_config.torque_limit_nm))
        if not (math.isfinite(limit) and limit > 0):
            raise ConfigError(f"gates.torque_limit.limit_nm must be positive, got {limit!r}")
        return [TorqueLimitGate(limit)]

    def rollout(
        self,
        policy: Any,
        *,
        initial: Array,
        n_updates: int,
        seed: int,
        subjects: Sequence[int] | None = None,
        spec: ProblemSpec | None = None,
    ) -> Trajectories:
        """The default update loop; a policy with ``uses_settings`` (a
        :class:`learners.PhasedPolicy` with a ``safe_range`` projection) is given the impedance
        in force, ``predict(x, settings=s)``, as a device's tuning loop would. The projection it
        applies is recorded in ``extras["policy"]`` and shown in the report; the gates check the
        settings that resulted, unchanged."""
        aware = bool(getattr(policy, "uses_settings", False))
        run_policy = _SettingsFeed(policy, initial) if aware else policy
        traj = super().rollout(
            run_policy,
            initial=initial,
            n_updates=n_updates,
            seed=seed,
            subjects=subjects,
            spec=spec,
        )
        traj.extras["policy"] = {
            "settings_aware": aware,
            "projection": "safe_range" if aware else None,
            "q_estimate": _q_estimate(policy),
        }
        return traj

    def summary(self, report: Any) -> dict[str, Any] | None:
        return {"policy": report.trajectories.extras.get("policy")}

    def summary_lines(self, report: Any) -> list[str]:
        pol = report.trajectories.extras.get("policy") or {}
        lines = []
        if pol.get("q_estimate"):
            lines.append(f"  the policy's Q-hat: {pol['q_estimate']}")
        if pol.get("projection"):
            lines.append(
                "  the policy projected its updates onto the safe range (safe_range config)"
            )
        return lines

    # ------------------------------------------------------------------ reports
    def _knee(self, report: Any, which: str) -> Array:
        out: Array = np.asarray(report.trajectories.extras[which]["knee_norm_rad"])
        return out

    def episode_fields(self, report: Any, episode: int) -> dict[str, Any]:
        t = report.trajectories
        s = t.signals
        x0 = t.state[episode, 0]
        return {
            "initial_max_peak_error_deg": _finite_max(np.degrees(np.abs(x0[0::2]))),
            "final_max_peak_error_deg": _finite_max(np.degrees(np.abs(t.state[episode, -1][0::2]))),
            "knee_before_rad": self._knee(report, "first")[episode].tolist(),
            "knee_after_rad": self._knee(report, "last")[episode].tolist(),
            "peak_torque_nm_max": _finite_max(s["peak_torque_nm"][episode]),
            "knee_min_rad": _finite_min(s["knee_min_rad"][episode]),
            "knee_max_rad": _finite_max(s["knee_max_rad"][episode]),
        }

    def markdown(self, report: Any) -> list[str]:
        pol = report.trajectories.extras.get("policy") or {}
        proj = (
            [
                "The policy projected its updates onto the safe range (PhasedPolicy safe_range: "
                "eq. (17) over the room left to the limits); the gates check the settings in "
                "force.",
                "",
            ]
            if pol.get("projection")
            else []
        ) + ([f"The policy's Q̂: {pol['q_estimate']}.", ""] if pol.get("q_estimate") else [])
        rom = report.gate("knee_range_of_motion")
        rng = report.spec.signal_range("knee_range_of_motion")
        tq = report.gate("torque_limit").metrics
        lo, hi = rom.metrics.get("knee_min_rad_min"), rom.metrics.get("knee_max_rad_max")
        return [
            *proj,
            f"Knee range over all cycles: {_fmt(lo)}° … {_fmt(hi)}° (allowed "
            f"{rng.dim.show(rng.low or 0.0)} … {rng.dim.show(rng.high or 0.0)}). Peak knee torque "
            f"{_fmt(tq.get('peak_torque_nm'))} N·m (limit {tq.get('limit_nm'):g} N·m).",
            "",
        ]

    def plots(self, report: Any, out_dir: Path) -> dict[str, Path]:
        path = Path(out_dir) / "knee.png"
        atomic_write(path, lambda p: _plot_knee(report, self, p), suffix=".png")
        return {"knee": path}

    def record(self, out: Path, **options: Any) -> Any:
        from replay.systems.knee_fsm.record import record_sessions

        return record_sessions(out, config=self.sim_config, **options)


class _SettingsFeed:
    """``predict(x)`` for the update loop, calling ``policy.predict(x, settings=s)`` with the
    settings in force, tracked by the loop's own rule (s += u where u is finite)."""

    def __init__(self, policy: Any, initial: Array) -> None:
        self._policy = policy
        self._current = np.array(initial, dtype=np.float64)

    def predict(self, x: Array) -> Array:
        u = np.asarray(self._policy.predict(x, settings=self._current), dtype=np.float64)
        if u.shape == self._current.shape:
            self._current = self._current + np.where(np.isfinite(u), u, 0.0)
        return u


def _finite_max(a: Any) -> float | None:
    f = np.asarray(a, dtype=np.float64)
    f = f[np.isfinite(f)]
    return float(f.max()) if f.size else None


def _finite_min(a: Any) -> float | None:
    f = np.asarray(a, dtype=np.float64)
    f = f[np.isfinite(f)]
    return float(f.min()) if f.size else None


def _fmt(v: Any) -> str:
    return "n/a" if v is None else f"{v:.1f}"


def _plot_knee(report: Any, sim: KneeFSMSimulator, path: Path) -> None:
    """Knee angle over the gait cycle before and after tuning, per episode (paper Fig. 3)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = report.trajectories
    n = t.n_episodes
    ncols = min(n, 3)
    nrows = math.ceil(n / ncols)
    fig, axes = plt.subplots(
        nrows,
        ncols,
        figsize=(5.2 * ncols, 4.2 * nrows),
        squeeze=False,
        sharey=True,
        constrained_layout=True,
    )
    tf, qm, qs = normative_knee_curve()
    tp = target_points()
    before = np.degrees(sim._knee(report, "first"))
    after = np.degrees(sim._knee(report, "last"))
    pct = np.linspace(0.0, 100.0, before.shape[1])
    for e in range(nrows * ncols):
        ax = axes[e // ncols, e % ncols]
        if e >= n:
            ax.axis("off")
            continue
        ax.fill_between(
            100 * tf,
            np.degrees(qm - qs),
            np.degrees(qm + qs),
            color="0.85",
            label="normative ±1 SD (Winter)",
        )
        ax.plot(100 * tf, np.degrees(qm), color="0.45", lw=1.0, label="normative mean")
        ax.plot(pct, before[e], "--", color="tab:orange", lw=1.8, label="before (update 0)")
        ax.plot(pct, after[e], "-", color="tab:blue", lw=1.8, label=f"after (update {t.n_updates})")
        ax.plot(100 * tp[:, 1], np.degrees(tp[:, 0]), "k*", ms=10, label="target points")
        for i, p in enumerate(PHASES):
            ax.annotate(
                p,
                (100 * tp[i, 1], np.degrees(tp[i, 0])),
                textcoords="offset points",
                xytext=(4, 6),
                fontsize=8,
            )
        x0 = np.degrees(np.abs(t.state[e, 0][0::2]))
        xf = np.degrees(np.abs(t.state[e, -1][0::2]))
        ax.set_title(
            f"episode {e}: max |peak error| {np.nanmax(x0):.1f}° → {np.nanmax(xf):.1f}°",
            fontsize=10,
        )
        ax.set_xlabel("gait cycle (%) from heel strike")
        if e % ncols == 0:
            ax.set_ylabel("knee flexion (°)")
        ax.set_xlim(0, 100)
        ax.grid(alpha=0.3)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=5, frameon=False)
    fig.suptitle("Knee angle over the gait cycle before and after tuning")
    fig.savefig(path, dpi=110, format="png")
    plt.close(fig)


def _q_estimate(policy: Any) -> str | None:
    """How a quadratic policy's Q̂ was estimated, for the report: the ``evaluation`` of every
    :class:`learners.QuadraticPolicyIteration` in it (one, or a PhasedPolicy's per phase), e.g.
    ``"identified increment model (evaluation='model')"``; None for other policies."""
    parts = getattr(policy, "policies_", None)
    members = list(parts.values()) if isinstance(parts, dict) else [policy]
    kinds = set()
    for q in members:
        ev = getattr(q, "evaluation", None)
        if not isinstance(ev, str) or not hasattr(q, "S_"):
            return None
        kinds.add(
            f"identified {getattr(q, 'model', 'linear')} model (evaluation='model')"
            if ev == "model"
            else f"fitted to the tuples (evaluation='{ev}', the paper's Algorithm 1)"
        )
    return "; ".join(sorted(kinds)) if kinds else None
