"""The gait-training protocol of papers/rl-aan-gait-training-adhdp.txt (Sec. IV) on ``ankle-aan``.

Every simulated subject walks: a ramp-up (``ramp_s``, transparent) before each trial; baseline B
(transparent); the target of eq. 4 from B's last ``analysis_s`` (the subject's natural pattern,
binned by the estimated phase); training T1…Tn with the AAN controller on (the policy sets d each
stride and, with ``online``, learns stride by stride: ``partial_fit`` then ``explore_action``);
post P (transparent). B and P are analysed over their last ``analysis_s``: per stride
S = [e_φ, e_p, e_rms] against the subject's target, per subject the mean of |e_φ|, |e_p| and e_rms,
and per metric a Wilcoxon rank-sum test of the subjects' B means against their P means (the
paper's test, ``scipy.stats.ranksums``).

A *control group* — the same subjects with ``motor_learning`` off (no slow, retained learning) —
runs the same protocol in the same batch, on the same noise streams (paired); its B→P change
is the check that an effect comes from the subject model and not from the metric code.

The lag of d behind Ū_c (defined before it was measured; the summary's ``lag_strides``): for
every learning subject and training trial, with Ū_c(k) and the actor's own width d(k) (no
exploration) after stride k's update, the lag L ∈ [0, 40] strides that maximises the Pearson
correlation of d(k) with Ū_c(k − L) over the trial's strides (the levels, each overlap
mean-removed and normalised: "the trend of d follows the dynamics of Ū_c, yet with a small lag",
Sec. V); that peak correlation r_peak is kept with it, so a lag read off a flat, uncorrelated
curve can be told apart from a tracking one. ``lag_strides`` is the median over subject-trials
whose Ū_c and d both vary; the report gives the distribution of L and r_peak. The same on the
stride-to-stride *changes* of both series (the definition used before) is reported beside it.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from replay.systems.ankle_aan.physics import (
    AnkleAANBatch,
    AnkleSimConfig,
    Walk,
    natural_pattern,
    stride_states,
)
from replay.systems.ankle_aan.problem import (
    ACTION_NAMES,
    STATE_NAMES,
    STATE_SCALE,
    STATE_UNITS,
    stride_cost,
)

__all__ = [
    "ARM_WIDTHS_DEG",
    "FixedWidth",
    "ProtocolResult",
    "TrialStats",
    "cross_correlation",
    "cross_correlation_lag",
    "cross_correlation_peak",
    "run_arms",
    "run_protocol",
]

Array = NDArray[np.float64]
_DEG = 180.0 / math.pi
MAX_LAG = 40
ARM_WIDTHS_DEG: dict[str, float] = {"fixed_2deg": 2.0, "fixed_10deg": 10.0, "fixed_20deg": 20.0}
"""The fixed-width arms (d in degrees; 20° = ρ, the widest field the controller may set)."""


class FixedWidth:
    """A controller that holds the field width at ``d_rad`` every stride (an arm of the study:
    the same subjects and protocol as the learned controller, no learning in the controller)."""

    is_fitted = True

    def __init__(self, d_rad: float) -> None:
        self.d_rad = float(d_rad)

    def predict(self, state: Any) -> Array:
        """d (rad), shape (1,), whatever the stride state."""
        return np.array([self.d_rad])


def cross_correlation(
    lead: Array, follow: Array, max_lag: int = MAX_LAG, *, difference: bool = False
) -> Array:
    """Pearson correlation of ``follow[k]`` with ``lead[k − L]`` for L = 0 … ``max_lag`` (each
    overlap mean-removed and normalised); with ``difference`` on the stride-to-stride changes of
    both series. Returns (n_lags,), NaN where a segment is constant; empty when the series are
    shorter than ``10 + L`` (a correlation needs at least 10 pairs)."""
    a = np.asarray(lead, dtype=np.float64)
    b = np.asarray(follow, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 1:
        raise ConfigError(f"cross_correlation: two series of one length, got {a.shape}, {b.shape}")
    if difference:
        a, b = np.diff(a), np.diff(b)
    out = []
    for lag in range(0, min(max_lag, a.size - 10) + 1):
        x = a[: a.size - lag]
        y = b[lag:]
        x = x - x.mean()
        y = y - y.mean()
        den = math.sqrt(float(x @ x) * float(y @ y))
        out.append(float(x @ y) / den if den > 1e-12 else math.nan)
    return np.asarray(out, dtype=np.float64)


def cross_correlation_lag(
    lead: Array, follow: Array, max_lag: int = MAX_LAG, *, difference: bool = False
) -> int | None:
    """The lag L in [0, max_lag] strides maximising :func:`cross_correlation` (``follow``
    behind ``lead``); ``None`` when a series is constant or too short."""
    lag, _ = cross_correlation_peak(lead, follow, max_lag, difference=difference)
    return lag


def cross_correlation_peak(
    lead: Array, follow: Array, max_lag: int = MAX_LAG, *, difference: bool = False
) -> tuple[int | None, float]:
    """``(L, r_peak)``: the lag maximising :func:`cross_correlation` and the correlation there;
    ``(None, nan)`` when a series is constant or too short."""
    cc = cross_correlation(lead, follow, max_lag, difference=difference)
    if cc.size == 0 or not np.any(np.isfinite(cc)):
        return None, math.nan
    lag = int(np.nanargmax(cc))
    return lag, float(cc[lag])


class _Controller:
    """The per-walker AAN controller of the T trials: one policy per walker."""

    def __init__(self, policies: list[Any], online: bool) -> None:
        self.policies = policies
        self.online = online
        n = len(policies)
        self.prev: list[Array | None] = [None] * n
        self.d_used = [math.nan] * n
        self.uc: list[list[float]] = [[] for _ in range(n)]
        self.tier: list[list[int]] = [[] for _ in range(n)]
        self.capped: list[list[bool]] = [[] for _ in range(n)]
        self.d_actor: list[list[float]] = [[] for _ in range(n)]
        self.value: list[list[float]] = [[] for _ in range(n)]
        self.laws = [p.new_tier_law() if hasattr(p, "new_tier_law") and not online else None
                     for p in policies]

    def new_trial(self) -> None:
        self.prev = [None] * len(self.policies)

    def _act(self, i: int, s: Array) -> float:
        pol = self.policies[i]
        if self.online and hasattr(pol, "explore_action"):
            return float(pol.explore_action(s))
        return float(np.asarray(pol.predict(s), dtype=np.float64).reshape(-1)[0])

    def start(self, i: int) -> float:
        prev = self.prev[i]
        s = prev if prev is not None else np.zeros(len(STATE_NAMES))
        self.d_used[i] = self._act(i, s)
        return self.d_used[i]

    def stride(self, i: int, state: Array, cost: float) -> float:
        pol = self.policies[i]
        prev = self.prev[i]
        if self.online and hasattr(pol, "partial_fit"):
            if prev is not None:
                pol.partial_fit(prev, self.d_used[i], cost, state)
                h = pol.history_
                self.uc[i].append(float(h["uc"][-1]))
                self.tier[i].append(int(h["tier"][-1]))
                self.capped[i].append(bool(h["capped"][-1]))
            else:
                self.uc[i].append(math.nan)
                self.tier[i].append(0)
                self.capped[i].append(False)
        else:
            law = self.laws[i]
            if law is not None:
                st = law.step(cost)
                self.uc[i].append(st.uc)
                self.tier[i].append(st.tier)
                self.capped[i].append(st.capped)
            else:
                self.uc[i].append(math.nan)
                self.tier[i].append(0)
                self.capped[i].append(False)
        self.prev[i] = state
        self.d_used[i] = self._act(i, state)
        self.d_actor[i].append(float(np.asarray(pol.predict(state)).reshape(-1)[0]))
        values = (getattr(pol, "history_", None) or {}).get("value") or []
        learned = self.online and prev is not None and len(values) > 0
        self.value[i].append(float(values[-1]) if learned else math.nan)
        return self.d_used[i]


@dataclass
class TrialStats:
    """Safety and estimator numbers of one walk: per walker max |τ| (N·m), ankle min / max (rad),
    rms phase error (fraction of the cycle), all-finite flag."""

    name: str
    max_torque_nm: Array
    ankle_min_rad: Array
    ankle_max_rad: Array
    phase_rms: Array
    finite: NDArray[np.bool_]

    @classmethod
    def of(cls, name: str, w: Walk, skip_s: float = 0.0) -> TrialStats:
        a = round(skip_s / w.dt_s)
        th = w.theta_rad[:, a:]
        pe = w.phase_error()[:, a:]
        return cls(
            name=name,
            max_torque_nm=np.nanmax(np.abs(w.torque_nm), axis=1),
            ankle_min_rad=np.nanmin(th, axis=1),
            ankle_max_rad=np.nanmax(th, axis=1),
            phase_rms=np.sqrt(np.nanmean(pe**2, axis=1)),
            finite=np.all(np.isfinite(w.theta_rad) & np.isfinite(w.phase_rad), axis=1),
        )


@dataclass
class ProtocolResult:
    """Everything the report needs. Walkers 0…N−1 learn, N…2N−1 are the control group (same
    subjects, no motor learning). ``strides[trial][walker]`` per-stride rows
    (e_phi, e_p_rad, e_rms_rad, cost, d_rad, uc, tier, capped, d_actor_rad, ankle_min_rad,
    ankle_max_rad, torque_max_nm, value) — columns 4… NaN in B and P; d_rad is the width applied
    during the stride (with exploration), uc, d_actor_rad and value the control goal, the actor's
    own output and the critic's Ṽ (cost units; NaN without online learning) after the stride's
    update."""

    n_subjects: int
    subject_ids: list[int]
    trials: list[str]
    config: AnkleSimConfig
    strides: dict[str, list[Array]]
    stats: list[TrialStats]
    targets: Array
    natural: Array
    walks: dict[str, Walk] = field(default_factory=dict)
    zeta: tuple[float, ...] = (10.0, 20.0, 30.0)
    """The tier ceilings ζ_n of the policy's control-goal law (for the plots)."""
    arm_name: str = "adhdp"
    """The learning group's arm name in ``summary()["arms"]``."""
    arms: dict[str, tuple[Array, Array]] = field(default_factory=dict)
    """Other arms on the same subjects and protocol (:func:`run_arms`): name -> the subjects'
    B and P means (N, 3) SI, as :meth:`means`."""

    # -- group metrics
    def means(self, trial: str, group: str = "learning") -> Array:
        """Per subject mean (|e_φ|, |e_p|, e_rms) SI over the analysed strides, (N, 3)."""
        rows = self._group(trial, group)
        return np.array([np.abs(r[:, :3]).mean(axis=0) if r.size else np.full(3, np.nan)
                         for r in rows])

    def _group(self, trial: str, group: str) -> list[Array]:
        n = self.n_subjects
        rows = self.strides[trial]
        return rows[:n] if group == "learning" else rows[n:]

    def p_values(self, group: str = "learning") -> dict[str, float]:
        """Wilcoxon rank-sum p per metric, B means against P means of the group's subjects."""
        from scipy.stats import ranksums

        b, p = self.means("B", group), self.means("P", group)
        out = {}
        for j, name in enumerate(("e_phi", "e_p", "e_rms")):
            out[name] = float(ranksums(b[:, j], p[:, j]).pvalue)
        return out

    def lag_table(self, *, difference: bool = False) -> list[dict[str, Any]]:
        """Per learning subject and training trial whose Ū_c and d both vary: ``trial``,
        ``subject`` (walker index), ``lag`` (strides of d behind Ū_c) and ``r_peak`` (the
        correlation at that lag), by :func:`cross_correlation_peak` of Ū_c (lead) and the actor's
        d (follow) — on the levels (the definition of the module docstring) or, with
        ``difference``, on their stride-to-stride changes."""
        out: list[dict[str, Any]] = []
        for t, i, uc, d in self._training_series():
            lag, peak = cross_correlation_peak(uc, d, difference=difference)
            if lag is not None:
                out.append({"trial": t, "subject": i, "lag": lag, "r_peak": peak})
        return out

    def _training_series(self) -> Iterator[tuple[str, int, Array, Array]]:
        """(trial, learning walker index, Ū_c, the actor's d) of every training trial, the
        strides where both are finite."""
        for t in self.trials:
            if not t.startswith("T"):
                continue
            for i, r in enumerate(self._group(t, "learning")):
                ok = np.isfinite(r[:, 5]) & np.isfinite(r[:, 8])
                yield t, i, r[ok, 5], r[ok, 8]

    def climb_back_table(self) -> list[dict[str, Any]]:
        """Per learning subject and training trial, every *climb-back*: a stride k0 at which Ū_c
        regains the tier-2 ceiling ζ_2 (20) after a fall to ζ_1 (10) or below from ζ_2 within
        the trial (the climb from the trial's start is not one). ``strides`` counts from k0 to
        the first stride k ≥ k0 whose d(k) (the actor's own width) is half-way from d(k0) to the
        trial's median d over its strides at Ū_c = ζ_2 (0: already there at k0); a climb-back
        that never gets half-way before the trial ends is left out. Rows: ``trial``,
        ``subject``, ``stride`` (k0, index among the trial's learned strides), ``strides``,
        ``d_start_deg``, ``d_ref_deg``. A diagnostic, not the lag (:meth:`lag_table`)."""
        if len(self.zeta) < 2:
            return []
        lo, hi = self.zeta[0], self.zeta[1]
        out: list[dict[str, Any]] = []
        for t, i, uc, d in self._training_series():
            at_hi = uc >= hi
            if not np.any(at_hi):
                continue
            d_ref = float(np.median(d[at_hi]))
            low = been_hi = False
            for k in range(uc.size):
                if uc[k] <= lo and been_hi:
                    low = True
                elif at_hi[k] and low:
                    low = False
                    half = d[k] + 0.5 * (d_ref - d[k])
                    after = np.flatnonzero(d[k:] >= half)
                    if after.size:
                        out.append({"trial": t, "subject": i, "stride": k,
                                    "strides": int(after[0]), "d_start_deg": d[k] * _DEG,
                                    "d_ref_deg": d_ref * _DEG})
                been_hi = been_hi or bool(at_hi[k])
        return out

    def fall_response_table(self) -> list[dict[str, Any]]:
        """Per learning subject and training trial, every *fall*: a stride k0 at which Ū_c
        reaches ζ_1 (10) or below after being at ζ_2 (20) or above (last there at stride k_hi).
        ``strides`` counts from k0 to the first stride k ≥ k0 whose d(k) (the actor's own width)
        is half-way from d(k_hi) to the trial's median d over its strides at Ū_c ≤ ζ_1 (0:
        already there at k0); a fall whose d does not get half-way while Ū_c stays below ζ_2 is
        left out. Rows: ``trial``, ``subject``, ``stride`` (k0), ``strides``, ``d_start_deg``,
        ``d_floor_deg``. The mirror of :meth:`climb_back_table` (issue 26: "d reaches its floor
        within about 2 strides of a fall of Ū_c")."""
        if len(self.zeta) < 2:
            return []
        lo, hi = self.zeta[0], self.zeta[1]
        out: list[dict[str, Any]] = []
        for t, i, uc, d in self._training_series():
            at_lo = uc <= lo
            if not np.any(at_lo):
                continue
            d_floor = float(np.median(d[at_lo]))
            k_hi = -1
            for k in range(uc.size):
                if uc[k] >= hi:
                    k_hi = k
                elif at_lo[k] and k_hi >= 0:
                    half = d[k_hi] + 0.5 * (d_floor - d[k_hi])
                    back = np.flatnonzero(uc[k:] >= hi)
                    end = k + int(back[0]) if back.size else uc.size
                    below = np.flatnonzero(d[k:end] <= half)
                    if below.size:
                        out.append({"trial": t, "subject": i, "stride": k,
                                    "strides": int(below[0]), "d_start_deg": d[k_hi] * _DEG,
                                    "d_floor_deg": d_floor * _DEG})
                    k_hi = -1
        return out

    def lags(self) -> list[int]:
        """The lags (strides) of :meth:`lag_table` (levels), in trial then subject order."""
        return [int(row["lag"]) for row in self.lag_table()]

    def tier_cap_hits(self) -> int:
        """Strides of the learning group where a tier ceiling held Ū_c (over all T trials)."""
        return int(sum(int(np.nansum(r[:, 7])) for t in self.trials if t.startswith("T")
                       for r in self._group(t, "learning")))

    def tuples(self, group: str = "learning") -> Any:
        """The training strides as a :class:`~gaitdata.tuples.TupleSet` with its cost column:
        x = S(k−1), u = d_k (the width in force during stride k), cost = r(k) (eq. 6),
        x' = S(k); one episode per walker and training trial (strides never pair across trials).
        """
        from gaitdata.tuples import TupleSet

        xs, us, xns, cs, eps = [], [], [], [], []
        ep = 0
        for t in self.trials:
            if not t.startswith("T"):
                continue
            for r in self._group(t, group):
                if r.shape[0] >= 2:
                    xs.append(r[:-1, :3])
                    xns.append(r[1:, :3])
                    us.append(r[1:, 4:5])
                    cs.append(r[1:, 3])
                    eps.append(np.full(r.shape[0] - 1, ep, dtype=np.int64))
                ep += 1
        if not xs:
            raise ConfigError("ankle-aan: no training strides to export")
        ts = TupleSet(x=np.vstack(xs), u=np.vstack(us), x_next=np.vstack(xns),
                      state_names=list(STATE_NAMES), action_names=list(ACTION_NAMES),
                      episode=np.concatenate(eps), cost=np.concatenate(cs),
                      state_units=list(STATE_UNITS), action_units=["rad"],
                      provenance={"simulator": "ankle-aan", "group": group,
                                  "subjects": self.subject_ids})
        return ts

    def summary(self) -> dict[str, Any]:
        """The issue's report summary (ep in degrees: mean over subjects of the mean |e_p|)."""
        lags = self.lags()
        has_control = len(self.strides["B"]) > self.n_subjects

        def control(trial: str) -> float | None:
            if not has_control:
                return None
            return float(np.mean(self.means(trial, "control")[:, 1]) * _DEG)

        falls = [row["strides"] for row in self.fall_response_table()]
        climbs = [row["strides"] for row in self.climb_back_table()]
        b, p = self.means("B"), self.means("P")
        pv = self.p_values()
        arms = {self.arm_name: _arm_entry(b, p)}
        for name, (ab, ap) in self.arms.items():
            arms[name] = {**_arm_entry(ab, ap), **_versus(b, p, ab, ap)}
        return {
            "subjects": self.n_subjects,
            "lag_strides": float(np.median(lags)) if lags else None,
            "tier_cap_hits": self.tier_cap_hits(),
            "ep_B_mean": float(np.mean(b[:, 1]) * _DEG),
            "ep_P_mean": float(np.mean(p[:, 1]) * _DEG),
            "p_ep": pv["e_p"],
            "control_ep_B_mean": control("B"),
            "control_ep_P_mean": control("P"),
            "fall_response_strides": float(np.median(falls)) if falls else None,
            "climb_back_median_strides": float(np.median(climbs)) if climbs else None,
            "erms_B_mean": float(np.mean(b[:, 2]) * _DEG),
            "erms_P_mean": float(np.mean(p[:, 2]) * _DEG),
            "p_erms": pv["e_rms"],
            "ephi_B_mean": float(np.mean(b[:, 0]) * 100.0),
            "ephi_P_mean": float(np.mean(p[:, 0]) * 100.0),
            "p_ephi": pv["e_phi"],
            "arms": arms,
        }


