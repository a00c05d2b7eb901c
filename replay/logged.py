"""Open-loop replay: a policy's action on every logged state against the action that was logged.

Two ways a policy acts, two modes:

- ``"cycle"`` — a per-update policy of a system that acts once per window of gait cycles (e.g. the
  per-phase knee policy of papers/offline-policy-iteration-knee-prosthesis.txt): the system's hook
  ``<problem>.open_loop_cycles`` — ``(ds, tuples_config) -> OpenLoopCycles``-like object with
  ``x`` (n, dx), ``u`` (n, du), ``action_names``, ``phase_dims`` and ``config`` — segments the
  dataset and returns each window's state and the logged action applied after it.
- ``"frame"`` — a per-frame policy (behaviour cloning, GMR): state = a feature of every frame
  (``observation.state``), logged action = the ``action`` feature of the same frame.

``"auto"`` picks ``"cycle"`` when the dataset's action names are the setting names of the one
registered problem with an ``open_loop_cycles`` hook (and it is the problem given, if one is).

Metrics per action dimension (and per phase: for ``"cycle"`` the dimensions of that phase, for
``"frame"`` the frames in each logged FSM phase when an ``observation.fsm_phase`` feature exists),
with error = predicted − logged: MAE, RMSE, max |error|, bias (mean error), n. Replaying the logged
action gives zero error in every metric (tested as a property).

Gates of the open-loop report: ``finite`` (every predicted action finite) and, when the action
dimensions are a registered problem's actions with per-update bounds, ``action_bounds`` (every
prediction inside them); an open-loop-only problem (no simulator) adds its own
through the hook ``<problem>.open_loop_gates`` (:func:`problem_gates`).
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

from gaitdata.errors import ConfigError
from gaitdata.lerobot import dataset_sha256
from gaitdata.problems import ProblemSpec
from gaitdata.tuples import TuplesConfig
from gaitdata.util import VERSION
from replay.gates import GateResult, Violation, verdict_lines
from replay.simulated import resolve_policy

__all__ = [
    "OpenLoopReport",
    "action_metrics",
    "dataset_sha256",
    "open_loop",
    "open_loop_arrays",
    "problem_for_actions",
    "problem_gates",
    "support_report",
]


def problem_for_actions(names: Sequence[str], hook: str | None = None) -> ProblemSpec | None:
    """The one registered problem whose action names are ``names`` (with ``hook``: whose setting
    names are, among the problems registering ``<problem>.<hook>``), or ``None``."""
    from gaitdata.problems import problem_by_names

    return problem_by_names(list(names), hook=hook, settings=hook is not None)


@dataclass
class OpenLoopReport:
    """What :func:`open_loop` measured.

    ``predicted``/``logged`` (N, m): the policy's actions and the logged ones; ``metrics``: per
    action name {mae, rmse, max_abs_error, bias, n}; ``per_phase``: phase -> name -> metrics;
    ``gates``: ``finite`` and (knee actions) ``action_bounds``; ``dataset``: path and sha256.
    """

    mode: str
    action_names: list[str]
    predicted: NDArray[np.float64]
    logged: NDArray[np.float64]
    metrics: dict[str, dict[str, float]]
    per_phase: dict[str, dict[str, dict[str, float]]]
    gates: list[GateResult]
    dataset: dict[str, Any] = field(default_factory=dict)
    policy: dict[str, Any] = field(default_factory=dict)
    config: dict[str, Any] = field(default_factory=dict)
    toolkit_version: str = VERSION
    elapsed_s: float = 0.0
    kind: str = "open_loop"
    support: dict[str, Any] | None = None
    """Out-of-support states (:func:`support_report`) when the policy records its training range."""

    @property
    def passed(self) -> bool:
        return all(g.passed for g in self.gates)

    @property
    def failed_gates(self) -> list[GateResult]:
        return [g for g in self.gates if not g.passed]

    @property
    def n_samples(self) -> int:
        return int(self.logged.shape[0])

    def to_dict(self, max_violations: int | None = 200) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "passed": self.passed,
            "gates": [g.to_dict(max_violations) for g in self.gates],
            "failed_gates": [g.name for g in self.failed_gates],
            "mode": self.mode,
            "n_samples": self.n_samples,
            "action_names": self.action_names,
            "metrics": self.metrics,
            "per_phase": self.per_phase,
            "policy": self.policy,
            "dataset": self.dataset,
            "seeds": None,
            "config": self.config,
            "toolkit_version": self.toolkit_version,
            "elapsed_s": self.elapsed_s,
            "support": self.support,
        }

    def to_json(self, indent: int | None = 2, max_violations: int | None = 200) -> str:
        from gaitdata.util import to_jsonable

        return json.dumps(to_jsonable(self.to_dict(max_violations)), indent=indent, allow_nan=False)

    def summary_lines(self) -> list[str]:
        lines = verdict_lines(
            f"open-loop replay ({self.mode} mode) on {self.dataset.get('path', 'arrays')}: "
            f"{self.n_samples} samples x {len(self.action_names)} actions",
            self.gates,
        )
        width = max((len(n) for n in self.action_names), default=6)
        lines.append(
            f"  {'action':<{width}}  {'MAE':>11} {'RMSE':>11} {'max|err|':>11} {'bias':>11}"
        )
        for name in self.action_names:
            m = self.metrics[name]
            lines.append(
                f"  {name:<{width}}  {m['mae']:>11.4g} {m['rmse']:>11.4g} "
                f"{m['max_abs_error']:>11.4g} {m['bias']:>+11.4g}"
            )
        if self.per_phase and self.mode == "frame":
            lines.append("  per gait phase (MAE):")
            for p, by_name in self.per_phase.items():
                text = ", ".join(f"{n} {m['mae']:.4g}" for n, m in by_name.items())
                lines.append(f"    {p}: {text} (n={next(iter(by_name.values()))['n']})")
        if self.support is not None:
            s = self.support
            lines.append(
                f"  out-of-support states: {s['n_out']} of {s['n']} ({100 * s['fraction']:.2f} %) "
                "outside the training range of at least one input"
            )
            for n, k in s["per_dimension"].items():
                if k:
                    lines.append(f"    {n}: {k}")
        return lines


def action_metrics(pred: NDArray[np.float64], logged: NDArray[np.float64]) -> dict[str, float]:
    """MAE, RMSE, max |error|, bias and n of ``pred − logged`` (both (N,)), over finite rows."""
    err = pred - logged
    err = err[np.isfinite(err)]
    if err.size == 0:
        nan = float("nan")
        return {"mae": nan, "rmse": nan, "max_abs_error": nan, "bias": nan, "n": 0}
    return {
        "mae": float(np.mean(np.abs(err))),
        "rmse": float(np.sqrt(np.mean(err**2))),
        "max_abs_error": float(np.max(np.abs(err))),
        "bias": float(np.mean(err)),
        "n": int(err.size),
    }


def _predict_all(policy: Any, x: NDArray[np.float64], m: int) -> NDArray[np.float64]:
    try:
        u = np.asarray(policy.predict(x), dtype=np.float64)
    except (ValueError, TypeError) as err:
        raise ConfigError(
            f"policy: predict failed on the {x.shape} logged states ({err}); does the policy take "
            "this dataset's state?"
        ) from err
    if u.ndim == 1 and m == 1:
        u = u[:, None]
    if u.shape != (x.shape[0], m):
        raise ConfigError(
            f"policy: predict returned shape {u.shape} for {x.shape[0]} states, expected "
            f"({x.shape[0]}, {m}) to compare with the logged action"
        )
    return u


def open_loop_arrays(
    policy: Any,
    x: NDArray[np.float64],
    u_logged: NDArray[np.float64],
    action_names: Sequence[str],
    *,
    phase: NDArray[Any] | None = None,
    phase_dims: Mapping[str, Sequence[int]] | None = None,
    mode: str = "frame",
    spec: ProblemSpec | None = None,
) -> OpenLoopReport:
    """Compare ``policy.predict(x)`` (N, m) with ``u_logged`` (N, m), dimension by dimension.

    ``phase`` (N,) labels rows (per-phase metrics over rows); ``phase_dims`` maps a phase to the
    action dimensions it owns (per-phase metrics over those dimensions, the per-phase knee policy).
    ``spec``: the problem whose per-update action bounds are gated (default: the one registered
    problem whose action names are ``action_names``, :func:`problem_for_actions`; none otherwise).
    """
    t0 = time.perf_counter()
    x = np.asarray(x, dtype=np.float64)
    u = np.asarray(u_logged, dtype=np.float64)
    if u.ndim == 1:
        u = u[:, None]
    if x.shape[0] != u.shape[0] or u.shape[1] != len(action_names):
        raise ConfigError(
            f"open_loop: {x.shape[0]} states, logged actions of shape {u.shape} and "
            f"{len(action_names)} action names do not match"
        )
    pred = _predict_all(policy, x, u.shape[1])
    names = list(action_names)
    metrics = {n: action_metrics(pred[:, j], u[:, j]) for j, n in enumerate(names)}
    per_phase: dict[str, dict[str, dict[str, float]]] = {}
    if phase_dims is not None:
        for p, dims in phase_dims.items():
            per_phase[p] = {names[j]: metrics[names[j]] for j in dims}
    elif phase is not None:
        labels = np.asarray(phase)
        for p in dict.fromkeys(labels.tolist()):
            rows = labels == p
            per_phase[str(p)] = {
                n: action_metrics(pred[rows, j], u[rows, j]) for j, n in enumerate(names)
            }
    gates = [_gate_finite(pred, names)]
    if spec is None:
        spec = problem_for_actions(names)
    if spec is not None and spec.action_bounds is not None and names == spec.action_names:
        gates.append(_gate_bounds(pred, spec))
    gates.extend(problem_gates(spec, pred, u, names))
    return OpenLoopReport(
        mode=mode,
        action_names=names,
        predicted=pred,
        logged=u,
        metrics=metrics,
        per_phase=per_phase,
        gates=gates,
        elapsed_s=time.perf_counter() - t0,
    )


def _policy_columns(pol: Any, x: NDArray[np.float64], names: Any,
                    state: str) -> tuple[NDArray[np.float64], list[int] | None]:
    """The columns of ``x`` the policy takes, by its input names (``x_names_``), when it names
    them and they are a selection of the state feature's dimension names."""
    want = getattr(pol, "x_names_", None)
    if not isinstance(want, list) or not isinstance(names, list) or want == names:
        return x, None
    prefix = state + "."  # frames selected by feature name carry it: observation.state.q_rad
    want = [n[len(prefix):] if n.startswith(prefix) and n[len(prefix):] in names else n
            for n in want]
    if want == names:
        return x, None
    missing = [n for n in want if n not in names]
    if missing:
        raise ConfigError(
            f"open_loop: the policy takes {', '.join(missing)}, which the dataset's {state!r} "
            f"does not have (it has {', '.join(names)})"
        )
    picked = [names.index(n) for n in want]
    return x[:, picked], picked


