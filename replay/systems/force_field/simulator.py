"""The ``force-field`` simulator (registered): Env, batched runner, the training protocol, report.

One :class:`ForceFieldSimulator` (a :class:`replay.simulator.Simulator` with the problem spec
:data:`gaitdata.problems.FORCE_FIELD`) gives everything the replay needs for this system:

- :meth:`~ForceFieldSimulator.make_env` — the gymnasium Env (one λ per step);
- :meth:`~ForceFieldSimulator.batch` — the batched runner: ``run(settings (E, 1))`` runs one
  trial per simulated subject at λ = settings; ``state`` (E, 3) = [EG, TE, J] of the trial;
- the generic closed loop (``gait replay POLICY --sim force-field``): a policy mapping the last
  trial's [EG, TE, J] to the next λ (absolute), gated by the spec (action bounds, safe range,
  finite);
- :meth:`~ForceFieldSimulator.train` — the paper's protocol with ask/tell optimisers instead of a
  policy (``gait replay --sim force-field --optimizer bo,greedy``), the same gates on the trials,
  and :meth:`~ForceFieldSimulator.write_report` — report.json, report.md and the figures.

Options (``--sim-config FILE.toml`` / ``--set key=value``): every field of
:class:`.physics.ForceFieldConfig` (robot, field, population) and of
:class:`.protocol.ProtocolConfig` (trial counts, acquisition, ξ,
incumbent, true-optimum grid).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, fields, replace
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from gaitdata.problems import ProblemSpec
from replay.gates import GateResult, Trajectories, evaluate_gates
from replay.simulator import Simulator, UpdateResult
from replay.systems.force_field.physics import ForceFieldBatch, ForceFieldConfig, Subjects
from replay.systems.force_field.problem import FORCE_FIELD
from replay.systems.force_field.protocol import GroupResult, ProtocolConfig, run_protocol

__all__ = ["DESCRIPTION", "NAME", "PAPER", "ForceFieldSimulator", "TrialRunner", "trajectories"]

NAME = "force-field"
PAPER = "bayesian-optimization-aan-upper-limb.txt"
DESCRIPTION = ("planar upper-limb robot, radial force field of stiffness λ (eq. 1), Stribeck "
               "friction (eq. 4-5), simulated subjects; EG, TE, J per trial (eq. 6-10)")


class TrialRunner:
    """Batched runner: E subjects, one trial each per :meth:`run` (motor learning on)."""

    def __init__(self, sim: ForceFieldBatch) -> None:
        self.sim = sim

    def run(self, settings: NDArray[np.float64]) -> UpdateResult:
        """One trial per subject at λ = ``settings`` (E, 1): state (E, 3) [EG, TE, J]."""
        lam = np.asarray(settings, dtype=np.float64).reshape(len(self.sim))
        r = self.sim.run_trial(lam)
        state = np.column_stack([r.eg_j, r.te_m, r.j])
        ok: NDArray[np.bool_] = np.asarray(np.isfinite(state).all(axis=1))
        return UpdateResult(state=state, finite=ok[:, None],
                            extras={"engagement": r.engagement[:, None]})


def _options() -> dict[str, Any]:
    out: dict[str, Any] = {}
    for cls in (ForceFieldConfig, ProtocolConfig):
        for k, v in asdict(cls()).items():
            out[k] = list(v) if isinstance(v, tuple) else v
    return out


def trajectories(groups: Mapping[str, GroupResult]) -> Trajectories:
    """The training trials of every group as the contract's :class:`Trajectories` (episodes =
    group × subject): update k is trial k + 1, its setting the trial's λ, its state [EG, TE, J];
    the action after update k is the next trial's λ (absolute)."""
    lam = np.vstack([g.lam for g in groups.values()])
    state = np.stack([np.vstack([g.eg_j for g in groups.values()]),
                      np.vstack([g.te_m for g in groups.values()]),
                      np.vstack([g.j for g in groups.values()])], axis=-1)
    ok: NDArray[np.bool_] = np.asarray(np.isfinite(state).all(axis=-1) & np.isfinite(lam))
    finite = ok[:, :, None]
    return Trajectories(state=state, settings=lam[:, :, None], actions=lam[:, 1:, None],
                        finite=finite)