def _arm_entry(b: Array, p: Array) -> dict[str, Any]:
    """One arm's B / P means (e_p, e_rms in degrees, e_φ in % of the cycle), the rank-sum p of
    B against P (the paper's test, as ``p_ep``) and the Wilcoxon signed-rank p of the subjects'
    pairs (within subjects)."""
    from scipy.stats import ranksums, wilcoxon

    out: dict[str, Any] = {}
    for j, (key, scale) in enumerate((("ephi", 100.0), ("ep", _DEG), ("erms", _DEG))):
        out[f"{key}_B_mean"] = float(np.mean(b[:, j]) * scale)
        out[f"{key}_P_mean"] = float(np.mean(p[:, j]) * scale)
        out[f"p_{key}"] = float(ranksums(b[:, j], p[:, j]).pvalue)
        diff = p[:, j] - b[:, j]
        out[f"p_{key}_paired"] = (float(wilcoxon(b[:, j], p[:, j]).pvalue)
                                  if b.shape[0] >= 2 and np.any(diff != 0) else None)
    return out


def _versus(b: Array, p: Array, ab: Array, ap: Array) -> dict[str, Any]:
    """The learned controller against an arm, paired by subject: Wilcoxon signed-rank p of the
    B → P changes (P − B) of e_p and e_rms, and the mean difference (arm − learned, degrees)."""
    from scipy.stats import wilcoxon

    out: dict[str, Any] = {}
    for j, key in ((1, "ep"), (2, "erms")):
        d_l, d_a = p[:, j] - b[:, j], ap[:, j] - ab[:, j]
        diff = d_a - d_l
        out[f"{key}_change_minus_learned_deg"] = float(np.mean(diff) * _DEG)
        out[f"p_{key}_change_vs_learned"] = (float(wilcoxon(d_a, d_l).pvalue)
                                              if diff.size >= 2 and np.any(diff != 0) else None)
    return out