def support_report(pol: Any, x: NDArray[np.float64], pred: NDArray[np.float64],
                   logged: NDArray[np.float64], names: Sequence[str]) -> dict[str, Any] | None:
    """Frames whose input lies outside the policy's training range (``support_``: (lo, hi) per
    input): count, fraction, per input dimension, and the action metrics inside vs outside."""
    support = getattr(pol, "support_", None)
    if support is None:
        return None
    lo, hi = (np.asarray(a, dtype=np.float64) for a in support)
    out_dim = (x < lo) | (x > hi)
    out = out_dim.any(axis=1)
    in_names = getattr(pol, "x_names_", None) or [f"x{j}" for j in range(x.shape[1])]
    return {
        "n": int(x.shape[0]),
        "n_out": int(out.sum()),
        "fraction": float(out.mean()) if x.shape[0] else 0.0,
        "per_dimension": {str(n): int(k) for n, k in zip(in_names, out_dim.sum(axis=0),
                                                         strict=True)},
        "out_rows": np.flatnonzero(out)[:1000].tolist(),
        "metrics_inside": {n: action_metrics(pred[~out, j], logged[~out, j])
                           for j, n in enumerate(names)},
        "metrics_outside": {n: action_metrics(pred[out, j], logged[out, j])
                            for j, n in enumerate(names)},
    }


