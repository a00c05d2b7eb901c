"""The paper's training protocol on simulated subjects, with an ask/tell optimiser per subject.

papers/bayesian-optimization-aan-upper-limb.txt, Fig. 6: a transparent session before training
(TR1, no field), 21 training trials whose stiffness λ an optimiser chooses from the trials'
J = EG − β·TE (BO: 6 quasi-random + 15 GP/PI trials; greedy: eq. 21 from the first trial; random),
then a transparent session after training (TR2). Every group trains the *same* simulated
population (twins: same subject parameters, same noise seed), so groups differ only in their
optimiser. Pre/post changes are of the TR1/TR2 means. :func:`run_groups` runs groups of
*different* subjects instead (the paper's design: two groups of 10 people; ``gait demo
force-field``).

After training, each subject's true optimum λ* is the maximiser of the expected J (noise
averaged over ``grid_repeats`` trials per point, learning frozen at the subject's post-training
state) on a grid, and the regret of the optimiser's recommendation λ_rec is Ĵ(λ*) − Ĵ(λ_rec) on
that curve (linear interpolation). The curve is an estimate: its standard error is reported, and
the maximum of a noisy curve is biased upwards by about that much, so regrets of that size are
within the measurement.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from replay.systems.force_field.physics import (
    LAMBDA_RANGE,
    ForceFieldBatch,
    ForceFieldConfig,
    Subjects,
)

__all__ = ["GroupResult", "ProtocolConfig", "make_optimizer", "run_groups", "run_protocol"]


@dataclass(frozen=True)
class ProtocolConfig:
    """Trial counts of the protocol and the true-optimum grid."""

    n_initial: int = 6
    n_optimised: int = 15
    transparent_trials: int = 3
    grid_points: int = 19
    grid_repeats: int = 24
    true_optimum: bool = True
    acquisition: str = "pi"
    xi: float = 0.0
    incumbent: str = "observed"
    greedy_step: float = 0.1

    @property
    def n_training(self) -> int:
        """Training trials in all (21)."""
        return self.n_initial + self.n_optimised


@dataclass
class GroupResult:
    """One group's protocol: per-subject arrays (E, …), SI (TE in m, EG and J in J)."""

    optimizer: str
    subject_ids: NDArray[np.int64]
    lam: NDArray[np.float64]          # (E, T) λ per training trial
    eg_j: NDArray[np.float64]         # (E, T)
    te_m: NDArray[np.float64]         # (E, T)
    j: NDArray[np.float64]            # (E, T)
    engagement: NDArray[np.float64]   # (E, T)
    pre_eg_j: NDArray[np.float64]     # (E,) TR1 means
    pre_te_m: NDArray[np.float64]
    post_eg_j: NDArray[np.float64]    # (E,) TR2 means
    post_te_m: NDArray[np.float64]
    skill_pre: NDArray[np.float64]
    skill_post: NDArray[np.float64]
    recommended: NDArray[np.float64]  # (E,) λ_rec
    grid: NDArray[np.float64]         # (G,)
    expected_j: NDArray[np.float64]   # (E, G) post-training expected J
    expected_j_se: NDArray[np.float64]  # (E, G) its standard error
    true_opt: NDArray[np.float64]     # (E,) λ*
    regret: NDArray[np.float64]       # (E,)
    states: list[dict[str, Any]]      # optimiser states (JSON), one per subject

    def change_pct(self) -> dict[str, float]:
        """Mean pre→post change of TE and EG in % (negative: fell), as the paper reports it:
        (mean post − mean pre) / mean pre."""
        def pct(pre: NDArray[np.float64], post: NDArray[np.float64]) -> float:
            return float(100.0 * (post.mean() - pre.mean()) / pre.mean())

        return {"te": pct(self.pre_te_m, self.post_te_m), "eg": pct(self.pre_eg_j, self.post_eg_j)}


def make_optimizer(name: str, seed: int, proto: ProtocolConfig) -> Any:
    """The ask/tell optimiser of a group for one subject (maximising J)."""
    import learners

    bounds = [LAMBDA_RANGE]
    if name == "bo":
        return learners.BayesianOptimizer(
            bounds=bounds, n_initial=proto.n_initial, acquisition=proto.acquisition, xi=proto.xi,
            incumbent=proto.incumbent, seed=seed, maximize=True,
        )
    if name == "greedy":
        return learners.GreedySearch(bounds=bounds, step=proto.greedy_step, seed=seed,
                                     maximize=True)
    if name == "random":
        return learners.RandomSearch(bounds=bounds, seed=seed, maximize=True)
    raise ConfigError(f"force-field: optimizer must be one of bo, greedy, random, got {name!r}")


