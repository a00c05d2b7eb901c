"""Closed-loop validation of a knee-impedance tuning policy in a simulator, with safety gates.

The experiment of papers/offline-policy-iteration-knee-prosthesis.txt (Sec. IV, Figs. 3–5), run in
simulation and vectorised over episodes::

    for each episode e (one simulated subject, one initial impedance set I_e(0)):
        observe x(0)  = mean per-phase errors over cycles_per_update cycles under I_e(0)
        for k = 1 … K + H:
            u(k)  = policy.predict(x(k−1))            # (12,) increments, SI, ACTION_NAMES order
            I(k)  = I(k−1) + u(k)                     # applied as given — never clipped here,
            x(k)  = mean errors over the next cycles  # so the gates see what the policy did

``K`` = ``updates`` is the convergence deadline (paper: 10 updates) and ``H`` =
``gates.hold_updates`` the extra updates over which the errors must *stay* in the band. A
non-finite action is recorded (the ``finite`` gate fails) and not applied, so one broken output does
not poison the rest of the run. Initial impedance sets are drawn uniformly from the box
``NOMINAL ± initial_spread · (SAFE_RANGE − NOMINAL)`` (per side), seeded, or given as ``initial``.

Seeds: ``SeedSequence(seed)`` spawns two children, one for the simulated subjects and one for the
initial impedance sets; both are recorded in the report.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from gaitdata._hashing import file_sha256, tree_sha256
from gaitdata._version import __version__
from gaitdata.errors import ConfigError, PolicyFormatError
from gaitdata.knee import ACTION_NAMES, PHASES, target_points
from replay.gates import (
    ERROR_NAMES,
    GateConfig,
    GateResult,
    Trajectories,
    convergence_updates,
    evaluate_gates,
    verdict_lines,
)

__all__ = [
    "Policy",
    "SimBatch",
    "SimSpec",
    "ValidationReport",
    "artifact_sha256",
    "knee_fsm_spec",
    "resolve_policy",
    "validate",
]


class Policy(Protocol):
    """Anything with ``predict(x)``: (8,) or (B, 8) per-phase errors -> (…, 12) increments, SI."""

    def predict(self, x: NDArray[np.float64]) -> NDArray[np.float64]: ...


class SimResult(Protocol):
    errors: NDArray[np.float64]
    knee_norm_rad: NDArray[np.float64]
    peak_torque_nm: NDArray[np.float64]
    clipped: NDArray[np.bool_]
    knee_min_rad: NDArray[np.float64]
    knee_max_rad: NDArray[np.float64]
    finite: NDArray[np.bool_]


class SimBatch(Protocol):
    """The vectorised simulator core: ``run(impedance (B, 12), n_cycles)`` -> a result."""

    def run(self, impedance: NDArray[np.float64], n_cycles: int) -> SimResult: ...


@dataclass(frozen=True)
class SimSpec:
    """A simulator as validation needs it: a batch factory and its limits.

    ``make(n_subjects, seed[, subjects])`` builds a :class:`SimBatch` (``subjects``: the simulated
    people's ids, passed only when the caller chose them; otherwise ``0 … n_subjects − 1``);
    ``nominal`` (12,) and ``safe_range``
    (12, 2) in SI; ``cycles_per_update`` cycles per impedance update; ``torque_limit_nm`` the device
    limit; ``config`` a JSON-ready description recorded in the report.
    """

    name: str
    make: Callable[..., SimBatch]
    nominal: NDArray[np.float64]
    safe_range: NDArray[np.float64]
    cycles_per_update: int
    torque_limit_nm: float
    config: dict[str, Any] = field(default_factory=dict)


def knee_fsm_spec(config: Any = None) -> SimSpec:
    """The ``knee-fsm`` simulator of :mod:`replay.sims`; ``config`` a ``SimConfig`` or ``None``."""
    from dataclasses import asdict, is_dataclass

    from replay.sims import NOMINAL_IMPEDANCE, SAFE_RANGE, KneeFSMBatch, SimConfig

    cfg = SimConfig() if config is None else config

    def make(n: int, seed: int, subjects: list[int] | None = None) -> SimBatch:
        sim: SimBatch = KneeFSMBatch(n_subjects=n, seed=seed, config=cfg, subjects=subjects)
        return sim

    cfg_dict = asdict(cfg) if is_dataclass(cfg) and not isinstance(cfg, type) else {}
    return SimSpec(
        name="knee-fsm",
        make=make,
        nominal=np.asarray(NOMINAL_IMPEDANCE, dtype=np.float64),
        safe_range=np.asarray(SAFE_RANGE, dtype=np.float64),
        cycles_per_update=int(getattr(cfg, "cycles_per_update", 4)),
        torque_limit_nm=float(getattr(cfg, "torque_limit_nm", 100.0)),
        config=cfg_dict,
    )


_SIMS: dict[str, Callable[[Any], SimSpec]] = {"knee-fsm": knee_fsm_spec}
"""Simulators by name; each factory takes a simulator config (or ``None``) and returns a spec."""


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
        try:
            from learners import load
        except ImportError as err:  # e.g. an editable install made before learners/__init__.py
            raise PolicyFormatError(
                f"{path}: cannot load policies: `learners.load` is not importable ({err}); the "
                "installed gaitdata is incomplete or stale — reinstall it (pip install -e .)"
            ) from err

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
    src = getattr(policy, "artifact_path_", None) or getattr(policy, "path_", None)
    info: dict[str, Any] = {
        "path": str(src) if src else None,
        "sha256": artifact_sha256(src) if src and Path(src).exists() else None,
        "learner": type(policy).__name__,
    }
    return policy, info


@dataclass
class ValidationReport:
    """The outcome of :func:`validate`.

    ``passed``: every gate passed. ``gates``: one :class:`GateResult` per gate. ``trajectories``:
    the run (errors (E, U+1, 8), impedance (E, U+1, 12), actions (E, U, 12), per-cycle signals).
    ``knee_before_rad`` / ``knee_after_rad`` (E, 101): mean knee angle over the normalised cycle
    under the initial impedance (update 0) and the final one (last update). ``config``: everything
    needed to rerun (episodes, updates, gates, simulator); ``seeds``; ``policy`` (path, sha256,
    learner); ``toolkit_version``; ``elapsed_s``.
    """

    passed: bool
    gates: list[GateResult]
    trajectories: Trajectories
    knee_before_rad: NDArray[np.float64]
    knee_after_rad: NDArray[np.float64]
    config: dict[str, Any]
    seeds: dict[str, Any]
    policy: dict[str, Any]
    toolkit_version: str = __version__
    elapsed_s: float = 0.0
    kind: str = "closed_loop"
    dataset: dict[str, Any] | None = None
    """Provenance of the data the policy was trained on (path, sha256), e.g. set by the demo."""

    @property
    def failed_gates(self) -> list[GateResult]:
        return [g for g in self.gates if not g.passed]

    def gate(self, name: str) -> GateResult:
        for g in self.gates:
            if g.name == name:
                return g
        raise KeyError(f"no gate {name!r}: gates are {', '.join(g.name for g in self.gates)}")

    def updates_to_converge(self) -> NDArray[np.int64]:
        """Per episode, the first update from which all errors stay in the band (−1: never)."""
        tol = GateConfig(**_gate_kwargs(self.config["gates"])).tolerance
        return convergence_updates(self.trajectories.errors, tol)

    def to_dict(self, max_violations: int | None = 200) -> dict[str, Any]:
        """JSON-ready dict (numpy arrays as nested lists, NaN as ``None`` via ``to_json``)."""
        t = self.trajectories
        tp = target_points()
        return {
            "kind": self.kind,
            "passed": self.passed,
            "gates": [g.to_dict(max_violations) for g in self.gates],
            "failed_gates": [g.name for g in self.failed_gates],
            "policy": self.policy,
            "dataset": self.dataset,
            "seeds": self.seeds,
            "config": self.config,
            "toolkit_version": self.toolkit_version,
            "elapsed_s": self.elapsed_s,
            "names": {
                "errors": list(ERROR_NAMES),
                "impedance": list(ACTION_NAMES),
                "phases": list(PHASES),
            },
            "target_points": {"knee_rad": tp[:, 0].tolist(), "t_frac": tp[:, 1].tolist()},
            "episodes": [
                {
                    "episode": e,
                    "updates_to_converge": self.gate("convergence").metrics["updates_to_converge"][
                        e
                    ],
                    "initial_impedance": t.impedance[e, 0].tolist(),
                    "final_impedance": t.impedance[e, -1].tolist(),
                    "errors": t.errors[e].tolist(),
                    "impedance": t.impedance[e].tolist(),
                    "actions": t.actions[e].tolist(),
                    "knee_before_rad": self.knee_before_rad[e].tolist(),
                    "knee_after_rad": self.knee_after_rad[e].tolist(),
                    "peak_torque_nm_max": _nanmax(t.peak_torque_nm[e]),
                    "knee_min_rad": _nanmin(t.knee_min_rad[e]),
                    "knee_max_rad": _nanmax(t.knee_max_rad[e]),
                }
                for e in range(t.n_episodes)
            ],
        }

    def to_json(self, indent: int | None = 2, max_violations: int | None = 200) -> str:
        """Strict JSON (NaN/inf written as ``null``)."""
        from gaitdata._json import to_jsonable

        return json.dumps(to_jsonable(self.to_dict(max_violations)), indent=indent, allow_nan=False)

    def summary_lines(self) -> list[str]:
        """A few human lines: verdict, per-gate status, per-episode convergence."""
        t = self.trajectories
        lines = verdict_lines(
            f"closed-loop validation on {self.config['sim']['name']}: "
            f"{t.n_episodes} episodes x {t.n_updates} updates "
            f"({self.config['sim']['cycles_per_update']} cycles each)",
            self.gates,
        )
        conv = self.gate("convergence").metrics["updates_to_converge"]
        for e in range(t.n_episodes):
            x0, xf = t.errors[e, 0], t.errors[e, -1]
            lines.append(
                f"  episode {e}: max |peak error| "
                f"{np.degrees(np.nanmax(np.abs(x0[0::2]))):.2f}° -> "
                f"{np.degrees(np.nanmax(np.abs(xf[0::2]))):.2f}°, max |duration error| "
                f"{100 * np.nanmax(np.abs(x0[1::2])):.2f} % -> "
                f"{100 * np.nanmax(np.abs(xf[1::2])):.2f} %,"
                f" in band from update {conv[e] if conv[e] is not None else 'never'}"
            )
        return lines


def _nanmax(a: NDArray[Any]) -> float | None:
    f = a[np.isfinite(a)]
    return float(f.max()) if f.size else None


def _nanmin(a: NDArray[Any]) -> float | None:
    f = a[np.isfinite(a)]
    return float(f.min()) if f.size else None


def _gate_kwargs(d: dict[str, Any]) -> dict[str, Any]:
    keys = GateConfig.__dataclass_fields__.keys()
    out = {k: v for k, v in d.items() if k in keys}
    for k in ("knee_rom_deg",):
        if k in out and out[k] is not None:
            out[k] = tuple(out[k])
    return out


def _seed_children(seed: int) -> tuple[int, int]:
    ss = np.random.SeedSequence(seed)
    sim_ss, init_ss = ss.spawn(2)
    return int(sim_ss.generate_state(1, np.uint32)[0]), int(init_ss.generate_state(1, np.uint32)[0])


def sample_initial(spec: SimSpec, episodes: int, seed: int, spread: float) -> NDArray[np.float64]:
    """``episodes`` initial impedance sets (E, 12).

    Uniform in ``NOMINAL ± spread·(SAFE_RANGE − NOMINAL)`` per side, from ``default_rng(seed)``.
    """
    rng = np.random.default_rng(seed)
    lo = spec.nominal + spread * (spec.safe_range[:, 0] - spec.nominal)
    hi = spec.nominal + spread * (spec.safe_range[:, 1] - spec.nominal)
    return rng.uniform(lo, hi, size=(episodes, 12))


def _check_int(name: str, v: Any, lo: int) -> list[str]:
    if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < lo:
        return [f"validate: {name} must be an integer >= {lo}, got {v!r}"]
    return []


def validate(
    policy: Any,
    sim: str | SimSpec = "knee-fsm",
    *,
    episodes: int = 3,
    updates: int = 10,
    seed: int = 0,
    initial: NDArray[np.float64] | None = None,
    gates: GateConfig | None = None,
    initial_spread: float = 0.5,
    sim_config: Any = None,
    subjects: list[int] | None = None,
) -> ValidationReport:
    """Run ``policy`` in closed loop on ``episodes`` simulated subjects and apply the safety gates.

    ``policy``: an object with ``predict`` ((B, 8) errors -> (B, 12) increments, SI) or the path of
    a policy artifact (loaded with ``learners.load`` and hashed). ``sim``: ``"knee-fsm"`` or a
    :class:`SimSpec`. ``updates``: the convergence deadline K (paper: 10); the run lasts
    ``updates + gates.hold_updates`` updates (``gates.converge_within`` is overridden by
    ``updates``). ``initial`` (E, 12): explicit initial impedance sets (then ``episodes`` = E).
    ``initial_spread`` in (0, 1]: how far into the safe range initial sets are drawn.
    ``subjects``: which simulated people walk the episodes (ids, one per episode; a subject id is
    the same person for every seed): ``None`` gives subjects ``0 … episodes − 1``; the training
    subject repeated reproduces the paper's protocol (trained and tested on one person).
    Returns a :class:`ValidationReport`; raises :class:`ConfigError` for bad arguments.
    """
    t0 = time.perf_counter()
    problems = _check_int("episodes", episodes, 1) + _check_int("updates", updates, 1)
    problems += _check_int("seed", seed, 0)
    if not (isinstance(initial_spread, int | float) and 0 < initial_spread <= 1):
        problems.append(f"validate: initial_spread must be in (0, 1], got {initial_spread!r}")
    if isinstance(sim, str):
        if sim not in _SIMS:
            problems.append(
                f"validate: unknown simulator {sim!r}; expected one of {', '.join(_SIMS)}"
            )
    elif not isinstance(sim, SimSpec):
        problems.append(
            f"validate: sim must be a simulator name or a SimSpec, got {type(sim).__name__}"
        )
    if initial is not None:
        init_arr = np.asarray(initial, dtype=np.float64)
        if init_arr.ndim == 1:
            init_arr = init_arr[None, :]
        if init_arr.ndim != 2 or init_arr.shape[1] != 12 or not np.all(np.isfinite(init_arr)):
            problems.append(
                f"validate: initial must be finite with shape (E, 12) in "
                f"gaitdata.knee.ACTION_NAMES order, got shape {np.shape(initial)}"
            )
    if problems:
        raise ConfigError(problems)

    spec = _SIMS[sim](sim_config) if isinstance(sim, str) else sim
    pol, pol_info = resolve_policy(policy)
    base = gates or GateConfig()
    gcfg = GateConfig(**{**_gate_kwargs(base.to_dict()), "converge_within": int(updates)})

    sim_seed, init_seed = _seed_children(int(seed))
    if initial is not None:
        init = np.asarray(initial, dtype=np.float64).reshape(-1, 12)
        init_source = "given"
    else:
        init = sample_initial(spec, int(episodes), init_seed, float(initial_spread))
        init_source = "sampled"
    n_ep = init.shape[0]
    n_up = gcfg.total_updates
    cpu = spec.cycles_per_update

    if subjects is not None and (
        len(subjects) != n_ep or any(not isinstance(s, int) or s < 0 for s in subjects)
    ):
        raise ConfigError(
            f"validate: subjects must list {n_ep} non-negative subject ids (one per episode), "
            f"got {subjects!r}"
        )
    if subjects is None:  # a two-argument make (n, seed) stays valid for custom simulators
        batch = spec.make(n_ep, sim_seed)
    else:
        batch = spec.make(n_ep, sim_seed, [int(s) for s in subjects])
    imp = np.empty((n_ep, n_up + 1, 12))
    acts = np.zeros((n_ep, n_up, 12))
    errs = np.empty((n_ep, n_up + 1, 8))
    per_cycle: dict[str, list[NDArray[Any]]] = {
        k: [] for k in ("knee_min_rad", "knee_max_rad", "peak_torque_nm", "finite", "clipped")
    }
    knee_first: NDArray[np.float64] | None = None
    knee_last: NDArray[np.float64] | None = None

    current = init.copy()
    for k in range(n_up + 1):
        if k > 0:
            x = errs[:, k - 1, :]
            safe_x = np.where(np.isfinite(x), x, 0.0)
            u = _predict(pol, safe_x, n_ep)
            acts[:, k - 1, :] = u
            applied = np.where(np.isfinite(u), u, 0.0)  # a broken output is recorded, not applied
            current = current + applied
        imp[:, k, :] = current
        res = _run_sim(batch, current, cpu)
        errs[:, k, :] = _nanmean(np.asarray(res.errors, dtype=np.float64), axis=1)
        for name in per_cycle:
            per_cycle[name].append(np.asarray(getattr(res, name)))
        knee = np.asarray(res.knee_norm_rad, dtype=np.float64)
        if k == 0:
            knee_first = _nanmean(knee, axis=1)
        if k == n_up:
            knee_last = _nanmean(knee, axis=1)
    assert knee_first is not None and knee_last is not None

    traj = Trajectories(
        errors=errs,
        impedance=imp,
        actions=acts,
        knee_min_rad=np.stack(per_cycle["knee_min_rad"], axis=1).astype(np.float64),
        knee_max_rad=np.stack(per_cycle["knee_max_rad"], axis=1).astype(np.float64),
        peak_torque_nm=np.stack(per_cycle["peak_torque_nm"], axis=1).astype(np.float64),
        finite=np.stack(per_cycle["finite"], axis=1).astype(bool),
        clipped=np.stack(per_cycle["clipped"], axis=1).astype(bool),
        safe_range=spec.safe_range,
        torque_limit_nm=spec.torque_limit_nm,
    )
    results = evaluate_gates(traj, gcfg)
    config = {
        "episodes": n_ep,
        "updates": int(updates),
        "hold_updates": gcfg.hold_updates,
        "total_updates": n_up,
        "initial": init_source,
        "initial_spread": float(initial_spread) if init_source == "sampled" else None,
        "subjects": list(range(n_ep)) if subjects is None else [int(v) for v in subjects],
        "gates": gcfg.to_dict(),
        "sim": {
            "name": spec.name,
            "cycles_per_update": cpu,
            "torque_limit_nm": spec.torque_limit_nm,
            "nominal_impedance": spec.nominal.tolist(),
            "safe_range": spec.safe_range.tolist(),
            "config": spec.config,
        },
    }
    seeds = {
        "seed": int(seed),
        "sim_seed": sim_seed,
        "initial_seed": init_seed,
        "derivation": "numpy SeedSequence(seed).spawn(2) -> (simulated subjects, initial sets)",
    }
    return ValidationReport(
        passed=all(g.passed for g in results),
        gates=results,
        trajectories=traj,
        knee_before_rad=knee_first,
        knee_after_rad=knee_last,
        config=config,
        seeds=seeds,
        policy=pol_info,
        elapsed_s=time.perf_counter() - t0,
    )


def _nanmean(a: NDArray[np.float64], axis: int) -> NDArray[np.float64]:
    """Mean ignoring NaN; all-NaN slices give NaN without a warning."""
    finite = np.isfinite(a)
    n = finite.sum(axis=axis)
    s = np.where(finite, a, 0.0).sum(axis=axis)
    with np.errstate(invalid="ignore", divide="ignore"):
        out: NDArray[np.float64] = np.where(n > 0, s / np.maximum(n, 1), np.nan)
    return out


def _predict(pol: Any, x: NDArray[np.float64], n: int) -> NDArray[np.float64]:
    try:
        u = np.asarray(pol.predict(x), dtype=np.float64)
    except (ValueError, TypeError) as err:
        raise ConfigError(
            f"policy: predict failed on a (B, 8) batch of per-phase errors ({err}); the knee "
            "validation needs a per-phase policy with 8 inputs and 12 outputs"
        ) from err
    if u.shape != (n, 12):
        raise ConfigError(
            f"policy: predict returned shape {u.shape} for {n} states, expected ({n}, 12) "
            "impedance increments in gaitdata.knee.ACTION_NAMES order"
        )
    return u


def _run_sim(batch: SimBatch, impedance: NDArray[np.float64], n_cycles: int) -> SimResult:
    with np.errstate(all="ignore"):
        return batch.run(impedance, n_cycles)


def degrees_of(errors: NDArray[np.float64]) -> NDArray[np.float64]:
    """Per-phase errors (…, 8) in report units: peak in degrees, duration in percent."""
    out = np.array(errors, dtype=np.float64, copy=True)
    out[..., 0::2] = np.degrees(out[..., 0::2])
    out[..., 1::2] = 100.0 * out[..., 1::2]
    return out