def problem_gates(spec: ProblemSpec | None, pred: NDArray[np.float64],
                  logged: NDArray[np.float64], names: list[str]) -> list[GateResult]:
    """The gates an open-loop-only problem declares on held-out data: its hook
    ``<problem>.open_loop_gates`` — ``(spec, predicted (N, m), logged (N, m), action names) ->
    list[GateResult]`` (e.g. a prediction-error and a range gate) — when ``spec`` registers one
    and ``names`` are its actions; none otherwise."""
    if spec is None or names != spec.action_names:
        return []
    from gaitdata import registry

    hook = registry.hook(spec.name, "open_loop_gates")
    return [] if hook is None else list(hook(spec, pred, logged, names))


def _gate_finite(pred: NDArray[np.float64], names: list[str]) -> GateResult:
    viol = [
        Violation(
            "finite",
            -1,
            int(i),
            names[j],
            float(pred[i, j]),
            0.0,
            f"sample {i}: the policy returned {pred[i, j]} for {names[j]}",
        )
        for i, j in np.argwhere(~np.isfinite(pred))
    ]
    return GateResult(
        "finite", not viol, "every predicted action finite", viol, {"non_finite": len(viol)}
    )


def _gate_bounds(pred: NDArray[np.float64], spec: ProblemSpec) -> GateResult:
    assert spec.action_bounds is not None
    box = np.asarray(spec.action_bounds, dtype=np.float64)
    names = spec.action_names
    lo, hi = box[:, 0], box[:, 1]
    tol = 1e-9 * np.abs(box).max(axis=1)
    viol = []
    for i, j in np.argwhere((pred < lo - tol) | (pred > hi + tol)):
        v = float(pred[i, j])
        lim = float(lo[j] if v < lo[j] else hi[j])
        viol.append(
            Violation(
                "action_bounds",
                -1,
                int(i),
                names[j],
                v,
                lim,
                f"sample {i}: {names[j]} = {v:.6g} outside the per-update "
                f"bound {lim:.6g}",
            )
        )
    return GateResult(
        "action_bounds",
        not viol,
        "every predicted increment inside the per-update bounds (Table I)",
        viol,
        {"n_outside": len(viol)},
    )