class ForceFieldSimulator(Simulator):
    """The ``force-field`` system; see the module docstring."""

    spec: ClassVar[ProblemSpec] = FORCE_FIELD
    description: ClassVar[str] = (
        "planar upper-limb robot, radial force field of stiffness lambda (eq. 1), Stribeck "
        "friction, simulated subjects who learn; EG, TE, J per trial (eq. 6-10)"
    )
    paper: ClassVar[str | None] = "bayesian-optimization-aan-upper-limb.txt"
    options: ClassVar[dict[str, Any]] = _options()
    plot_names: ClassVar[dict[str, str]] = {"state": "outcomes", "settings": "stiffness"}

    def __init__(self, config: Mapping[str, Any] | None = None) -> None:
        super().__init__(config)
        proto_keys = {f.name for f in fields(ProtocolConfig)}
        sim_vals = {k: v for k, v in self.config.items() if k not in proto_keys}
        self.sim_config = ForceFieldConfig.from_mapping(sim_vals)
        base = ProtocolConfig()
        typed: dict[str, Any] = {}
        for k in proto_keys:
            v = self.config[k]
            kind = type(getattr(base, k))
            try:
                typed[k] = kind(v)
            except (TypeError, ValueError) as err:
                raise ConfigError(f"force-field: {k} must be a {kind.__name__}, got {v!r}") from err
            if kind is int and float(v) != typed[k]:
                raise ConfigError(f"force-field: {k} must be an integer, got {v!r}")
        self.protocol = replace(base, **typed)
        self._check_protocol()

    def _check_protocol(self) -> None:
        p = self.protocol
        problems = []
        for k in ("n_initial", "n_optimised", "transparent_trials", "grid_points",
                  "grid_repeats"):
            v = getattr(p, k)
            if v < 1:
                problems.append(f"force-field: {k} must be a positive integer, got {v!r}")
        if p.acquisition not in ("pi", "ei", "lcb"):
            problems.append(
                f"force-field: acquisition must be pi, ei or lcb, got {p.acquisition!r}")
        if p.incumbent not in ("observed", "posterior_mean"):
            problems.append("force-field: incumbent must be observed or posterior_mean, got "
                            f"{p.incumbent!r}")
        if problems:
            raise ConfigError(problems)

    # -- the generic pieces
    def make_env(self) -> Any:
        """The gymnasium Env (:class:`.env.ForceFieldEnv`)."""
        from replay.systems.force_field.env import ForceFieldEnv

        return ForceFieldEnv(config=self.sim_config, n_trials=self.protocol.n_training)

    def batch(self, n_episodes: int, seed: int,
              subjects: Sequence[int] | None = None) -> TrialRunner:
        """A batched runner over ``n_episodes`` simulated subjects (ids 0… or ``subjects``)."""
        ids = np.arange(n_episodes) if subjects is None else np.asarray(subjects)
        subj = Subjects.sample(len(ids), seed, self.sim_config, ids=ids.astype(np.int64))
        return TrialRunner(ForceFieldBatch(subj, seed=seed, config=self.sim_config))

    # -- the protocol
    def train(self, optimizers: list[str], n_subjects: int, seed: int,
              progress: Callable[[int], None] | None = None) -> dict[str, GroupResult]:
        """The protocol for every optimiser group on twins of ``n_subjects`` subjects."""
        if n_subjects < 1:
            raise ConfigError(f"force-field: --subjects must be at least 1, got {n_subjects}")
        subj = Subjects.sample(n_subjects, seed, self.sim_config)
        return run_protocol(optimizers, subj, seed=seed, config=self.sim_config,
                            proto=self.protocol, progress=progress)

    def protocol_gates(self, groups: Mapping[str, GroupResult]) -> list[GateResult]:
        """The spec's gates (action bounds and safe range λ ∈ [0.1, 1], finite) on the trials."""
        return evaluate_gates(trajectories(groups), self.spec, self.gates({}))

    def meta(self, n_subjects: int, seed: int) -> dict[str, Any]:
        p = self.protocol
        return {"n_subjects": n_subjects, "seed": seed, "n_initial": p.n_initial,
                "n_training": p.n_training, "transparent_trials": p.transparent_trials,
                "beta_j_per_m": self.sim_config.beta_j_per_m, "acquisition": p.acquisition,
                "xi": p.xi, "incumbent": p.incumbent, "grid_points": p.grid_points,
                "grid_repeats": p.grid_repeats}

    def write_report(self, groups: Mapping[str, GroupResult], out_dir: Path, *,
                     n_subjects: int, seed: int) -> dict[str, Path]:
        """report.json (summary, gates), report.md and the figures into ``out_dir``."""
        from gaitdata.util import atomic_write, to_jsonable
        from replay.systems.force_field import report as rep

        doc = self.report_doc(groups, n_subjects=n_subjects, seed=seed)
        out_dir.mkdir(parents=True, exist_ok=True)
        files = rep.plots(groups, out_dir, n_initial=self.protocol.n_initial)
        text = json.dumps(to_jsonable(doc), indent=1, allow_nan=False)
        atomic_write(out_dir / "report.json", lambda p: p.write_text(text + "\n"))
        lines = ["# gait replay --sim force-field", "", *rep.markdown(doc["summary"])]
        lines += ["## Gates", ""] + [f"- {g['name']}: {'passed' if g['passed'] else 'FAILED'}"
                                     for g in doc["gates"]] + [""]
        md = "\n".join(lines)
        atomic_write(out_dir / "report.md", lambda p: p.write_text(md))
        return {"report.json": out_dir / "report.json", "report.md": out_dir / "report.md",
                **{f"{k}.png": v for k, v in files.items()}}

    def report_doc(self, groups: Mapping[str, GroupResult], *, n_subjects: int,
                   seed: int) -> dict[str, Any]:
        from replay.systems.force_field import report as rep

        gates = self.protocol_gates(groups)
        return {
            "sim": NAME, "paper": PAPER,
            "passed": all(g.passed for g in gates),
            "gates": [g.to_dict() for g in gates],
            "summary": rep.summary(groups, n_initial=self.protocol.n_initial,
                                   meta=self.meta(n_subjects, seed)),
        }
