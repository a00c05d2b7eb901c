"""``ankle-aan`` through the simulator contract: :class:`AnkleAANSimulator`.

- :meth:`~AnkleAANSimulator.make_env` — :class:`.env.AnkleAAN` (one step = one
  stride, action d̃ ∈ [0, 1]);
- :meth:`~AnkleAANSimulator.batch` — the fixed-width runner (:class:`.physics.
  WidthRunner`): settings (E, 1) = d (rad) held for ``strides_per_update`` strides;
- :meth:`~AnkleAANSimulator.rollout` — the paper's protocol instead of the generic update loop
  (:func:`.protocol.run_protocol`): B, T1…Tn, P for the episodes' subjects plus
  the control group; the policy sets d every training stride and, when it can (ADHDP), learns
  online. The :class:`~replay.gates.Trajectories` hold the learning group's training strides
  (state S, settings = d applied, actions = the actor's d, per-stride ankle extremes and torque,
  truncated to the shortest walker's stride count); everything else goes to ``extras``;
- gates: the spec's (action bounds, safe range, ankle range, orthosis torque ≤ τ_max, finite) and
  ``phase_locked`` (the oscillator estimate's rms phase error in every walk after the first
  ramp-up);
- report: the summary of the issue (:meth:`ProtocolResult.summary`), Fig. 3, Fig. 4, the lag plot;
  with ``record_dir`` set, one ROS 2 bag per walker.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from gaitdata.problems import ProblemSpec
from replay.gates import GateResult, Trajectories, Violation
from replay.simulator import Simulator, UpdateResult
from replay.systems.ankle_aan.physics import AnkleSimConfig, WidthRunner
from replay.systems.ankle_aan.problem import ANKLE_AAN

__all__ = ["AnkleAANSimulator", "PhaseLockedGate"]

Array = NDArray[np.float64]
_SIM_KEYS = tuple(f.name for f in fields(AnkleSimConfig))


class _Runner:
    def __init__(self, runner: WidthRunner, strides: int) -> None:
        self.runner = runner
        self.strides = strides

    def run(self, settings: Array) -> UpdateResult:
        out = self.runner.run(np.asarray(settings, dtype=np.float64)[:, 0], self.strides)
        c = self.strides
        return UpdateResult(
            state=out.state,
            signals={
                "ankle_min_rad": np.repeat(out.ankle_min_rad[:, None], c, axis=1),
                "ankle_max_rad": np.repeat(out.ankle_max_rad[:, None], c, axis=1),
                "torque_abs_max_nm": np.repeat(out.max_torque_nm[:, None], c, axis=1),
            },
            finite=out.finite,
            extras={"cost": out.cost},
        )


@dataclass(frozen=True)
class PhaseLockedGate:
    """The oscillator phase estimate locked: rms phase error ≤ ``tol`` (fraction of the cycle) in
    every walk of every walker after the first ramp-up (the estimator's warm-up)."""

    tol: float
    name: str = "phase_locked"

    def __call__(self, traj: Trajectories, spec: ProblemSpec) -> GateResult:
        res = traj.extras.get("protocol")
        viol: list[Violation] = []
        worst = 0.0
        if res is not None:
            for st in res.stats:
                if st.name == "ramp-B":
                    continue
                for e, v in enumerate(st.phase_rms.tolist()):
                    worst = max(worst, v)
                    if e < res.n_subjects and not v <= self.tol:
                        viol.append(Violation(
                            self.name, e, 0, "phase_rms", float(v), self.tol,
                            f"episode {e}, walk {st.name}: rms phase error {100 * v:.1f} % of "
                            f"the cycle above {100 * self.tol:.1f} %"))
        return GateResult(
            name=self.name, passed=not viol,
            description=f"oscillator phase estimate locked (rms error ≤ {100 * self.tol:g} % of "
                        "the cycle in every walk)",
            violations=viol, metrics={"worst_rms_phase_error_pct": 100 * worst},
        )


class AnkleAANSimulator(Simulator):
    """The ``ankle-aan`` simulator (see the module docstring); options = the fields of
    :class:`AnkleSimConfig` plus ``control`` (run the control group), ``arms`` (also run the
    fixed-width and unassisted arms on the same subjects: ``summary()["arms"]``),
    ``strides_per_update``
    (the batched runner's) and ``record_dir`` (write bags there; "" for none)."""

    spec: ClassVar[ProblemSpec] = ANKLE_AAN
    description: ClassVar[str] = (
        "ankle orthosis in swing, assist-as-needed impedance field (width d per stride), "
        "impaired-dorsiflexion subjects who slack and learn; B, T1-T3, P protocol"
    )
    paper: ClassVar[str | None] = "rl-aan-gait-training-adhdp.txt"
    options: ClassVar[dict[str, Any]] = {
        **AnkleSimConfig().as_dict(),
        "control": True,
        "arms": False,
        "strides_per_update": 10,
        "record_dir": "",
    }
    cycles_per_update = 1
    plot_names: ClassVar[dict[str, str]] = {"state": "stride_state", "settings": "width_d"}

    def __init__(self, config: Mapping[str, Any] | None = None) -> None:
        super().__init__(config)
        self.sim_config = AnkleSimConfig.from_mapping(
            {k: v for k, v in self.config.items() if k in _SIM_KEYS})
        spu = self.config["strides_per_update"]
        if isinstance(spu, bool) or not isinstance(spu, int) or spu < 1:
            raise ConfigError(f"ankle-aan: strides_per_update must be an integer >= 1, got {spu!r}")
        for key in ("control", "arms"):
            if not isinstance(self.config[key], bool):
                raise ConfigError(f"ankle-aan: {key} must be true or false, "
                                  f"got {self.config[key]!r}")

    def make_env(self) -> Any:
        from replay.systems.ankle_aan.env import AnkleAAN

        return AnkleAAN(config=self.sim_config)

    def batch(self, n_episodes: int, seed: int, subjects: Sequence[int] | None = None) -> _Runner:
        return _Runner(WidthRunner(n_episodes, seed=seed, config=self.sim_config,
                                   subjects=subjects), int(self.config["strides_per_update"]))

    def gates(self, params: Mapping[str, Mapping[str, Any]] | None = None) -> list[Any]:
        tol = float((params or {}).get("phase_locked", {}).get("tol",
                                                               self.sim_config.phase_lock_tol))
        return [PhaseLockedGate(tol)]

    def rollout(
        self, policy: Any, *, initial: Array, n_updates: int, seed: int,
        subjects: Sequence[int] | None = None, spec: ProblemSpec | None = None,
    ) -> Trajectories:
        import sys

        from tqdm import tqdm

        from replay.systems.ankle_aan.protocol import run_protocol

        n = int(np.asarray(initial).shape[0])
        record = str(self.config["record_dir"] or "")
        cfg = self.sim_config
        bar = tqdm(total=2 * (cfg.n_train + 2), desc="ankle-aan protocol", unit="walk",
                   disable=not sys.stderr.isatty(), leave=False)

        def step(msg: str) -> None:
            bar.set_postfix_str(msg)
            bar.update(1)

        try:
            res = run_protocol(policy, n_subjects=n, seed=seed, config=cfg, subjects=subjects,
                               control=bool(self.config["control"]), keep_walks=bool(record),
                               progress=step)
            if self.config["arms"]:
                from replay.systems.ankle_aan.protocol import run_arms

                res.arms = run_arms(res.subject_ids, seed=seed, config=cfg)
        finally:
            bar.close()
        recorded = None
        if record:
            from replay.systems.ankle_aan.record import record_protocol

            recorded = record_protocol(res, record)
            res.walks.clear()
        rows = [np.vstack([res.strides[t][i] for t in res.trials if t.startswith("T")])
                for i in range(n)]
        c = min(r.shape[0] for r in rows)
        if c < 2:
            raise ConfigError("ankle-aan: fewer than 2 training strides; lengthen train_s")
        r = np.stack([rr[:c] for rr in rows])  # (E, C, 13)
        return Trajectories(
            state=r[:, :, :3], settings=r[:, :, 4:5], actions=r[:, :-1, 8:9],
            signals={"ankle_min_rad": r[:, :, 9:10], "ankle_max_rad": r[:, :, 10:11],
                     "torque_abs_max_nm": r[:, :, 11:12]},
            finite=np.all(np.isfinite(r[:, :, :5]), axis=2)[:, :, None],
            extras={"protocol": res, "recorded": recorded},
        )

    # ------------------------------------------------------------------ report hooks
    @staticmethod
    def _res(report: Any) -> Any:
        res = report.trajectories.extras.get("protocol")
        if res is None:
            raise ConfigError("ankle-aan: this report has no protocol run")
        return res

    def summary(self, report: Any) -> dict[str, Any] | None:
        summary: dict[str, Any] = self._res(report).summary()
        return summary

    def extras(self, report: Any) -> dict[str, Any] | None:
        from replay.systems.ankle_aan.report import extras

        out: dict[str, Any] = extras(self._res(report))
        return out

    def episode_fields(self, report: Any, episode: int) -> dict[str, Any]:
        res = self._res(report)
        b, p = res.means("B")[episode], res.means("P")[episode]
        return {"ep_B_deg": float(np.degrees(b[1])), "ep_P_deg": float(np.degrees(p[1])),
                "erms_B_deg": float(np.degrees(b[2])), "erms_P_deg": float(np.degrees(p[2]))}

    def summary_lines(self, report: Any) -> list[str]:
        s = self.summary(report) or {}
        lines = [f"  ankle-aan: |e_p| B {s['ep_B_mean']:.2f}° -> P {s['ep_P_mean']:.2f}° "
                 f"(rank-sum p = {s['p_ep']:.3g}); lag of d behind Ū_c {s['lag_strides']} strides; "
                 f"tier ceilings held Ū_c on {s['tier_cap_hits']} strides"]
        if s.get("control_ep_B_mean") is not None:
            lines.append(f"  control (no motor learning): |e_p| B {s['control_ep_B_mean']:.2f}° "
                         f"-> P {s['control_ep_P_mean']:.2f}°")
        rec = report.trajectories.extras.get("recorded")
        if rec is not None:
            lines.append(f"  recorded {len(rec.paths)} bags in {rec.paths[0].parent}")
        return lines

    def markdown(self, report: Any) -> list[str]:
        from replay.systems.ankle_aan.report import markdown

        return markdown(self._res(report))

    def plots(self, report: Any, out_dir: Path) -> dict[str, Path]:
        from replay.systems.ankle_aan.report import plots

        return plots(self._res(report), out_dir)
