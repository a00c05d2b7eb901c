"""``hip-lift``: the hip-lift simulator (:mod:`replay.systems.hip_lift`) through the contract.

One update = one gait cycle of the affected leg; ``rollout`` lets the robot follow the policy
(imitation: x_r for the tracked patient state, TDE impedance control) for ``n_updates + 1`` cycles
of every episode, and — for the paper's comparison in the report — runs the same patients
unassisted, with the simulated therapist (demonstration) and as the paper's baseline (no cord,
no robot). Trajectories: ``state`` the
cycle-mean patient state, ``settings`` the cycle-mean lift target, ``actions`` the cycle-mean
policy output; signals per cycle: ``min_toe_clearance_affected_m`` / ``_sound_m`` (mid swing),
``max_toe_clearance_*``, ``peak_rope_force_n``, ``peak_robot_speed_m_s``.

The robot's controller clamps the commanded x_r to its lift axis' travel ``[home, home +
lift_limit_m]``; ``actions`` record the policy's raw outputs (cycle means), so out-of-range
commands are visible in the report.

Gates: the spec's rope force and robot speed ranges, ``finite``, and :class:`NoScuffingGate`
(minimum mid-swing toe clearance of both feet above 0 in every swing). Report: ``summary`` (the
issue's shape), Table I, KS shares in report.md, ``fig4.png`` and ``fig5.png``.

Options: the fields of :class:`.HipLiftConfig` (``cycles`` is set by the
validation's update count) plus ``compare`` (run the unassisted and demonstration comparisons).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from gaitdata.problems import ProblemSpec
from gaitdata.util import atomic_write
from replay.gates import GateResult, Trajectories, Violation
from replay.simulator import Simulator, UpdateResult
from replay.systems.hip_lift.physics import HipLiftBatch, HipLiftConfig, HipLiftRun
from replay.systems.hip_lift.problem import HIP_LIFT

__all__ = ["HipLiftSimulator", "NoScuffingGate"]

Array = NDArray[np.float64]
_SKIP = {"cycles", "robot"}
_OPTIONS: dict[str, Any] = {
    f.name: f.default for f in fields(HipLiftConfig) if f.name not in _SKIP
}
_OPTIONS["compare"] = True


def hip_lift_config(config: Mapping[str, Any], cycles: int = 10) -> HipLiftConfig:
    """A :class:`HipLiftConfig` from option values (lists become tuples)."""
    values: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v
                              for k, v in config.items() if k != "compare"}
    try:
        return HipLiftConfig(cycles=cycles, **values)
    except TypeError as err:
        raise ConfigError(f"simulator hip-lift: {err}") from err


@dataclass(frozen=True)
class NoScuffingGate:
    """The minimum mid-swing toe clearance of both feet above 0 in every swing."""

    name: str = "no_scuffing"

    def __call__(self, traj: Trajectories, spec: ProblemSpec) -> GateResult:
        viol = []
        worst = np.inf
        for foot in ("affected", "sound"):
            sig = np.asarray(traj.signals[f"min_toe_clearance_{foot}_m"], dtype=np.float64)
            worst = min(worst, float(np.nanmin(sig)))
            for e, k, c in np.argwhere(~(sig > 0.0)):
                v = float(sig[e, k, c])
                viol.append(Violation(
                    self.name, int(e), int(k), f"min_toe_clearance_{foot}_m", v, 0.0,
                    f"episode {e}, cycle {k}: the {foot} toe's mid-swing clearance is "
                    f"{1000 * v:.1f} mm (scuff: <= 0)"))
        return GateResult(
            name=self.name, passed=not viol,
            description="minimum mid-swing toe clearance of both feet above 0 mm in every swing",
            violations=viol,
            metrics={"min_toe_clearance_mm": 1000 * worst if np.isfinite(worst) else None,
                     "scuffed_swings": len(viol)},
        )


class _Runner:
    """Generic update runner (one update = one cycle at a constant lift target): for tests and
    RL-style use; validation uses :meth:`HipLiftSimulator.rollout`."""

    def __init__(self, batch: HipLiftBatch) -> None:
        self._batch = batch

    def run(self, settings: Array) -> UpdateResult:
        x_r = np.asarray(settings, dtype=np.float64).reshape(self._batch.n)
        res = self._batch.run("imitation", lambda s: x_r, cycles=1)
        return _update(res, 0)


def _cycle_means(run: HipLiftRun, key_t: str, values: Array, n: int) -> Array:
    """Mean of ``values`` (E, m) at times ``run.trace[key_t]`` per affected-leg cycle -> (E, n)."""
    t = run.trace[key_t]
    hs = run.heel_strike_s
    out = np.full((t.shape[0], n), np.nan)
    for c in range(min(n, hs.shape[1] - 1)):
        m = (t >= hs[:, c:c + 1]) & (t < hs[:, c + 1:c + 2])
        cnt = m.sum(axis=1)
        out[:, c] = np.where(cnt > 0, np.where(m, values, 0.0).sum(axis=1) / np.maximum(cnt, 1),
                             np.nan)
    return out


def _update(run: HipLiftRun, c: int) -> UpdateResult:
    state = np.stack([_cycle_means(run, "camera_t_s", run.trace["camera_state_dx_m"], c + 1),
                      _cycle_means(run, "camera_t_s", run.trace["camera_state_v_m_s"], c + 1)],
                     axis=2)[:, c]
    return UpdateResult(state=state, signals={k: v[:, c:c + 1] for k, v in _signals(run).items()},
                        finite=run.finite[:, c:c + 1])


def _signals(run: HipLiftRun) -> dict[str, Array]:
    return {
        "min_toe_clearance_affected_m": run.min_clearance_m["affected"],
        "min_toe_clearance_sound_m": run.min_clearance_m["sound"],
        "max_toe_clearance_affected_m": run.max_clearance_m["affected"],
        "max_toe_clearance_sound_m": run.max_clearance_m["sound"],
        "peak_rope_force_n": run.peak_rope_force_n,
        "peak_robot_speed_m_s": run.peak_robot_speed_m_s,
    }


class HipLiftSimulator(Simulator):
    """The hip-lift simulator through the contract (see the module docstring)."""

    spec: ClassVar[ProblemSpec] = HIP_LIFT
    description: ClassVar[str] = (
        "treadmill walker with foot drop, rope to a hip harness, 2-DoF robot under TDE impedance "
        "control; one update = one gait cycle, toe clearance per swing"
    )
    paper: ClassVar[str | None] = "therapist-taught-gmm-gmr-foot-drop.txt"
    options: ClassVar[dict[str, Any]] = _OPTIONS
    plot_names: ClassVar[dict[str, str]] = {"state": "patient_state", "settings": "robot_lift"}
    has_recorder: ClassVar[bool] = True

    def __init__(self, config: Mapping[str, Any] | None = None) -> None:
        super().__init__(config)
        self.hl_config = hip_lift_config(self.config)
        self.cycles_per_update = 1

    def make_env(self) -> Any:
        from replay.systems.hip_lift.env import HipLiftEnv

        return HipLiftEnv(config=self.hl_config)

    def batch(self, n_episodes: int, seed: int, subjects: Sequence[int] | None = None) -> _Runner:
        ids = [0] * n_episodes if subjects is None else [int(s) for s in subjects]
        return _Runner(HipLiftBatch(n_episodes, seed=seed, config=self.hl_config, subjects=ids))

    def gates(self, params: Mapping[str, Mapping[str, Any]] | None = None) -> list[Any]:
        own = dict((params or {}).get("no_scuffing", {}))
        if own:
            raise ConfigError(f"gates.no_scuffing: takes no parameters, got {sorted(own)}")
        return [NoScuffingGate()]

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
        from replay.systems.hip_lift.policy import policy_function

        n_ep = int(np.asarray(initial).shape[0])
        ids = [0] * n_ep if subjects is None else [int(s) for s in subjects]
        cfg = dataclasses.replace(self.hl_config, cycles=n_updates + 1)
        batch = HipLiftBatch(n_ep, seed=seed, config=cfg, subjects=ids)
        act = policy_function(policy)
        outputs: list[Array] = []

        def recorded(states: Array) -> Array:
            out = act(states)
            outputs.append(out)
            return out

        runs: dict[str, HipLiftRun] = {}
        if self.config.get("compare", True):
            runs["unassisted"] = batch.run("unassisted")
            runs["demonstration"] = batch.run("demonstration")
        runs["imitation"] = im = batch.run("imitation", recorded)
        if self.config.get("compare", True):  # after the others: their seeds stay as they were
            runs["baseline"] = batch.run("baseline")
        cyc = n_updates + 1
        ct = "camera_t_s"
        state = np.stack([_cycle_means(im, ct, im.trace["camera_state_dx_m"], cyc),
                          _cycle_means(im, ct, im.trace["camera_state_v_m_s"], cyc)], axis=2)
        u = outputs[0].reshape(n_ep, -1)
        act_mean = _cycle_means(im, ct, u, cyc)[:, :, None]
        target = _cycle_means(im, "t_s", im.trace["robot_target_m"], cyc)[:, :, None]
        return Trajectories(
            state=state, settings=target, actions=act_mean[:, 1:],
            signals={k: v[:, :, None] for k, v in _signals(im).items()},
            finite=im.finite[:, :, None], extras={"runs": runs},
        )

    # ------------------------------------------------------------------ reports
    @staticmethod
    def _runs(report: Any) -> dict[str, HipLiftRun]:
        runs: dict[str, HipLiftRun] = report.trajectories.extras["runs"]
        return runs

    def summary(self, report: Any) -> dict[str, Any] | None:
        from replay.systems.hip_lift.report import summary

        extras = report.trajectories.extras
        return summary(self._runs(report), extras.get("paper_runs"),
                       extras.get("paper_settings"))

    def summary_lines(self, report: Any) -> list[str]:
        from replay.systems.hip_lift.report import table_i_markdown

        return table_i_markdown(self._runs(report),
                                report.trajectories.extras.get("extra_runs") or {})

    def markdown(self, report: Any) -> list[str]:
        from replay.systems.hip_lift.report import ks_results, table_i_markdown

        runs = self._runs(report)
        extra = report.trajectories.extras.get("extra_runs") or {}
        lines = ["## Table I — maximum toe clearance per swing, mean ± SD", ""]
        lines += table_i_markdown(runs, extra)
        paper = report.trajectories.extras.get("paper_runs")
        if paper:
            st = report.trajectories.extras.get("paper_settings") or {}
            lines += ["", "## Table I under the paper's settings — " + ", ".join(
                f"{k} {v}" for k, v in st.items()), ""]
            lines += table_i_markdown(paper)
        ks = ks_results(runs) if len(runs) > 1 else {}
        if ks:
            lines += ["", "## Fig. 5 — Kolmogorov–Smirnov per normalised index", "",
                      "| imitation, affected foot vs | share of the cycle with h = 1 |",
                      "|---|---|"]
            lines += [f"| {k} | {100 * v['dissimilar_fraction']:.1f} % |" for k, v in ks.items()]
        lines += ["", "![Fig. 4](fig4.png)", "", "![Fig. 5](fig5.png)", ""]
        return lines

    def plots(self, report: Any, out_dir: Path) -> dict[str, Path]:
        from replay.systems.hip_lift.report import fig4_plot, fig5_plot, ks_results

        runs = self._runs(report)
        out = Path(out_dir)
        p4, p5 = out / "fig4.png", out / "fig5.png"
        atomic_write(p4, lambda p: fig4_plot(runs, p), suffix=".png")
        ks = ks_results(runs) if len(runs) > 1 else {}
        atomic_write(p5, lambda p: fig5_plot(ks, p), suffix=".png")
        return {"fig4": p4, "fig5": p5}

    def record(self, out: Path, **options: Any) -> Any:
        from replay.systems.hip_lift.record import record_sessions

        opts = dict(options)
        cycles = int(opts.pop("updates", 10))  # one update = one gait cycle
        if "cycles_per_update" in opts:
            raise ConfigError("gait simulate hip-lift: --cycles-per-update does not apply "
                              "(one update is one gait cycle); give --updates N cycles")
        cfg = dataclasses.replace(self.hl_config, cycles=cycles)
        return record_sessions(out, config=cfg, cycles=cycles, **opts)
