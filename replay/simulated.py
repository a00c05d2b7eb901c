"""Closed-loop validation of a policy in a registered simulator, with safety gates from its spec.

The experiment of papers/offline-policy-iteration-knee-prosthesis.txt (Sec. IV, Figs. 3–5)
generalised to any registered simulator (:mod:`replay.simulators`), vectorised over episodes::

    for each episode e (one simulated subject, one initial setting s_e(0)):
        observe x(0) under s_e(0)
        for k = 1 … K + H:
            u(k) = policy.predict(x(k−1))       # the spec's action, SI
            s(k) = s(k−1) + u(k)  (or u(k))     # applied as given — never clipped here
            x(k) = the state over the next update

``K`` = ``updates`` is the convergence deadline (default: the spec's, the paper's 10) and ``H`` =
``hold_updates`` the updates over which the state must *stay* in the band. Initial settings are
drawn uniformly from ``nominal ± spread · (safe_range − nominal)`` (per side; ``spread`` 1.0 = the
whole safe range), seeded, or given as ``initial``. The gates are those of the spec
(:mod:`replay.gates`) plus the simulator's own.

Seeds: ``SeedSequence(seed)`` spawns two children, one for the simulated subjects and one for the
initial settings; both are recorded in the report.
"""

from __future__ import annotations

import json
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError, PolicyFormatError
from gaitdata.problems import ProblemSpec
from gaitdata.util import VERSION, file_sha256, to_jsonable, tree_sha256
from replay.gates import (
    GateConfig,
    GateResult,
    Trajectories,
    convergence_updates,
    evaluate_gates,
    verdict_lines,
)
from replay.simulator import Simulator

__all__ = [
    "ValidationReport",
    "artifact_sha256",
    "resolve_policy",
    "resolve_simulator",
    "seed_children",
    "validate",
]

Array = NDArray[np.float64]


def artifact_sha256(path: str | Path) -> str:
    """SHA-256 over a policy artifact: every file's relative path and bytes, in sorted order.

    A file artifact hashes its bytes alone. Renaming the directory does not change the hash;
    changing, adding or removing any file does.
    """
    p = Path(path)
    if p.is_file():
        return file_sha256(p)
    if not p.is_dir():
        raise PolicyFormatError(
            f"{p}: no policy artifact here (expected a directory with policy.json)"
        )
    # editor/OS droppings (dot files) do not define the policy
    return tree_sha256(p, lambda rel: not (rel.startswith(".") or "/." in rel))


def resolve_policy(policy: Any) -> tuple[Any, dict[str, Any]]:
    """A policy object and its provenance from an object or an artifact path (``learners.load``)."""
    if isinstance(policy, str | Path):
        path = Path(policy)
        if not path.exists():
            raise PolicyFormatError(
                f"{path}: policy artifact not found; pass the directory `gait fit` wrote"
            )
        from learners import load

        obj = load(path)
        loaded: dict[str, Any] = {
            "path": str(path),
            "sha256": artifact_sha256(path),
            "learner": type(obj).__name__,  # learners.load built the class policy.json names
        }
        return obj, loaded
    if not callable(getattr(policy, "predict", None)):
        raise ConfigError(
            f"policy: {type(policy).__name__} has no predict(x) method; pass a fitted learner or "
            "the path of a policy artifact"
        )
    return policy, {"path": None, "sha256": None, "learner": type(policy).__name__}


def resolve_simulator(sim: str | Simulator, config: Mapping[str, Any] | None = None) -> Simulator:
    """A :class:`Simulator` from a registered name (built with ``config``) or an instance."""
    from replay.simulators import make

    if isinstance(sim, Simulator):
        if config:
            raise ConfigError("validate: sim_config goes with a simulator name, not an instance")
        return sim
    if not isinstance(sim, str):
        raise ConfigError(
            f"validate: sim must be a simulator name or a replay.simulator.Simulator, got "
            f"{type(sim).__name__}"
        )
    return make(sim, config)


def seed_children(seed: int) -> tuple[int, int]:
    """``SeedSequence(seed).spawn(2)`` -> (simulated subjects seed, initial settings seed)."""
    ss = np.random.SeedSequence(seed)
    sim_ss, init_ss = ss.spawn(2)
    return int(sim_ss.generate_state(1, np.uint32)[0]), int(init_ss.generate_state(1, np.uint32)[0])


