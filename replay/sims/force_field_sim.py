"""The ``force-field`` simulator object: Env, batched runner, the training protocol and its report.

One object gives everything the replay needs for this system:

- :meth:`ForceFieldSimulator.make_env` — the gymnasium Env (one λ per step);
- :meth:`ForceFieldSimulator.batch` — a batched runner: ``run(settings (E, 1))`` runs one trial
  per simulated subject at λ = settings and returns EG, TE, J per subject;
- :meth:`ForceFieldSimulator.train` — the paper's protocol per group of optimisers
  (:func:`~replay.sims.force_field_protocol.run_protocol`);
- :meth:`ForceFieldSimulator.gates` — λ inside [0.1, 1.0] (action bounds), every J finite,
  every trial reached P5;
- :meth:`ForceFieldSimulator.write_report` — report.json, report.md and the figures.

Settings (``--sim-config FILE.toml`` / ``--set key=value``): any field of
:class:`~replay.sims.force_field.ForceFieldConfig` (robot, field, population) or of
:class:`~replay.sims.force_field_protocol.ProtocolConfig` (trial counts, acquisition, ξ,
incumbent, true-optimum grid).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from replay.sims.force_field import (
    LAMBDA_RANGE,
    ForceFieldBatch,
    ForceFieldConfig,
    Subjects,
    TrialResult,
)
from replay.sims.force_field_protocol import GroupResult, ProtocolConfig, run_protocol

__all__ = ["NAME", "ForceFieldSimulator", "GateOutcome", "TrialRunner"]

NAME = "force-field"
PAPER = "papers/bayesian-optimization-aan-upper-limb.txt"
DESCRIPTION = ("planar upper-limb robot, radial force field of stiffness λ (eq. 1), Stribeck "
               "friction (eq. 4-5), simulated subjects; EG, TE, J per trial (eq. 6-10)")


@dataclass(frozen=True)
class GateOutcome:
    """A gate's verdict: name, passed, the first problems."""

    name: str
    passed: bool
    problems: list[str]


class TrialRunner:
    """Batched runner: E subjects, one trial each per :meth:`run` (motor learning on)."""

    def __init__(self, sim: ForceFieldBatch) -> None:
        self.sim = sim

    def run(self, settings: NDArray[np.float64]) -> TrialResult:
        """One trial per subject at λ = ``settings`` (E, 1) or (E,)."""
        lam = np.asarray(settings, dtype=np.float64).reshape(len(self.sim))
        return self.sim.run_trial(lam)


class ForceFieldSimulator:
    """The ``force-field`` system; see the module docstring."""

    name = NAME

    def __init__(self, config: Mapping[str, Any] | None = None) -> None:
        values = dict(config or {})
        proto_keys = {f.name for f in fields(ProtocolConfig)}
        proto_vals = {k: values.pop(k) for k in list(values) if k in proto_keys}
        self.config = ForceFieldConfig.from_mapping(values)
        base = ProtocolConfig()
        typed: dict[str, Any] = {}
        for k, v in proto_vals.items():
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
        """The gymnasium Env (:class:`~replay.sims.force_field_env.ForceFieldEnv`)."""
        from replay.sims.force_field_env import ForceFieldEnv

        return ForceFieldEnv(config=self.config, n_trials=self.protocol.n_training)

    def batch(self, n_episodes: int, seed: int,
              subjects: list[int] | None = None) -> TrialRunner:
        """A batched runner over ``n_episodes`` simulated subjects (ids 0… or ``subjects``)."""
        ids = np.arange(n_episodes) if subjects is None else np.asarray(subjects)
        subj = Subjects.sample(len(ids), seed, self.config, ids=ids.astype(np.int64))
        return TrialRunner(ForceFieldBatch(subj, seed=seed, config=self.config))

    # -- the protocol
    def train(self, optimizers: list[str], n_subjects: int, seed: int,
              progress: Callable[[int], None] | None = None) -> dict[str, GroupResult]:
        """The protocol for every optimiser group on twins of ``n_subjects`` subjects."""
        if n_subjects < 1:
            raise ConfigError(f"force-field: --subjects must be at least 1, got {n_subjects}")
        subj = Subjects.sample(n_subjects, seed, self.config)
        return run_protocol(optimizers, subj, seed=seed, config=self.config,
                            proto=self.protocol, progress=progress)

    def gates(self, groups: Mapping[str, GroupResult]) -> list[GateOutcome]:
        """Action bounds (λ ∈ [0.1, 1]), finite J, EG, TE."""
        lo, hi = LAMBDA_RANGE
        out = []
        bad_lam = [f"{n}: subject {int(g.subject_ids[i])} trial {k + 1}: λ = {g.lam[i, k]:g}"
                   for n, g in groups.items() for i, k in zip(*np.nonzero(
                       (g.lam < lo - 1e-12) | (g.lam > hi + 1e-12)), strict=True)]
        out.append(GateOutcome("action_bounds", not bad_lam, bad_lam[:3]))
        bad = [f"{n}: subject {int(g.subject_ids[i])} trial {k + 1}: non-finite outcome"
               for n, g in groups.items() for i, k in zip(*np.nonzero(
                   ~np.isfinite(g.j) | ~np.isfinite(g.eg_j) | ~np.isfinite(g.te_m)),
                   strict=True)]
        out.append(GateOutcome("finite", not bad, bad[:3]))
        return out

    def meta(self, n_subjects: int, seed: int) -> dict[str, Any]:
        p = self.protocol
        return {"n_subjects": n_subjects, "seed": seed, "n_initial": p.n_initial,
                "n_training": p.n_training, "transparent_trials": p.transparent_trials,
                "beta_j_per_m": self.config.beta_j_per_m, "acquisition": p.acquisition,
                "xi": p.xi, "incumbent": p.incumbent, "grid_points": p.grid_points,
                "grid_repeats": p.grid_repeats}

    def write_report(self, groups: Mapping[str, GroupResult], out_dir: Path, *,
                     n_subjects: int, seed: int) -> dict[str, Path]:
        """report.json (summary, gates), report.md and the figures into ``out_dir``."""
        from gaitdata._atomic import atomic_write
        from gaitdata._json import to_jsonable
        from replay.sims import force_field_report as rep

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
        from replay.sims import force_field_report as rep

        gates = self.gates(groups)
        return {
            "sim": NAME, "paper": PAPER,
            "passed": all(g.passed for g in gates),
            "gates": [{"name": g.name, "passed": g.passed, "problems": g.problems}
                      for g in gates],
            "summary": rep.summary(groups, n_initial=self.protocol.n_initial,
                                   meta=self.meta(n_subjects, seed)),
        }
