"""``gait demo il-vs-rl``: behaviour cloning vs PPO for the prosthetic ankle (the paper's Sec. IV).

For each limb condition ("original", "prosthesis"):

1. the expert walks ``demo_episodes`` demonstration episodes (seeds 0…) in that condition, with
   DART noise of ``demo_action_noise_nm`` on the applied ankle torque (the label is the expert's
   clean torque), written as a LeRobot dataset ``demos-<condition>/``
   (:mod:`.record`);
2. the expert walks the evaluation seeds (10 000 + k) for ``max_steps``: its steps before a fall
   and the reference cycles;
3. for each observation set (``full``, ``reduced``, ``minimal``): a
   :class:`learners.BehaviourCloning` MLP is fitted on the dataset's frames (the set's dimensions
   of ``observation.state`` → ``action``), refitted after ``dagger_rounds`` rounds of expert
   relabelling of its own roll-outs on the demonstration seeds, and a PPO agent is trained on
   the Env for ``ppo.timesteps`` steps; both then drive the right ankle on the evaluation seeds
   from the same initial states as the expert.

Metrics (:func:`.protocol.compare`): ankle-angle and ankle-torque MAE of the
mean time-normalised cycle against the expert's, and the mean number of steps before a fall (at
most ``max_steps``). Writes ``comparison.json`` (the issue's fixed shape), ``run.json`` (the
protocol, budgets, per-episode steps, wall time) and the plots of Figs. 6–8.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gaitdata.options import int_problems, refuse, unknown_keys
from gaitdata.util import atomic_write
from replay.systems.transtibial.model import OBSERVATION_SETS, observation_indices
from replay.systems.transtibial.ppo import PPOConfig
from replay.systems.transtibial.protocol import Episode, compare, cycle_profiles

__all__ = ["ComparisonConfig", "il_vs_rl_demo", "run_il_vs_rl"]

CONDITIONS = ("original", "prosthesis")


@dataclass(frozen=True)
class ComparisonConfig:
    """Sizes of the comparison; :meth:`quick` is the test-suite size."""

    max_steps: int = 10_000
    eval_episodes: int = 3
    demo_episodes: int = 8
    demo_steps: int = 3000
    demo_action_noise_nm: float = 10.0
    """DART noise (Laskey et al. 2017) on the *applied* ankle torque while the demonstrations are
    recorded, N·m (standard deviation); the label stays the expert's clean torque. Without it the
    clone's ~1.5–2.5 N·m per-step error drifts the gait (faster walking, right-ankle velocity
    ~10 σ outside the demonstrations) into states the expert never showed, and the prosthesis
    condition's lighter shank falls (the diagnosis is in the README). DART alone was marginal
    (5 and 10 N·m each left the prosthesis/full clone falling on one of 3 evaluation seeds in a
    full run), hence the DAgger round below on top of 10 N·m. Every row and both conditions use
    the same value."""
    dagger_rounds: int = 1
    """DAgger rounds (Ross, Gordon & Bagnell 2011) after the first fit: the clone walks the
    demonstration seeds for ``demo_steps`` (stopping at a fall), the expert labels every state it
    reached, the frames are added to the training set and the MLP is refitted; per observation
    set (each set's clone visits its own states). Written as ``dagger-<condition>-<set>-<round>/``
    datasets (``action`` = the expert's label, ``observation.applied_torque`` = the clone's)."""
    bc: dict[str, Any] = field(default_factory=lambda: {
        "hidden_sizes": [256, 256], "activation": "relu", "learning_rate": 1e-3, "epochs": 30,
        "batch_size": 256, "weight_decay": 0.0, "validation_split": 0.125, "seed": 0})
    """BehaviourCloning parameters (the seed follows :attr:`seed`)."""
    ppo: PPOConfig = field(default_factory=lambda: PPOConfig(timesteps=50_000))
    quick: bool = False
    seed: int = 0

    @classmethod
    def quick_config(cls, seed: int = 0) -> ComparisonConfig:
        """A few thousand PPO steps and short roll-outs (well under a minute of compute)."""
        return cls(max_steps=600, eval_episodes=1, demo_episodes=2, demo_steps=600,
                   bc={"hidden_sizes": [64, 64], "activation": "relu", "learning_rate": 1e-3,
                       "epochs": 5, "batch_size": 128, "weight_decay": 0.0,
                       "validation_split": 0.5, "seed": seed},
                   ppo=PPOConfig(timesteps=512, n_steps=256, n_epochs=2),
                   quick=True, seed=seed)


def _steps(eps: list[Episode]) -> int:
    return round(float(np.mean([e.steps_before_fall for e in eps])))


def _round(v: float | None, nd: int = 3) -> float | None:
    return None if v is None else round(float(v), nd)


def run_il_vs_rl(out: str | Path, config: ComparisonConfig,
                 log: Callable[[str], None] = lambda s: None) -> dict[str, Any]:
    """Run the comparison into ``out``; returns the comparison document."""
    import torch

    import learners
    from gaitdata.frames import Frames
    from gaitdata.lerobot import Dataset
    from replay.systems.transtibial.ppo import train_ppo
    from replay.systems.transtibial.protocol import rollout
    from replay.systems.transtibial.record import (
        ACTION_FEATURE,
        STATE_FEATURE,
        record_demonstrations,
        write_episodes,
    )

    t_start = time.perf_counter()
    torch.set_num_threads(1)
    root = Path(out)
    root.mkdir(parents=True, exist_ok=True)
    eval_seeds = [10_000 + k for k in range(config.eval_episodes)]
    rows: list[dict[str, Any]] = []
    protocol_rows: list[dict[str, Any]] = []
    profiles: dict[str, Any] = {}
    for condition in CONDITIONS:
        log(f"[{condition}] recording {config.demo_episodes} expert demonstrations")
        demo_dir = record_demonstrations(
            root / f"demos-{condition}", condition=condition,
            seeds=range(config.demo_episodes), steps=config.demo_steps,
            action_noise_nm=config.demo_action_noise_nm)
        ds = Dataset.open(demo_dir)
        x_all, y_all = ds.to_numpy(STATE_FEATURE), ds.to_numpy(ACTION_FEATURE)
        episode = ds.to_numpy("episode_index").reshape(-1)
        names = list(ds.features[STATE_FEATURE]["names"])
        log(f"[{condition}] expert on {len(eval_seeds)} evaluation seeds, {config.max_steps} steps")
        expert = rollout(None, condition=condition, seeds=eval_seeds, max_steps=config.max_steps)
        exp_prof = [p for p in (cycle_profiles(e) for e in expert) if p is not None]
        for oset in OBSERVATION_SETS:
            idx = list(observation_indices(oset))
            frames = Frames(
                X=x_all[:, idx], Y=y_all.reshape(-1, 1), x_names=[names[i] for i in idx],
                y_names=["ankle_r_torque_nm"], episode=episode)
            t0 = time.perf_counter()
            bc = learners.BehaviourCloning(**{**config.bc, "seed": config.seed}).fit(frames)
            dagger_steps: list[list[int]] = []
            for r in range(config.dagger_rounds):
                runs = rollout(_column(bc), condition=condition,
                               seeds=range(config.demo_episodes), max_steps=config.demo_steps,
                               observation_set=oset)
                dagger_steps.append([e.steps_before_fall for e in runs])
                write_episodes(root / f"dagger-{condition}-{oset}-{r + 1}", runs,
                               condition=condition, task=f"walk, {condition}, BC ankle ({oset}) "
                               "relabelled by the expert", meta={"dagger_round": r + 1,
                                                                 "observation_set": oset})
                first = int(frames.episode.max()) + 1
                frames = Frames(
                    X=np.concatenate([frames.X, *[e.obs[:, idx] for e in runs]]),
                    Y=np.concatenate([frames.Y, *[e.expert_nm.reshape(-1, 1) for e in runs]]),
                    x_names=frames.x_names, y_names=frames.y_names,
                    episode=np.concatenate([frames.episode, *[
                        np.full(len(e.obs), first + k) for k, e in enumerate(runs)]]))
                bc = learners.BehaviourCloning(**{**config.bc, "seed": config.seed}).fit(frames)
            t_bc = time.perf_counter() - t0
            bc.save(root / "policies" / f"bc-{condition}-{oset}")
            il = rollout(_column(bc), condition=condition, seeds=eval_seeds,
                         max_steps=config.max_steps, observation_set=oset)
            log(f"[{condition}/{oset}] BC fitted in {t_bc:.1f} s (DAgger roll-outs walked "
                f"{dagger_steps}); walked "
                f"{[e.steps_before_fall for e in il]}; training PPO for {config.ppo.timesteps} "
                "steps")
            t0 = time.perf_counter()
            ppo = train_ppo(condition, oset, config.ppo, seed=config.seed)
            t_ppo = time.perf_counter() - t0
            rl = rollout(ppo, condition=condition, seeds=eval_seeds,
                         max_steps=config.max_steps, observation_set=oset)
            log(f"[{condition}/{oset}] PPO trained in {t_ppo:.1f} s "
                f"({ppo.training_episodes} training episodes); walked "
                f"{[e.steps_before_fall for e in rl]}")
            m_il, m_rl = compare(il, expert), compare(rl, expert)
            log(f"[{condition}/{oset}] IL {m_il}; PPO {m_rl}")
            rows.append({
                "observation_set": oset,
                "obs_dim": len(idx),
                "condition": condition,
                "expert": {"steps_before_fall": _steps(expert)},
                "il": {"angle_mae_deg": _round(m_il["angle_mae_deg"]),
                       "torque_mae_nm": _round(m_il["torque_mae_nm"]),
                       "steps_before_fall": _steps(il)},
                "ppo": {"angle_mae_deg": _round(m_rl["angle_mae_deg"]),
                        "torque_mae_nm": _round(m_rl["torque_mae_nm"]),
                        "steps_before_fall": _steps(rl)},
            })
            protocol_rows.append({
                "observation_set": oset, "condition": condition,
                "observations": [names[i] for i in idx],
                "expert_steps": [e.steps_before_fall for e in expert],
                "il_steps": [e.steps_before_fall for e in il],
                "ppo_steps": [e.steps_before_fall for e in rl],
                "bc_fit_s": round(t_bc, 2), "bc_val_mae_nm": float(bc.val_mae_[-1, 0]),
                "bc_frames": len(frames.X), "dagger_steps": dagger_steps,
                "ppo_train_s": round(t_ppo, 2), "ppo_training_episodes": ppo.training_episodes,
            })
            profiles[f"{condition}/{oset}"] = {
                "expert": exp_prof,
                "il": [p for p in (cycle_profiles(e) for e in il) if p is not None],
                "ppo": [p for p in (cycle_profiles(e) for e in rl) if p is not None],
            }
    doc = {"max_steps": config.max_steps, "quick": config.quick, "rows": rows}
    wall = time.perf_counter() - t_start
    _write_json(root / "comparison.json", doc)
    _write_json(root / "run.json", {
        "wall_time_s": round(wall, 1), "eval_seeds": eval_seeds,
        "config": {**asdict(config), "ppo": asdict(config.ppo)},
        "rows": protocol_rows,
        "paper_dims": {"full": 36, "reduced": 22, "minimal": 16},
    })
    from replay.systems.transtibial.report import plot_comparison

    plot_comparison(doc, profiles, root)
    log(f"wrote {root / 'comparison.json'} in {wall:.1f} s")
    return doc


_OPTIONS = {"episodes": "eval_episodes", "max_steps": "max_steps",
            "demo_episodes": "demo_episodes", "demo_steps": "demo_steps",
            "ppo_timesteps": "ppo_timesteps"}


def il_vs_rl_demo(out: Path, *, seed: int, quick: bool, options: dict[str, Any],
                  log: Callable[[str], None]) -> int:
    """``gait demo il-vs-rl [--quick] [--set key=value]``: :func:`run_il_vs_rl`; options
    ``episodes`` (evaluation roll-outs), ``max_steps``, ``demo_episodes``, ``demo_steps``,
    ``ppo_timesteps`` override the full (or ``--quick``) sizes. Exit status 0."""
    from dataclasses import replace


    who = "gait demo il-vs-rl"
    refuse(unknown_keys(who, options, _OPTIONS)
           + int_problems(who, options, dict.fromkeys(sorted(_OPTIONS), 1)))
    cfg = ComparisonConfig.quick_config(seed) if quick else ComparisonConfig(seed=seed)
    sizes: dict[str, Any] = {_OPTIONS[k]: int(v) for k, v in options.items()
                             if k != "ppo_timesteps"}
    cfg = replace(cfg, **sizes)
    if "ppo_timesteps" in options:
        cfg = replace(cfg, ppo=replace(cfg.ppo, timesteps=int(options["ppo_timesteps"])))
    run_il_vs_rl(out, cfg, log=log)
    return 0


def _column(policy: Any) -> Callable[[Any], Any]:
    """``obs -> policy.predict(obs)[:, 0]`` (the ankle torque column)."""
    return lambda obs: policy.predict(obs)[:, 0]


def _write_json(path: Path, obj: Any) -> None:
    text = json.dumps(obj, indent=2, allow_nan=False)
    atomic_write(path, lambda tmp: tmp.write_text(text + "\n", encoding="utf-8"))