@dataclass
class ValidationReport:
    """The outcome of :func:`validate`.

    ``passed``: every gate passed. ``gates``: one :class:`GateResult` per gate. ``trajectories``:
    the run (state (E, U+1, n_state), settings (E, U+1, n_settings), actions (E, U, n_action),
    per-cycle signals). ``spec``: the problem as gated (with the user's overrides). ``simulator``:
    the simulator that ran (its report hooks add plots and fields). ``config``: everything needed to
    rerun (episodes, updates, spread, subjects, gates, simulator options); ``seeds``; ``policy``
    (path, sha256, learner); ``toolkit_version``; ``elapsed_s``; ``dataset``: provenance of the
    training data when known (set by the demo). ``confidence`` / ``interval_method``: the level and
    the method (``clopper-pearson`` or ``wilson``) of the pass-rate intervals
    (:meth:`statistics`).
    """

    passed: bool
    gates: list[GateResult]
    trajectories: Trajectories
    spec: ProblemSpec
    simulator: Simulator
    config: dict[str, Any]
    seeds: dict[str, Any]
    policy: dict[str, Any]
    toolkit_version: str = VERSION
    elapsed_s: float = 0.0
    kind: str = "closed_loop"
    dataset: dict[str, Any] | None = None
    confidence: float = 0.95
    interval_method: str = "clopper-pearson"
    _stats: dict[str, Any] | None = field(default=None, init=False, repr=False)

    @property
    def failed_gates(self) -> list[GateResult]:
        return [g for g in self.gates if not g.passed]

    def gate(self, name: str) -> GateResult:
        for g in self.gates:
            if g.name == name:
                return g
        raise KeyError(f"no gate {name!r}: gates are {', '.join(g.name for g in self.gates)}")

    def has_gate(self, name: str) -> bool:
        return any(g.name == name for g in self.gates)

    def episode_passed(self) -> list[bool]:
        """Per episode: no gate has a violation in it."""
        bad = set().union(*(g.failed_episodes() for g in self.gates)) if self.gates else set()
        return [e not in bad for e in range(self.trajectories.n_episodes)]

    def updates_to_converge(self) -> NDArray[np.int64]:
        """Per episode, the first update from which every state stays in the band (−1: never)."""
        if self.spec.tolerance is None:
            return np.full(self.trajectories.n_episodes, -1, dtype=np.int64)
        return convergence_updates(self.trajectories.state, np.asarray(self.spec.tolerance))

    def statistics(self) -> dict[str, Any]:
        """Pass rates with intervals, bootstrap intervals of the per-episode metrics and the
        requirement trace (:func:`replay.validation.report_statistics`; computed once)."""
        if self._stats is None:
            from replay.validation import report_statistics

            self._stats = report_statistics(self, self.confidence, self.interval_method)
        return self._stats

    def summary(self) -> dict[str, Any] | None:
        """The simulator's ``summary`` object for scripts (``None`` when it has none)."""
        return self.simulator.summary(self)

    def to_dict(self, max_violations: int | None = 200) -> dict[str, Any]:
        """JSON-ready dict (numpy arrays as nested lists; ``to_json`` writes NaN as ``null``)."""
        t = self.trajectories
        spec = self.spec
        conv = self.updates_to_converge()
        ok = self.episode_passed()
        subjects = self.config.get("subjects") or list(range(t.n_episodes))
        episodes = []
        for e in range(t.n_episodes):
            failed = [g.name for g in self.gates if e in g.failed_episodes()]
            ep: dict[str, Any] = {
                "episode": e,
                "subject": subjects[e] if e < len(subjects) else None,
                "passed": ok[e],
                "failed_gates": failed,
                "updates_to_converge": int(conv[e]) if conv[e] >= 0 else None,
                "initial_settings": t.settings[e, 0].tolist(),
                "final_settings": t.settings[e, -1].tolist(),
                "initial_state": t.state[e, 0].tolist(),
                "final_state": t.state[e, -1].tolist(),
                "state": t.state[e].tolist(),
                "settings": t.settings[e].tolist(),
                "actions": t.actions[e].tolist(),
            }
            ep.update(self.simulator.episode_fields(self, e))
            episodes.append(ep)
        extras = self.simulator.extras(self)
        return {
            "kind": self.kind,
            "passed": self.passed,
            "gates": [g.to_dict(max_violations) for g in self.gates],
            "failed_gates": [g.name for g in self.failed_gates],
            "episodes_passed": int(sum(ok)),
            "policy": self.policy,
            "dataset": self.dataset,
            "seeds": self.seeds,
            "config": self.config,
            "toolkit_version": self.toolkit_version,
            "elapsed_s": self.elapsed_s,
            "problem": spec.to_dict(),
            "names": {
                "state": spec.state_names,
                "settings": spec.setting_names,
                "action": spec.action_names,
                "phases": list(spec.phases),
            },
            "summary": self.summary(),
            **self.statistics(),
            **({} if extras is None else {"extras": extras}),
            "episodes": episodes,
        }

    def to_json(self, indent: int | None = 2, max_violations: int | None = 200) -> str:
        """Strict JSON (NaN/inf written as ``null``)."""
        return json.dumps(to_jsonable(self.to_dict(max_violations)), indent=indent, allow_nan=False)

    def summary_lines(self) -> list[str]:
        """A few human lines: verdict, per-gate status, per-episode state before -> after."""
        t = self.trajectories
        cfg = self.config
        lines = verdict_lines(
            f"closed-loop validation on {cfg['sim']['name']}: "
            f"{t.n_episodes} episodes x {t.n_updates} updates "
            f"({cfg['sim']['cycles_per_update']} cycles each)",
            self.gates,
        )
        overall = self.statistics()["pass_rates"]["overall"]
        iv = overall["interval"]
        lines.append(
            f"  pass rate {overall['passed']}/{overall['episodes']} = {overall['rate']:.3f}, "
            f"{100 * iv['confidence']:g} % interval [{iv['low']:.3f}, {iv['high']:.3f}] "
            f"({iv['method']})"
        )
        conv = self.updates_to_converge()
        ok = self.episode_passed()
        rows = list(dict.fromkeys(d.base for d in self.spec.state))
        for e in range(t.n_episodes):
            parts = []
            for base in rows:
                js = [j for j, d in enumerate(self.spec.state) if d.base == base]
                d = self.spec.state[js[0]]
                x0 = _nanmax_abs(t.state[e, 0, js]) * d.display_scale
                xf = _nanmax_abs(t.state[e, -1, js]) * d.display_scale
                unit = d.shown_unit
                sep = "" if unit == "°" else " "
                unit_txt = "" if unit == "1" else f"{sep}{unit}"
                parts.append(f"max |{d.title}| {x0:.2f}{unit_txt} -> {xf:.2f}{unit_txt}")
            band = (
                f", in band from update {conv[e] if conv[e] >= 0 else 'never'}"
                if self.spec.tolerance is not None
                else ""
            )
            lines.append(f"  episode {e}: {', '.join(parts)}{band}{'' if ok[e] else ' (FAILED)'}")
        lines += self.simulator.summary_lines(self)
        return lines