def _tuples_config(cfg: Any) -> TuplesConfig | None:
    """A :class:`TuplesConfig` from a dict, a TOML path or itself; ``None`` (the system's own)."""
    if cfg is None:
        return None
    if isinstance(cfg, str | Path):
        return TuplesConfig.from_toml(Path(cfg))
    if isinstance(cfg, dict):
        return TuplesConfig.from_dict(cfg)
    if isinstance(cfg, TuplesConfig):
        return cfg
    raise ConfigError(
        f"open_loop: tuples_config must be a TuplesConfig, a dict or a TOML path, got "
        f"{type(cfg).__name__}"
    )


def _open_dataset(dataset: Any) -> tuple[Any, dict[str, Any]]:
    from gaitdata.lerobot import Dataset

    if isinstance(dataset, str | Path):
        root = Path(dataset)
        ds = Dataset.open(root)
    else:
        ds = dataset
        root = Path(ds.root)
    info = {
        "path": str(root),
        "sha256": dataset_sha256(root) if root.is_dir() else None,
        "episodes": int(ds.num_episodes),
        "frames": int(ds.num_frames),
        "fps": ds.fps,
    }
    return ds, info


def _cycle_problem(ds: Any, action: str, problem: str | None, mode: str) -> str | None:
    """The problem whose ``open_loop_cycles`` hook replays ``ds`` per update: for ``mode`` "cycle"
    ``problem`` when it has the hook; for "auto" the problem (given, else any registered one)
    with the hook whose setting names are the action feature's dimension names."""
    from gaitdata import registry

    if mode == "cycle" and problem is not None:
        return problem if registry.hook(problem, "open_loop_cycles") is not None else None
    ft = ds.features.get(action)
    names = list(ft.get("names") or []) if ft is not None else []
    spec = problem_for_actions(names, hook="open_loop_cycles") if names else None
    if spec is None or (problem is not None and spec.name != problem):
        return None
    return spec.name