def run_arms(
    subjects: Sequence[int],
    *,
    seed: int,
    config: AnkleSimConfig,
    progress: Callable[[str], None] | None = None,
) -> dict[str, tuple[Array, Array]]:
    """The arms beside the learned controller, on the same subjects, noise streams and protocol
    (no control group): every width of :data:`ARM_WIDTHS_DEG` held fixed in one batch, and
    ``unassisted`` (the training trials transparent, the orthosis applying no torque). Returns
    name -> (B means, P means), each (N, 3) SI."""
    ids = [int(s) for s in subjects]
    n = len(ids)
    names = list(ARM_WIDTHS_DEG)
    pols = [FixedWidth(math.radians(ARM_WIDTHS_DEG[a])) for a in names for _ in ids]
    fixed = run_protocol(pols[0], n_subjects=n * len(names), seed=seed, config=config,
                         subjects=ids * len(names), control=False, policies=pols,
                         progress=progress)
    out: dict[str, tuple[Array, Array]] = {}
    b, p = fixed.means("B"), fixed.means("P")
    for k, a in enumerate(names):
        out[a] = (b[k * n:(k + 1) * n], p[k * n:(k + 1) * n])
    free = run_protocol(FixedWidth(0.0), n_subjects=n, seed=seed, config=config, subjects=ids,
                        control=False, assist_training=False, progress=progress)
    out["unassisted"] = (free.means("B"), free.means("P"))
    return out