def _nanmax_abs(a: Array) -> float:
    f = np.abs(a[np.isfinite(a)])
    return float(f.max()) if f.size else float("nan")


def _check_int(name: str, v: Any, lo: int) -> list[str]:
    if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < lo:
        return [f"validate: {name} must be an integer >= {lo}, got {v!r}"]
    return []


def validate(
    policy: Any,
    sim: str | Simulator,
    *,
    episodes: int = 3,
    updates: int | None = None,
    hold_updates: int | None = None,
    seed: int = 0,
    initial: Array | None = None,
    gates: GateConfig | None = None,
    spread: float = 0.5,
    sim_config: Mapping[str, Any] | None = None,
    subjects: Sequence[int] | None = None,
    cluster: str | Any | None = None,
    progress: bool = False,
) -> ValidationReport:
    """Run ``policy`` in closed loop on ``episodes`` simulated subjects and apply the safety gates.

    ``policy``: an object with ``predict`` ((E, n_state) -> (E, n_action), SI) or the path of a
    policy artifact (loaded with ``learners.load`` and hashed). ``sim``: a registered simulator's
    name (built with ``sim_config``, its options) or a :class:`~replay.simulator.Simulator`.
    ``updates``: the convergence deadline K (default: the problem's; the paper's 10);
    ``hold_updates``: updates after it the state must stay in the band (default: the problem's);
    the run lasts K + H updates. ``gates``: overrides of the problem's limits. ``initial``
    (E, n_settings): explicit initial settings (then ``episodes`` = E). ``spread`` in (0, 1]: the
    fraction of the safe range initial settings are drawn from (1.0 = the whole range).
    ``subjects``: which simulated people walk the episodes (ids, one per episode; an id is the
    same person for every seed): ``None`` gives subjects ``0 … episodes − 1``; the training subject
    repeated reproduces the paper's protocol (trained and tested on one person).
    ``cluster``: ``"local:N"``, ``"tcp://HOST:PORT"`` or a ``distributed.Client``: run the
    episodes in chunks on that dask cluster (:mod:`replay.sweep`; the same report, bit-identical
    trajectories); ``progress``: a progress bar of episodes (and the dashboard address) there.
    Returns a :class:`ValidationReport`; raises :class:`ConfigError` for bad arguments.
    """
    t0 = time.perf_counter()
    problems = _check_int("episodes", episodes, 1) + _check_int("seed", seed, 0)
    if updates is not None:
        problems += _check_int("updates", updates, 1)
    if hold_updates is not None:
        problems += _check_int("hold_updates", hold_updates, 0)
    if isinstance(spread, bool) or not (isinstance(spread, int | float) and 0 < spread <= 1):
        problems.append(f"validate: spread must be in (0, 1], got {spread!r}")
    if problems:
        raise ConfigError(problems)
    simulator = resolve_simulator(sim, sim_config)
    base = gates or GateConfig()
    spec = base.apply(simulator.spec).with_deadline(updates, hold_updates)
    if initial is not None:
        init_arr = np.asarray(initial, dtype=np.float64)
        if init_arr.ndim == 1:
            init_arr = init_arr[None, :]
        if (
            init_arr.ndim != 2
            or init_arr.shape[1] != spec.n_settings
            or not np.all(np.isfinite(init_arr))
        ):
            raise ConfigError(
                f"validate: initial must be finite with shape (E, {spec.n_settings}) in the order "
                f"of the problem's settings ({', '.join(spec.setting_names[:3])}, …), got shape "
                f"{np.shape(initial)}"
            )
    pol, pol_info = resolve_policy(policy)
    sim_seed, init_seed = seed_children(int(seed))
    if initial is not None:
        init = np.asarray(initial, dtype=np.float64).reshape(-1, spec.n_settings)
        init_source = "given"
    elif spec.safe_range is not None:
        init = spec.initial_settings(int(episodes), np.random.default_rng(init_seed), float(spread))
        init_source = "sampled"
    else:
        init = np.tile(
            spec.nominal if spec.nominal is not None else np.zeros(spec.n_settings),
            (int(episodes), 1),
        )
        init_source = "nominal"
    n_ep = init.shape[0]
    if subjects is not None and (
        len(subjects) != n_ep
        or any(
            isinstance(s, bool) or not isinstance(s, int | np.integer) or s < 0 for s in subjects
        )
    ):
        raise ConfigError(
            f"validate: subjects must list {n_ep} non-negative subject ids (one per episode), "
            f"got {list(subjects)!r}"
        )
    n_up = spec.converge_within + spec.hold_updates
    sim_gates = simulator.gates(dict(base.sim))
    chosen = None if subjects is None else [int(s) for s in subjects]
    if cluster is None:
        traj = simulator.rollout(
            pol, initial=init, n_updates=n_up, seed=sim_seed, subjects=chosen, spec=spec
        )
    else:
        from replay.sweep import rollout_on_cluster

        by_name = isinstance(sim, str)
        traj = rollout_on_cluster(
            cluster,
            policy if isinstance(policy, str | Path) else pol,
            sim if by_name else simulator,
            sim_config if by_name else None,
            resolved_policy=pol,
            initial=init,
            n_updates=n_up,
            seed=sim_seed,
            subjects=chosen,
            spec=spec,
            progress=progress,
        )
    results = evaluate_gates(traj, spec, sim_gates)
    config = {
        "episodes": n_ep,
        "updates": spec.converge_within,
        "hold_updates": spec.hold_updates,
        "total_updates": n_up,
        "initial": init_source,
        "spread": float(spread) if init_source == "sampled" else None,
        "subjects": list(range(n_ep)) if subjects is None else [int(v) for v in subjects],
        "gates": base.to_dict(),
        "sim": {
            "name": simulator.name,
            "cycles_per_update": simulator.cycles_per_update,
            "config": to_jsonable(simulator.config),
        },
    }
    seeds = {
        "seed": int(seed),
        "sim_seed": sim_seed,
        "initial_seed": init_seed,
        "derivation": "numpy SeedSequence(seed).spawn(2) -> (simulated subjects, initial settings)",
    }
    return ValidationReport(
        passed=all(g.passed for g in results),
        gates=results,
        trajectories=traj,
        spec=spec,
        simulator=simulator,
        config=config,
        seeds=seeds,
        policy=pol_info,
        elapsed_s=time.perf_counter() - t0,
    )