def open_loop(
    policy: Any,
    dataset: Any,
    *,
    mode: str = "auto",
    tuples_config: Any = None,
    state: str = "observation.state",
    action: str = "action",
    episodes: Sequence[int] | None = None,
    problem: str | None = None,
) -> OpenLoopReport:
    """Replay ``policy`` on every logged state of ``dataset`` (a path or an open Dataset).

    ``mode``: ``"cycle"`` (per-phase knee policy on per-update tuples), ``"frame"`` (per-frame
    policy on ``state`` vs ``action``) or ``"auto"``. ``tuples_config``: for ``"cycle"``, a
    ``gaitdata.tuples.TuplesConfig``, a dict of its keys or a TOML path (default: the system's
    own, physical units). ``episodes``: restrict frame mode to these episodes. ``problem``: the
    registered problem whose hook ``open_loop_cycles`` builds the windows of ``"cycle"`` mode (and
    whose phases name the logged FSM codes in ``"frame"`` mode); default: found from the action
    names (see the module docstring).
    """
    t0 = time.perf_counter()
    if mode not in ("auto", "cycle", "frame"):
        raise ConfigError(f"open_loop: mode must be auto, cycle or frame, got {mode!r}")
    pol, pol_info = resolve_policy(policy)
    ds, ds_info = _open_dataset(dataset)
    if action not in ds.features:
        raise ConfigError(
            f"open_loop: dataset {ds_info['path']} has no feature {action!r}; features are "
            + ", ".join(sorted(ds.features))
        )
    cycle_problem = _cycle_problem(ds, action, problem, mode)
    if mode == "auto":
        mode = "cycle" if cycle_problem is not None else "frame"
    config: dict[str, Any] = {"mode": mode, "state": state, "action": action}
    if mode == "cycle":
        from gaitdata import registry
        from gaitdata.problems import get_problem

        if cycle_problem is None:
            raise ConfigError(
                f"open_loop: mode 'cycle' needs a problem with an open_loop_cycles hook "
                f"(problem={problem!r}); give problem=NAME or use mode 'frame'"
            )
        windows = registry.hook(cycle_problem, "open_loop_cycles")(
            ds, _tuples_config(tuples_config)
        )
        rep = open_loop_arrays(
            pol,
            windows.x,
            windows.u,
            list(windows.action_names),
            mode="cycle",
            phase_dims=windows.phase_dims,
            spec=get_problem(cycle_problem),
        )
        config.update(windows.config)
    else:
        if state not in ds.features:
            raise ConfigError(
                f"open_loop: dataset {ds_info['path']} has no feature {state!r}; features are "
                + ", ".join(sorted(ds.features))
            )
        eps = None if episodes is None else list(episodes)
        x = np.asarray(ds.to_numpy(state, episodes=eps), dtype=np.float64)
        if x.ndim == 1:
            x = x[:, None]
        x, picked = _policy_columns(pol, x, ds.features[state].get("names"), state)
        if picked is not None:
            config["state_dims"] = picked
        u = np.asarray(ds.to_numpy(action, episodes=eps), dtype=np.float64)
        if u.ndim == 1:
            u = u[:, None]
        names = list(
            ds.features[action].get("names") or [f"{action}[{j}]" for j in range(u.shape[1])]
        )
        phase = None
        if "observation.fsm_phase" in ds.features:
            codes = np.asarray(ds.to_numpy("observation.fsm_phase", episodes=eps)).reshape(-1)
            labels = ds.features["observation.fsm_phase"].get("labels")
            if not isinstance(labels, list) and problem is not None:
                from gaitdata.problems import get_problem

                labels = list(get_problem(problem).phases) or None
            inv = dict(enumerate(labels)) if isinstance(labels, list) else {}
            phase = np.asarray([inv.get(int(c), str(int(c))) for c in codes])
        rep = open_loop_arrays(pol, x, u, names, phase=phase, mode="frame")
        rep.support = support_report(pol, x, rep.predicted, rep.logged, names)
    rep.dataset = ds_info
    rep.policy = pol_info
    rep.config = config
    rep.elapsed_s = time.perf_counter() - t0
    return rep