def _rows(states: Array, extra: Array | None = None) -> Array:
    n = states.shape[0]
    out = np.full((n, 13), np.nan)
    out[:, :3] = states
    out[:, 3] = stride_cost(states) if n else []
    if extra is not None:
        out[:, 4:] = extra
    return out


def run_protocol(
    policy: Any,
    *,
    n_subjects: int = 8,
    seed: int = 0,
    config: AnkleSimConfig | None = None,
    subjects: Sequence[int] | None = None,
    control: bool = True,
    keep_walks: bool = False,
    progress: Callable[[str], None] | None = None,
    policies: Sequence[Any] | None = None,
    assist_training: bool = True,
) -> ProtocolResult:
    """Run B, T1…Tn, P for ``n_subjects`` learning subjects (+ the control group).

    ``policy``: a learner whose ``predict(S) -> d`` (rad) sets the width; an ADHDP additionally
    learns online (``config.online``). Each walker gets its own deep copy; an unfitted ADHDP is
    initialised (seeded) with the ankle state names and :data:`.problem.STATE_SCALE`.
    ``keep_walks`` keeps the sample arrays (recording bags). ``policies`` (one per walker,
    without a control group) gives each walker its own controller instead of copies of
    ``policy``; ``assist_training`` off walks the training trials transparent (the
    ``unassisted`` arm). Returns a :class:`ProtocolResult`.
    """
    cfg = config if config is not None else AnkleSimConfig()
    if n_subjects < 1:
        raise ConfigError(f"ankle-aan: n_subjects must be >= 1, got {n_subjects}")
    ids = list(range(n_subjects)) if subjects is None else [int(s) for s in subjects]
    if len(ids) != n_subjects:
        raise ConfigError(f"ankle-aan: {len(ids)} subject ids for {n_subjects} subjects")
    groups = [True] * n_subjects + ([False] * n_subjects if control else [])
    walker_ids = ids + (ids if control else [])
    n = len(walker_ids)
    if not getattr(policy, "is_fitted", True) and hasattr(policy, "initialize"):
        policy = copy.deepcopy(policy).initialize(
            list(STATE_NAMES), ACTION_NAMES[0], list(STATE_SCALE), state_units=list(STATE_UNITS),
            action_unit="rad")
    if policies is not None:
        if control or len(policies) != n:
            raise ConfigError(f"ankle-aan: policies must be one per walker ({n}) without a "
                              f"control group, got {len(policies)}")
        walkers = [copy.deepcopy(p) for p in policies]
    else:
        walkers = [copy.deepcopy(policy) for _ in range(n)]
    for p in walkers:
        if cfg.online and hasattr(p, "reset_goal"):
            p.reset_goal()
    batch = AnkleAANBatch(n, seed=seed, config=cfg, subjects=walker_ids, motor_learning=groups,
                          streams=[0] * n)
    ctl = _Controller(walkers, cfg.online)
    trials = ["B"] + [f"T{j + 1}" for j in range(cfg.n_train)] + ["P"]
    strides: dict[str, list[Array]] = {}
    stats: list[TrialStats] = []
    walks: dict[str, Walk] = {}
    say = progress or (lambda _msg: None)
    first_b = round((cfg.baseline_s - cfg.analysis_s) / cfg.dt_s)
    first_p = round((cfg.post_s - cfg.analysis_s) / cfg.dt_s)
    targets = np.empty((n, 101))
    natural = np.empty((n, 101))
    for trial in trials:
        say(f"ramp-up before {trial}")
        ramp = batch.walk(cfg.ramp_s)
        stats.append(TrialStats.of(f"ramp-{trial}", ramp, skip_s=cfg.ramp_s / 2
                                   if trial == "B" else 0.0))
        if keep_walks:
            walks[f"ramp-{trial}"] = ramp
        say(f"trial {trial}")
        if trial in ("B", "P") or not assist_training:
            dur = {"B": cfg.baseline_s, "P": cfg.post_s}.get(trial, cfg.train_s)
            w = batch.walk(dur)
            first = {"B": first_b, "P": first_p}.get(trial, 0)
            if trial == "B":
                natural = np.stack([natural_pattern(w.phase_rad[i], w.theta_rad[i], first)
                                    for i in range(n)])
                targets = batch.set_target(natural)
            strides[trial] = [
                _rows(stride_states(w.phase_rad[i], w.theta_rad[i], w.heel_strikes[i],
                                    targets[i], cfg.toe_off_frac, first)[0])
                for i in range(n)
            ]
        else:
            before = [len(u) for u in ctl.uc]
            ctl.new_trial()
            w = batch.walk(cfg.train_s, assist=True, controller=ctl)
            log = w.strides
            walker = np.asarray(log.walker, dtype=np.int64)
            st = np.asarray(log.state, dtype=np.float64).reshape(-1, 3)
            dd = np.asarray(log.d_rad, dtype=np.float64)
            amin = np.asarray(log.ankle_min_rad, dtype=np.float64)
            amax = np.asarray(log.ankle_max_rad, dtype=np.float64)
            tmax = np.asarray(log.torque_max_nm, dtype=np.float64)
            rows = []
            for i in range(n):
                m = walker == i
                uc = np.asarray(ctl.uc[i][before[i]:], dtype=np.float64)
                tier = np.asarray(ctl.tier[i][before[i]:], dtype=np.float64)
                cap = np.asarray(ctl.capped[i][before[i]:], dtype=np.float64)
                da = np.asarray(ctl.d_actor[i][before[i]:], dtype=np.float64)
                val = np.asarray(ctl.value[i][before[i]:], dtype=np.float64)
                extra = np.column_stack([dd[m], uc, tier, cap, da, amin[m], amax[m], tmax[m],
                                         val])
                rows.append(_rows(st[m], extra))
            strides[trial] = rows
        stats.append(TrialStats.of(trial, w))
        if keep_walks:
            walks[trial] = w
    zeta = (tuple(float(z) for z in policy.new_tier_law().zeta)
            if hasattr(policy, "new_tier_law") else (10.0, 20.0, 30.0))
    return ProtocolResult(
        n_subjects=n_subjects, subject_ids=ids, trials=trials, config=cfg, strides=strides,
        stats=stats, targets=targets, natural=natural, walks=walks, zeta=zeta,
        arm_name="adhdp" if type(policy).__name__ == "ADHDP" else "policy",
    )
