"""Off-policy evaluation of a policy artifact on a logged LeRobot dataset (``gait evaluate``).

The dataset's frames become :class:`gaitdata.stats.Transitions`: ``observation.state`` (or
``--state``) the state, ``action`` the logged action, ``next.done`` (when present) the terminal
flags, and — when the logging policy is known — its log-density of the logged action in
``action.logging_log_prob``. The cost of each frame: a cost column (``--cost``), else the negated
LeRobot ``next.reward``, else the problem's own stage cost of the next logged state — the hook
``<problem>.stage_cost`` (SI states (..., n) -> cost) of the registered problem whose action names
are the dataset's (the ankle's eq. 6, ``stride_cost``), leaving out each episode's last frame,
whose next state is not logged. The policy is the artifact's ``predict`` as the mean action, with a
Gaussian width ``target_std`` (SI, per action) for importance sampling; width 0 evaluates the
deterministic policy by FQE alone.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from gaitdata.errors import ConfigError
from gaitdata.stats import GaussianPolicy, OPEResult, Transitions, evaluate_policy

__all__ = ["LOGGING_LOG_PROB", "evaluate_logged", "transitions_from_dataset"]

LOGGING_LOG_PROB = "action.logging_log_prob"
"""Frame column: log μ(a_t | s_t) of the logging policy (when known)."""


def transitions_from_dataset(path: str | Path, *, state: str = "observation.state",
                             action: str = "action",
                             cost: str | None = None) -> tuple[Transitions, dict[str, Any]]:
    """The dataset's frames as transitions, and what was read (feature names, cost source)."""
    from gaitdata.lerobot import Dataset

    ds = Dataset.open(path)
    feats = ds.features
    problems = []
    for name, what in ((state, "--state"), (action, "--action")):
        if name not in feats:
            problems.append(f"{path}: no feature {name!r} ({what}); it has {', '.join(feats)}")
    if cost is not None and cost not in feats:
        problems.append(f"{path}: no cost column {cost!r} (--cost)")
    hook = None
    problem = None
    if cost is None and "next.reward" not in feats and action in feats:
        from gaitdata import registry
        from gaitdata.problems import problem_by_names

        spec = problem_by_names(list(ds.dim_names(action) or []), hook="stage_cost",
                                settings=False)
        if spec is not None:
            problem = spec.name
            hook = registry.hook(spec.name, "stage_cost")
        if hook is None:
            problems.append(
                f"{path}: no cost: the dataset has no next.reward and no registered problem with "
                f"a stage_cost hook has its action names; name a per-frame cost column with --cost"
            )
    if problems:
        raise ConfigError(problems)
    obs = ds.to_numpy(state).astype(np.float64).reshape(ds.num_frames, -1)
    act = ds.to_numpy(action).astype(np.float64).reshape(ds.num_frames, -1)
    ep = ds.to_numpy("episode_index").reshape(-1)
    done = ds.to_numpy("next.done").reshape(-1).astype(bool) if "next.done" in feats else None
    logp = (ds.to_numpy(LOGGING_LOG_PROB).astype(np.float64).reshape(-1)
            if LOGGING_LOG_PROB in feats else None)
    keep = np.ones(len(obs), dtype=bool)
    if cost is not None:
        c = ds.to_numpy(cost).astype(np.float64).reshape(-1)
        source = f"column {cost}"
    elif hook is None:
        c = -ds.to_numpy("next.reward").astype(np.float64).reshape(-1)
        source = "−next.reward"
    else:
        nxt = np.append(obs[1:], obs[-1:], axis=0)
        c = np.asarray(hook(nxt), dtype=np.float64).reshape(-1)
        keep = np.append(ep[1:] == ep[:-1], False)  # the last frame's next state is not logged
        source = f"problem {problem} stage_cost of the next state"
    if not keep.any():
        raise ConfigError(f"{path}: every episode has one frame; no transition to evaluate")
    data = Transitions(obs[keep], act[keep], c[keep], ep[keep],
                       None if done is None else done[keep],
                       None if logp is None else logp[keep])
    info = {"path": str(path), "state": state, "action": action, "cost": source,
            "logging_policy_logged": logp is not None,
            "action_names": ds.dim_names(action), "state_names": ds.dim_names(state)}
    return data, info


def evaluate_logged(policy: Any, dataset: str | Path, *, gamma: float, target_std: float = 0.0,
                    state: str = "observation.state", action: str = "action",
                    cost: str | None = None, n_boot: int = 200, confidence: float = 0.95,
                    seed: int = 0, min_overlap: float = 0.9) -> dict[str, Any]:
    """FQE / PDIS / DR of ``policy`` (an artifact path or an object with ``predict``) on
    ``dataset``; the result as a JSON-ready dict (see :class:`gaitdata.stats.OPEResult`)."""
    from replay.simulated import resolve_policy

    pol, info = resolve_policy(policy)
    data, read = transitions_from_dataset(dataset, state=state, action=action, cost=cost)
    if not target_std >= 0:
        raise ConfigError(f"--target-std must be >= 0, got {target_std!r}")

    def mean(x: np.ndarray) -> np.ndarray:
        out = np.asarray(pol.predict(x), dtype=np.float64).reshape(len(x), -1)
        if out.shape[1] != data.act.shape[1]:
            raise ConfigError(
                f"policy returns {out.shape[1]} action dims, the dataset's {action} has "
                f"{data.act.shape[1]}"
            )
        return out

    target = GaussianPolicy(mean, float(target_std))
    res: OPEResult = evaluate_policy(
        data, target, gamma=gamma, behaviour="estimate" if target_std > 0 else None,
        n_boot=n_boot, confidence=confidence, seed=seed, min_overlap=min_overlap,
    )
    return {"kind": "off_policy_evaluation", "policy": info, "dataset": read,
            "target_std": target_std, **res.to_dict()}