def run_protocol(
    optimizers: list[str],
    subjects: Subjects,
    *,
    seed: int,
    config: ForceFieldConfig | None = None,
    proto: ProtocolConfig | None = None,
    progress: Callable[[int], None] | None = None,
) -> dict[str, GroupResult]:
    """Run TR1, the 21 optimised training trials and TR2 for every group and subject.

    All groups (one per optimiser name, each training a twin of ``subjects``) run in one batch in
    lock step. ``progress(k)`` is called after training trial k. Deterministic for ``seed``.
    """
    if not optimizers or len(set(optimizers)) != len(optimizers):
        raise ConfigError(f"force-field: optimizers must be distinct names, got {optimizers}")
    return run_groups([(name, name, subjects) for name in optimizers], seed=seed, config=config,
                      proto=proto, progress=progress)


def _concat(parts: Sequence[Subjects]) -> Subjects:
    return Subjects(*(np.concatenate([getattr(p, k) for p in parts])
                      for k in ("skill", "challenge", "slack_width", "learning_rate", "ids")))


def run_groups(
    groups: Sequence[tuple[str, str, Subjects]],
    *,
    seed: int,
    config: ForceFieldConfig | None = None,
    proto: ProtocolConfig | None = None,
    progress: Callable[[int], None] | None = None,
    familiarisation: int = 0,
) -> dict[str, GroupResult]:
    """The protocol for ``groups`` = [(label, optimiser name, subjects)…], all in one batch in
    lock step (each row its own subject and optimiser; groups may hold the same or different
    people), after ``familiarisation`` transparent trials (practice, not analysed; the paper's
    FR). With ``proto.true_optimum`` off the expected-J grid is skipped (``true_opt`` and
    ``regret`` NaN). Deterministic for ``seed``; returns label -> :class:`GroupResult`."""
    proto = proto or ProtocolConfig()
    labels = [g[0] for g in groups]
    if not groups or len(set(labels)) != len(labels):
        raise ConfigError(f"force-field: group labels must be distinct, got {labels}")
    sizes = [len(g[2]) for g in groups]
    batch = _concat([g[2] for g in groups])
    sim = ForceFieldBatch(batch, seed=seed, config=config)
    opts = [make_optimizer(name, int(seed * 7919 + i) % 2**32, proto)
            for _, name, subj in groups for i in subj.ids]
    e = len(batch)
    for _ in range(familiarisation):
        sim.run_trial(None)
    skill_pre = sim.subjects.skill.copy()
    pre = [sim.run_trial(None) for _ in range(proto.transparent_trials)]
    t = proto.n_training
    lam = np.zeros((e, t))
    eg, te, jj, en = (np.zeros((e, t)) for _ in range(4))
    for k in range(t):
        lam[:, k] = [float(o.ask()[0]) for o in opts]
        res = sim.run_trial(lam[:, k])
        eg[:, k], te[:, k], jj[:, k], en[:, k] = res.eg_j, res.te_m, res.j, res.engagement
        for i, o in enumerate(opts):
            o.tell([lam[i, k]], float(res.j[i]))
        if progress is not None:
            progress(k)
    post = [sim.run_trial(None) for _ in range(proto.transparent_trials)]
    skill_post = sim.subjects.skill.copy()
    recommended = np.array([float(o.recommend()[0]) for o in opts])
    grid = np.linspace(LAMBDA_RANGE[0], LAMBDA_RANGE[1], proto.grid_points)
    if proto.true_optimum:
        curve, curve_se = sim.expected_j(grid, n_rep=proto.grid_repeats, seed=seed)
        at_rec = np.array([np.interp(recommended[i], grid, curve[i]) for i in range(e)])
        true_opt = grid[np.argmax(curve, axis=1)]
        regret = curve.max(axis=1) - at_rec
    else:
        curve = curve_se = np.full((e, grid.size), np.nan)
        true_opt = regret = np.full(e, np.nan)
    pre_eg = np.mean([r.eg_j for r in pre], axis=0)
    pre_te = np.mean([r.te_m for r in pre], axis=0)
    post_eg = np.mean([r.eg_j for r in post], axis=0)
    post_te = np.mean([r.te_m for r in post], axis=0)
    out: dict[str, GroupResult] = {}
    start = 0
    for (label, name, subj), size in zip(groups, sizes, strict=True):
        sl = slice(start, start + size)
        start += size
        out[label] = GroupResult(
            optimizer=name, subject_ids=subj.ids.copy(), lam=lam[sl], eg_j=eg[sl],
            te_m=te[sl], j=jj[sl], engagement=en[sl], pre_eg_j=pre_eg[sl], pre_te_m=pre_te[sl],
            post_eg_j=post_eg[sl], post_te_m=post_te[sl], skill_pre=skill_pre[sl],
            skill_post=skill_post[sl], recommended=recommended[sl], grid=grid,
            expected_j=curve[sl], expected_j_se=curve_se[sl], true_opt=true_opt[sl],
            regret=regret[sl], states=[o.state() for o in opts[sl]],
        )
    return out
