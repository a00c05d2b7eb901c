"""``ankle-aan``: treadmill walkers with an impaired ankle, a powered orthosis, an AAN controller.

papers/rl-aan-gait-training-adhdp.txt. The physics core :class:`AnkleAANBatch` advances E walkers in
lock step at the high-level controller rate (100 Hz, ``dt_s``); per sample:

- **gait**: each walker's true phase ψ ∈ [0, 1) advances by dt / T_k; the stride period T_k varies
  from stride to stride (AR(1), coefficient of variation ``stride_cv``) around the subject's own;
- **foot sensor**: a heel insole signal (loaded from heel strike to heel off, noise
  ``fsr_noise``); heel strikes are detected causally by a Schmitt trigger on it;
- **phase estimator** (eq. 2–3): :class:`gaitdata.gait.AdaptiveOscillatorBank` on the measured
  ankle angle, aligned at the detected heel strikes; its phase φ_a times the reference;
- **orthosis**: in assist mode, during swing (φ_a/2π ≥ ``toe_off_frac``) the impedance law of
  eq. 1 (:func:`impedance_torque`, deadband 2°, |τ| < τ_max = 5 N·m) pulls towards
  the reference θ_sr(φ_a) (eq. 4); in transparent mode it applies no torque;
- **ankle**: the limb follows the subject's intended angle θ_int deflected by the orthosis torque
  through the subject's swing-ankle stiffness k (quasi-static impedance, first-order lag
  ``limb_tau_s``): dθ/dt = (θ_int + τ/k + n_motor − θ) / τ_limb; the encoder adds ``sensor_noise``.

**The subject** (the effect under study must come from here, not from the metrics):

- *impaired dorsiflexion*: the natural pattern is Winter's ankle curve (per-subject amplitude and
  offset) with a swing hump and late swing lowered by ``impairment_deg`` (foot drop), so the
  eq. 4 target (30 % of the stance-to-swing peak difference) asks for 3–5° more dorsiflexion;
- the intended pattern adds the subject's own dorsiflexion c·G(ψ) around its swing peak; c is
  limited by the subject's capacity (``capacity_deg``, c_max·tanh(c/c_max)) and varies stride to
  stride (``peak_noise_deg``);
- *motor learning with slacking and retention* — the two-state error-driven model of motor
  adaptation (Smith et al. 2006, as used for robot-assisted gait by Emken et al. 2007, the paper's
  ref. [3]): at each true heel strike, with e = target swing peak − actual swing peak of the stride,
  c_fast ← a_f·c_fast + b_f·e, c_slow ← a_s·c_slow + b_s·e, c = c_fast + c_slow. The error is felt
  only while the force field is on (training); in transparent walking e = 0 and both states decay
  at their retention rates. Assistance that removes the error removes the drive, and the forgetting
  terms then lower the subject's own contribution: *slacking*. The slow state carries learning
  across trials and into P (retention). ``motor_learning=False`` (the control group) sets b_s = 0:
  the fast, within-trial effort remains, nothing is retained.

Subject ids name the same person for every seed (parameters from
``SeedSequence(population_seed, spawn_key=(id,))``); ``seed`` drives the variability streams,
per subject, so a batch equals one-subject runs (a repeated id gets the next stream unless
``streams`` names the stream of each walker: the protocol's control group walks on the same
streams as the learning group, a paired design).
"""

from __future__ import annotations

import csv
import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field, fields
from importlib import resources
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gaitdata.errors import ConfigError
from gaitdata.gait import AdaptiveOscillatorBank, cycle_state
from gaitdata.options import refuse, unknown_keys
from replay.systems.ankle_aan.problem import (
    ANKLE_RANGE_RAD,
    DEADBAND_RAD,
    TAU_MAX_NM,
    stride_cost,
)
from replay.systems.ankle_aan.targets import orthosis_target

__all__ = [
    "GRID",
    "AnkleAANBatch",
    "AnkleSimConfig",
    "StrideBatch",
    "StrideController",
    "StrideLog",
    "Walk",
    "WidthRunner",
    "impedance_torque",
    "natural_pattern",
    "normative_ankle_curve",
    "stride_states",
]

Array = NDArray[np.float64]
_DEG = math.pi / 180.0
TWO_PI = 2.0 * math.pi
GRID = np.linspace(0.0, 1.0, 101)
"""Phase grid (fraction of the cycle, 0 … 1 inclusive) of natural patterns and references."""
_FINE = 1000


def impedance_torque(
    dtheta_rad: ArrayLike,
    d_rad: ArrayLike,
    tau_max_nm: float = TAU_MAX_NM,
    deadband_rad: float = DEADBAND_RAD,
) -> NDArray[np.float64]:
    """Orthosis torque of eq. 1 (N·m), towards the reference: Δθ = θ_sr − θ_sm (rad), d > 0 (rad).

    τ = sign(Δθ̃)·τ_max·[1 − exp(−(Δθ̃/d)²)], Δθ̃ = sign(Δθ)(|Δθ| − θ_db) outside the deadband and 0
    inside (eq. 1b). Eq. 1a gives the magnitude; the sign makes the field pull towards the
    reference. |τ| < τ_max always.
    """
    dth = np.asarray(dtheta_rad, dtype=np.float64)
    d = np.asarray(d_rad, dtype=np.float64)
    excess = np.maximum(np.abs(dth) - deadband_rad, 0.0)
    return np.asarray(np.sign(dth) * tau_max_nm * (1.0 - np.exp(-((excess / d) ** 2))))


def normative_ankle_curve(
    cadence: str = "natural",
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Winter's normative ankle angle over the stride (embedded table, 2 % steps).

    Returns ``(t_frac, ankle_rad_mean, ankle_rad_sd)``, each (51,): time as a fraction of the cycle
    from heel strike, ankle angle in rad (dorsiflexion positive).
    """
    text = resources.files("gaitdata").joinpath("data/winter_joint_angles.csv").read_text()
    lines = [ln for ln in text.splitlines() if ln and not ln.startswith("#")]
    rows = [
        (float(r["percent_stride"]), float(r["ankle_deg_mean"]), float(r["ankle_deg_sd"]))
        for r in csv.DictReader(lines)
        if r["cadence"] == cadence
    ]
    if not rows:
        raise KeyError(f"unknown cadence {cadence!r}: expected slow, natural or fast")
    arr = np.asarray(rows, dtype=np.float64)
    return arr[:, 0] / 100.0, np.deg2rad(arr[:, 1]), np.deg2rad(arr[:, 2])


@dataclass(frozen=True)
class AnkleSimConfig:
    """Options of the ``ankle-aan`` simulator (``--set key=value``); SI unless the name says deg.

    ``osc_nu_omega`` / ``osc_eta``: the estimator's frequency and amplitude gains (ν_ω = 20, the
    pool's default, did not lock here when the initial frequency was 3 % off: it drifted to
    0.64 Hz against 0.88 Hz; ν_ω = 5 locked to < 1 % phase error on the clean curve).

    Protocol durations (s): ``ramp_s`` before every trial (transparent), ``baseline_s`` (B),
    ``train_s`` per training trial (T1–T3, ``n_train``), ``post_s`` (P); B and P are analysed over
    their last ``analysis_s``; ``online`` learning of the ADHDP during T.
    """

    dt_s: float = 0.01
    population_seed: int = 14
    subject_spread: float = 1.0
    stride_s: float = 1.1
    stride_cv: float = 0.025
    stride_ar: float = 0.6
    stance_frac: float = 0.60
    toe_off_frac: float = 0.60
    peak_noise_deg: float = 0.5
    effort_drift_deg: float = 0.0
    effort_drift_ar: float = 0.95
    motor_noise_deg: float = 0.2
    sensor_noise_deg: float = 0.05
    fsr_noise: float = 0.03
    limb_tau_s: float = 0.03
    stiffness_nm_per_rad: float = 12.0
    impairment_deg: tuple[float, float] = (6.0, 10.0)
    capacity_deg: tuple[float, float] = (4.0, 7.0)
    fast_retention: float = 0.9
    fast_rate: float = 0.03
    slow_retention: float = 0.999
    slow_rate: float = 0.004
    motor_learning: bool = True
    tau_max_nm: float = 5.0
    deadband_deg: float = 2.0
    k_frac: float = 0.3
    sigma: float = 0.06
    ankle_range_deg: tuple[float, float] = (math.degrees(ANKLE_RANGE_RAD[0]),
                                            math.degrees(ANKLE_RANGE_RAD[1]))
    phase_lock_tol: float = 0.05
    osc_nu_omega: float = 5.0
    osc_eta: float = 2.0
    ramp_s: float = 30.0
    baseline_s: float = 180.0
    train_s: float = 300.0
    n_train: int = 3
    post_s: float = 180.0
    analysis_s: float = 60.0
    online: bool = True

    def __post_init__(self) -> None:
        problems = []
        positive = ("dt_s", "osc_nu_omega", "osc_eta", "stride_s", "limb_tau_s",
                    "stiffness_nm_per_rad", "tau_max_nm",
                    "sigma", "ramp_s", "baseline_s", "train_s", "post_s", "analysis_s")
        for name in positive:
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                problems.append(f"ankle-aan: {name} must be a positive number, got {v!r}")
        for name in ("stride_cv", "peak_noise_deg", "motor_noise_deg", "sensor_noise_deg",
                     "fsr_noise", "deadband_deg", "subject_spread", "fast_rate", "slow_rate",
                     "effort_drift_deg"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                problems.append(f"ankle-aan: {name} must be a number >= 0, got {v!r}")
        for name in ("stride_ar", "fast_retention", "slow_retention", "k_frac",
                     "effort_drift_ar"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and 0 <= v <= 1):
                problems.append(f"ankle-aan: {name} must be in [0, 1], got {v!r}")
        for name in ("stance_frac", "toe_off_frac", "phase_lock_tol"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and 0 < v < 1):
                problems.append(f"ankle-aan: {name} must be in (0, 1), got {v!r}")
        for name in ("impairment_deg", "capacity_deg", "ankle_range_deg"):
            v = getattr(self, name)
            if len(v) != 2 or not v[0] <= v[1]:
                problems.append(f"ankle-aan: {name} must be a (low, high) pair, got {v!r}")
        if self.capacity_deg[0] <= 0:
            problems.append("ankle-aan: capacity_deg must be positive")
        if not (isinstance(self.n_train, int) and self.n_train >= 1):
            problems.append(f"ankle-aan: n_train must be an integer >= 1, got {self.n_train!r}")
        if self.analysis_s > min(self.baseline_s, self.post_s):
            problems.append("ankle-aan: analysis_s must not exceed baseline_s and post_s")
        if problems:
            raise ConfigError(problems)

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> AnkleSimConfig:
        """A config from ``{name: value}`` (TOML / ``--set``); unknown keys are errors."""
        known = {f.name: f for f in fields(cls)}
        refuse(unknown_keys("ankle-aan", sorted(values), known, expected="expected one of",
                            order=False))
        clean: dict[str, Any] = {}
        for k, v in values.items():
            default = getattr(cls, k)
            if isinstance(default, tuple):
                clean[k] = tuple(float(x) for x in v)
            elif isinstance(default, bool):
                if not isinstance(v, bool):
                    raise ConfigError(f"ankle-aan: {k} must be true or false, got {v!r}")
                clean[k] = v
            elif isinstance(default, int):
                clean[k] = int(v) if isinstance(v, int | float) and float(v).is_integer() else v
            else:
                clean[k] = float(v) if isinstance(v, int | float) else v
        return cls(**clean)

    def as_dict(self) -> dict[str, Any]:
        """JSON values."""
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}


class StrideController(Protocol):
    """What the batch calls in assist mode, per walker ``i``: the width d (rad) for its first
    stride, then after every detected stride its state S (3,) SI and cost r (eq. 5–6)."""

    def start(self, i: int) -> float: ...

    def stride(self, i: int, state: Array, cost: float) -> float: ...


@dataclass
class StrideLog:
    """Per detected stride of a walk in assist mode: walker, end sample, state, cost, the width
    in force during it (rad), the stride's ankle minimum / maximum (rad) and max |τ| (N·m)."""

    walker: list[int] = field(default_factory=list)
    end: list[int] = field(default_factory=list)
    state: list[Array] = field(default_factory=list)
    cost: list[float] = field(default_factory=list)
    d_rad: list[float] = field(default_factory=list)
    ankle_min_rad: list[float] = field(default_factory=list)
    ankle_max_rad: list[float] = field(default_factory=list)
    torque_max_nm: list[float] = field(default_factory=list)


@dataclass
class Walk:
    """The samples of one walk (E walkers, n samples at ``dt_s``).

    ``theta_rad`` measured ankle angle, ``phase_rad`` estimated aligned phase φ_a, ``true_phase``
    (cycles, 0–1), ``torque_nm``, ``ref_rad`` (NaN outside swing or in transparent mode),
    ``fsr`` heel insole signal (body-weight fraction), ``d_rad`` width in force (NaN when
    transparent), all (E, n); ``heel_strikes`` per walker the detected heel-strike sample indices;
    ``strides`` (assist mode) the per-stride log.
    """

    dt_s: float
    assist: bool
    theta_rad: Array
    phase_rad: Array
    true_phase: Array
    torque_nm: Array
    ref_rad: Array
    fsr: Array
    d_rad: Array
    heel_strikes: list[NDArray[np.int64]]
    strides: StrideLog

    @property
    def n_samples(self) -> int:
        return int(self.theta_rad.shape[1])

    def phase_error(self) -> Array:
        """Per sample wrap(φ_a − 2πψ) / 2π (fraction of the cycle), (E, n)."""
        e = (self.phase_rad - TWO_PI * self.true_phase + math.pi) % TWO_PI - math.pi
        return np.asarray(e / TWO_PI)


def stride_states(
    phase_rad: Array, theta_rad: Array, heel_strikes: NDArray[np.int64], target: Array,
    toe_off_frac: float = 0.6, first_sample: int = 0,
) -> tuple[Array, NDArray[np.int64]]:
    """S = [e_φ, e_p, e_rms] (eq. 5) of every stride between consecutive detected heel strikes.

    One walker: ``phase_rad`` / ``theta_rad`` (n,), ``heel_strikes`` sample indices, ``target``
    (101,) θ_sr on :data:`GRID`; each sample is placed on the cycle by the estimated phase
    (t = φ_a/2π) — the strides are timed by the oscillator, as on the device. Strides starting
    before ``first_sample`` are skipped. Returns ``(states (C, 3), end sample (C,))``.
    """
    hs = np.asarray(heel_strikes, dtype=np.int64)
    out, ends = [], []
    for a, b in itertools.pairwise(hs.tolist()):
        if a < first_sample or b - a < 10:
            continue
        t = phase_rad[a:b] / TWO_PI
        ref = np.interp(t, GRID, target)
        out.append(cycle_state(t, theta_rad[a:b], ref, toe_off_frac))
        ends.append(b)
    return np.asarray(out, dtype=np.float64).reshape(-1, 3), np.asarray(ends, dtype=np.int64)


def natural_pattern(phase_rad: Array, theta_rad: Array, first_sample: int = 0) -> Array:
    """The mean ankle angle per phase bin (101 points on :data:`GRID`, periodic): the
    subject's natural pattern from transparent walking (Sec. III-B), binned by estimated phase."""
    t = (phase_rad[first_sample:] / TWO_PI) % 1.0
    q = theta_rad[first_sample:]
    bins = np.minimum((t * 100.0).round().astype(np.int64) % 100, 99)
    total = np.bincount(bins, weights=q, minlength=100)
    count = np.bincount(bins, minlength=100)
    if np.any(count == 0):
        raise ConfigError("natural pattern: some phase bins hold no sample; walk longer")
    mean = total / count
    return np.append(mean, mean[0])


def _bump(t: Array, centre: float, sigma: float) -> Array:
    d = (t - centre + 0.5) % 1.0 - 0.5
    return np.asarray(np.exp(-(d**2) / (2.0 * sigma**2)))


def _window(t: Array, lo: float, hi: float, edge: float) -> Array:
    """A smooth periodic window: ~1 on [lo, hi] (hi may exceed 1), edges of width ``edge``."""
    out = np.zeros_like(t)
    for shift in (-1.0, 0.0, 1.0):
        tt = t + shift
        out += 1.0 / (1.0 + np.exp(-(tt - lo) / edge)) / (1.0 + np.exp((tt - hi) / edge))
    return np.minimum(out, 1.0)


class _Noise:
    """Per-walker standard-normal blocks (E, block, k), refilled from each walker's own stream."""

    def __init__(self, rngs: list[np.random.Generator], k: int, block: int = 2048) -> None:
        self.rngs, self.k, self.block = rngs, k, block
        self._fill()

    def _fill(self) -> None:
        self.buf = np.stack([r.standard_normal((self.block, self.k)) for r in self.rngs])
        self.pos = 0

    def next(self) -> Array:
        if self.pos == self.block:
            self._fill()
        z = self.buf[:, self.pos, :]
        self.pos += 1
        return z


class AnkleAANBatch:
    """E simulated walkers with the orthosis (see the module docstring). Stateful: :meth:`walk`
    continues from the previous call (phase, ankle, estimator, motor memory)."""

    def __init__(
        self,
        n: int = 1,
        *,
        seed: int = 0,
        config: AnkleSimConfig | None = None,
        subjects: Sequence[int] | None = None,
        motor_learning: Sequence[bool] | None = None,
        streams: Sequence[int] | None = None,
    ) -> None:
        ids = list(range(int(n))) if subjects is None else [int(s) for s in subjects]
        if len(ids) != n or n < 1 or min(ids) < 0:
            raise ConfigError(
                f"ankle-aan: {len(ids)} subject ids for n={n}; give one id >= 0 per walker"
            )
        self.config = config if config is not None else AnkleSimConfig()
        self.n = int(n)
        self.seed = int(seed)
        self.subject_ids = ids
        learn = ([self.config.motor_learning] * self.n if motor_learning is None
                 else [bool(v) for v in motor_learning])
        if len(learn) != self.n:
            raise ConfigError(f"ankle-aan: motor_learning has {len(learn)} flags for n={n}")
        self.motor_learning = np.asarray(learn, dtype=bool)
        if streams is not None and len(streams) != self.n:
            raise ConfigError(f"ankle-aan: streams has {len(streams)} entries for n={n}")
        self._streams = None if streams is None else [int(v) for v in streams]
        self._sample_subjects()
        self.reset()

    # -- subjects ---------------------------------------------------------------------------
    def _sample_subjects(self) -> None:
        cfg = self.config
        u = np.empty((self.n, 9))
        for i, sid in enumerate(self.subject_ids):
            ss = np.random.SeedSequence(cfg.population_seed, spawn_key=(sid,))
            u[i] = np.random.default_rng(ss).uniform(-1.0, 1.0, size=9)
        u *= cfg.subject_spread
        half = (u + 1.0) / 2.0  # 0 … 1 for ranges
        self.stride_s = cfg.stride_s * (1.0 + 0.06 * u[:, 0])
        self.amp = 1.0 + 0.1 * u[:, 1]
        self.offset_rad = 1.0 * _DEG * u[:, 2]
        lo, hi = cfg.impairment_deg
        self.impairment_rad = (lo + (hi - lo) * half[:, 3]) * _DEG
        lo, hi = cfg.capacity_deg
        self.capacity_rad = (lo + (hi - lo) * half[:, 4]) * _DEG
        self.stiffness = cfg.stiffness_nm_per_rad * np.exp(0.3 * u[:, 5])
        self.fast_rate = cfg.fast_rate * np.exp(0.3 * u[:, 6])
        self.slow_rate = cfg.slow_rate * np.exp(0.4 * u[:, 7]) * self.motor_learning
        self.hump_rad = (2.5 + 0.5 * u[:, 8]) * _DEG
        t, q, _ = normative_ankle_curve()
        fine = np.linspace(0.0, 1.0, _FINE + 1)
        winter = np.interp(fine, t, q, period=1.0)
        self.swing_peak_frac = 0.85
        nat = (self.amp[:, None] * winter[None, :] + self.offset_rad[:, None]
               + self.hump_rad[:, None] * _bump(fine, 0.85, 0.045)[None, :]
               - self.impairment_rad[:, None] * _window(fine, 0.74, 1.03, 0.012)[None, :])
        self._nat_fine = nat  # (E, _FINE + 1) on the fine grid, periodic
        self._own_shape = _bump(fine, self.swing_peak_frac, cfg.sigma)
        self._fine = fine

    def natural_curve(self) -> Array:
        """Each walker's true natural pattern on :data:`GRID`, (E, 101) rad."""
        return np.asarray(self._nat_fine[:, :: _FINE // 100])

    def reset(self) -> None:
        """Restart: phase 0, ankle on its natural pattern, estimator and motor memory cleared."""
        cfg = self.config
        self.psi = np.zeros(self.n)
        self.period = self.stride_s.copy()
        self._period_z = np.zeros(self.n)
        self.theta = self._nat_fine[:, 0].copy()
        self.c_fast = np.zeros(self.n)
        self.c_slow = np.zeros(self.n)
        self.stride_amp = np.zeros(self.n)
        self.motor_z = np.zeros(self.n)
        self.swing_peak = np.full(self.n, -np.inf)
        self.target: Array | None = None
        self.target_peak = np.full(self.n, np.nan)
        self.bank = AdaptiveOscillatorBank(self.n, freq_hz=1.0 / cfg.stride_s,
                                           nu_omega=cfg.osc_nu_omega, eta=cfg.osc_eta)
        self._armed = np.zeros(self.n, dtype=bool)
        self.t_samples = 0
        rngs = [np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(sid, occ)))
                for occ, sid in self._occurrences()]
        self._noise = _Noise(rngs, 5)
        self.drift = np.zeros(self.n)
        self._drift_rngs = [
            np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(sid, occ, 1)))
            for occ, sid in self._occurrences()]
        self.true_strides = 0
        self._at_heel_strike = False

    def _occurrences(self) -> list[tuple[int, int]]:
        if self._streams is not None:
            return list(zip(self._streams, self.subject_ids, strict=True))
        seen: dict[int, int] = {}
        out = []
        for sid in self.subject_ids:
            out.append((seen.get(sid, 0), sid))
            seen[sid] = seen.get(sid, 0) + 1
        return out

    def set_target(self, natural: Array) -> Array:
        """The orthosis reference θ_sr of eq. 4 from measured natural patterns (E, 101) on
        :data:`GRID`: K = ``k_frac`` × |stance peak − swing peak| (dorsiflexion added), φ_μ the
        swing peak. Returns and keeps the targets (E, 101)."""
        cfg = self.config
        nat = np.asarray(natural, dtype=np.float64)
        out = np.empty_like(nat)
        swing = cfg.toe_off_frac <= GRID
        for i in range(self.n):
            k = cfg.k_frac * abs(float(nat[i, ~swing].max() - nat[i, swing].max()))
            out[i] = orthosis_target(GRID, nat[i], toe_off_frac=cfg.toe_off_frac,
                                     sigma=cfg.sigma, amplitude=k)
        self.target = out
        self.target_peak = out[:, swing].max(axis=1)
        return out

    # -- the walk ----------------------------------------------------------------------------
    def walk(
        self,
        duration_s: float,
        *,
        assist: bool = False,
        controller: StrideController | None = None,
        max_strides: int | None = None,
    ) -> Walk:
        """Walk ``duration_s`` seconds, transparent or with the orthosis assisting (then a
        target must be set and ``controller`` gives d per stride). Returns the samples.

        ``max_strides`` (one walker only, assist mode): stop at the heel strike that completes
        that many logged strides; the next assisting walk then starts on that stride boundary
        (the gymnasium Env steps one stride at a time this way)."""
        cfg = self.config
        if assist and (self.target is None or controller is None):
            raise ConfigError("ankle-aan: assist mode needs set_target(...) and a controller")
        if max_strides is not None and (self.n != 1 or not assist):
            raise ConfigError("ankle-aan: max_strides needs one walker in assist mode")
        n_steps = round(duration_s / cfg.dt_s)
        e = self.n
        dt = cfg.dt_s
        shp = (e, n_steps)
        rec = {k: np.full(shp, np.nan) for k in
               ("theta", "phase", "psi", "tau", "ref", "fsr", "d")}
        hs_lists: list[list[int]] = [[] for _ in range(e)]
        log = StrideLog()
        d = np.full(e, np.nan)
        started = np.zeros(e, dtype=bool)
        last_hs = np.full(e, -1, dtype=np.int64)
        if assist:
            assert controller is not None
            for i in range(e):
                d[i] = controller.start(i)
            if self._at_heel_strike:
                started[:] = True
                last_hs[:] = 0
        self._at_heel_strike = False
        stop = False
        deadband = cfg.deadband_deg * _DEG
        motor_sd = cfg.motor_noise_deg * _DEG
        sensor_sd = cfg.sensor_noise_deg * _DEG
        peak_sd = cfg.peak_noise_deg * _DEG
        alpha_m = 0.95
        rows = np.arange(e)
        tgt = self.target
        for k in range(n_steps):
            z = self._noise.next()
            # true gait phase and the subject's stride-level update at true heel strikes
            self.psi += dt / self.period
            wrapped = self.psi >= 1.0
            if wrapped.any():
                self._true_heel_strike(wrapped, assist, z[:, 0], z[:, 1], peak_sd)
            psi = self.psi
            fi = np.minimum((psi * _FINE).astype(np.int64), _FINE - 1)
            fr = psi * _FINE - fi
            nat = self._nat_fine[rows, fi] * (1 - fr) + self._nat_fine[rows, fi + 1] * fr
            shape = self._own_shape[fi] * (1 - fr) + self._own_shape[fi + 1] * fr
            own = self.capacity_rad * np.tanh((self.c_fast + self.c_slow) / self.capacity_rad)
            theta_int = nat + (own + self.stride_amp) * shape
            self.motor_z = alpha_m * self.motor_z + math.sqrt(1 - alpha_m**2) * z[:, 2]
            # foot sensor and heel-strike detection (Schmitt trigger)
            fsr = _heel_load(psi, cfg.stance_frac) + cfg.fsr_noise * z[:, 3]
            hs = self._armed & (fsr >= 0.5)
            self._armed = np.where(hs, False, self._armed | (fsr < 0.2))
            theta_m = self.theta + sensor_sd * z[:, 4]
            phase = self.bank.update(theta_m, dt, hs)
            # orthosis: eq. 1 in swing, towards θ_sr(φ_a)
            tau = np.zeros(e)
            ref = np.full(e, np.nan)
            if assist:
                assert tgt is not None
                tf = phase / TWO_PI
                gi = np.minimum((tf * 100.0).astype(np.int64), 99)
                gf = tf * 100.0 - gi
                r_all = tgt[rows, gi] * (1 - gf) + tgt[rows, gi + 1] * gf
                swing = (tf >= cfg.toe_off_frac) & started
                ref = np.where(swing, r_all, np.nan)
                tau = np.where(swing, impedance_torque(np.where(swing, r_all - theta_m, 0.0),
                                                       np.where(np.isfinite(d), d, 1.0),
                                                       cfg.tau_max_nm, deadband), 0.0)
            # ankle: quasi-static impedance with a first-order lag
            self.theta += dt / cfg.limb_tau_s * (
                theta_int + tau / self.stiffness + motor_sd * self.motor_z - self.theta)
            swing_true = psi >= cfg.stance_frac
            self.swing_peak = np.where(swing_true, np.maximum(self.swing_peak, self.theta),
                                       self.swing_peak)
            rec["theta"][:, k] = theta_m
            rec["phase"][:, k] = phase
            rec["psi"][:, k] = psi
            rec["tau"][:, k] = tau
            rec["ref"][:, k] = ref
            rec["fsr"][:, k] = fsr
            rec["d"][:, k] = d
            if hs.any():
                for i in np.flatnonzero(hs).tolist():
                    hs_lists[i].append(k)
                    if assist and controller is not None and started[i] and last_hs[i] >= 0:
                        a = int(last_hs[i])
                        t = rec["phase"][i, a:k] / TWO_PI
                        refc = np.interp(t, GRID, tgt[i])  # type: ignore[index]
                        s = cycle_state(t, rec["theta"][i, a:k], refc, cfg.toe_off_frac)
                        c = float(stride_cost(s))
                        log.walker.append(int(i))
                        log.end.append(k)
                        log.state.append(s)
                        log.cost.append(c)
                        log.d_rad.append(float(d[i]))
                        th_s = rec["theta"][i, a : k + 1]
                        log.ankle_min_rad.append(float(th_s.min()))
                        log.ankle_max_rad.append(float(th_s.max()))
                        log.torque_max_nm.append(float(np.abs(rec["tau"][i, a : k + 1]).max()))
                        d[i] = controller.stride(int(i), s, c)
                    started[i] = True
                    last_hs[i] = k
                if max_strides is not None and len(log.walker) >= max_strides:
                    stop = True
            if stop:
                n_steps = k + 1
                self._at_heel_strike = True
                rec = {key: v[:, : k + 1] for key, v in rec.items()}
                break
        self.t_samples += n_steps
        return Walk(
            dt_s=dt, assist=assist, theta_rad=rec["theta"], phase_rad=rec["phase"],
            true_phase=rec["psi"], torque_nm=rec["tau"], ref_rad=rec["ref"], fsr=rec["fsr"],
            d_rad=rec["d"], heel_strikes=[np.asarray(h, dtype=np.int64) for h in hs_lists],
            strides=log,
        )

    def _true_heel_strike(self, w: NDArray[np.bool_], assist: bool, z_period: Array,
                          z_amp: Array, peak_sd: float) -> None:
        cfg = self.config
        self.psi[w] -= 1.0
        self.true_strides += 1
        # motor adaptation from the stride just finished (the error is felt only with the field on)
        if assist:
            err = np.where(np.isfinite(self.target_peak) & np.isfinite(self.swing_peak),
                           self.target_peak - self.swing_peak, 0.0)
        else:
            err = np.zeros(self.n)
        self.c_fast = np.where(w, cfg.fast_retention * self.c_fast + self.fast_rate * err,
                               self.c_fast)
        self.c_slow = np.where(w, cfg.slow_retention * self.c_slow + self.slow_rate * err,
                               self.c_slow)
        self.swing_peak = np.where(w, -np.inf, self.swing_peak)
        # cadence variability: AR(1) on the stride period
        a = cfg.stride_ar
        znew = a * self._period_z + math.sqrt(1 - a * a) * z_period
        self._period_z = np.where(w, znew, self._period_z)
        self.period = np.where(w, self.stride_s * (1.0 + cfg.stride_cv * self._period_z),
                               self.period)
        amp = peak_sd * z_amp
        if cfg.effort_drift_deg > 0:
            a = cfg.effort_drift_ar
            z = np.array([r.standard_normal() for r in self._drift_rngs])
            self.drift = np.where(w, a * self.drift + math.sqrt(1 - a * a) * z, self.drift)
            amp = amp + cfg.effort_drift_deg * _DEG * self.drift
        self.stride_amp = np.where(w, amp, self.stride_amp)


def _heel_load(psi: Array, stance_frac: float) -> Array:
    """Heel insole load (fraction of body weight): rises over the first 2 % of the cycle, falls
    around heel off (half the stance), zero in swing."""
    rise = np.minimum(psi / 0.02, 1.0)
    off = 0.55 * stance_frac
    fall = np.maximum(np.minimum((off + 0.05 - psi) / 0.1, 1.0), 0.0)
    return np.asarray(rise * fall)



class _Hold:
    """A controller holding one width per walker (the batched runner's)."""

    def __init__(self, d: Array) -> None:
        self.d = d

    def start(self, i: int) -> float:
        return float(self.d[i])

    def stride(self, i: int, state: Array, cost: float) -> float:
        return float(self.d[i])


@dataclass
class StrideBatch:
    """:meth:`WidthRunner.run` output: per walker and stride ``state`` (E, C, 3) SI, ``cost``
    (E, C), ``finite`` (E, C); ``max_torque_nm`` and ankle ``min_rad`` / ``max_rad`` (E,)."""

    state: Array
    cost: Array
    finite: NDArray[np.bool_]
    max_torque_nm: Array
    ankle_min_rad: Array
    ankle_max_rad: Array


class WidthRunner:
    """Batched runner for fast validation: E walkers (a ramp-up and a transparent baseline build
    each one's eq. 4 target on construction), then :meth:`run` walks ``n_strides`` assisted
    strides with a width d per walker held fixed — the generic "settings -> per-cycle state" view
    of the system (the protocol with learning is :func:`.protocol.run_protocol`).
    """

    def __init__(self, n: int, *, seed: int = 0, config: AnkleSimConfig | None = None,
                 subjects: Sequence[int] | None = None, baseline_s: float = 40.0) -> None:
        self.batch = AnkleAANBatch(n, seed=seed, config=config, subjects=subjects)
        cfg = self.batch.config
        self.batch.walk(cfg.ramp_s)
        base = self.batch.walk(baseline_s)
        first = base.n_samples // 2
        self.batch.set_target(np.stack([natural_pattern(base.phase_rad[i], base.theta_rad[i],
                                                        first) for i in range(n)]))

    def run(self, d_rad: Any, n_strides: int = 10) -> StrideBatch:
        """Walk until every walker logged ``n_strides`` strides at widths ``d_rad`` (E,) or (E, 1)
        rad; strides beyond the first ``n_strides`` of a walker are dropped (NaN-padded if a walk
        was lost)."""
        e = self.batch.n
        d = np.asarray(d_rad, dtype=np.float64).reshape(e)
        if not np.all(np.isfinite(d)) or np.any(d <= 0):
            raise ConfigError("ankle-aan: widths d must be finite and > 0 rad")
        cfg = self.batch.config
        w = self.batch.walk((n_strides + 1.5) * cfg.stride_s * 1.15, assist=True,
                            controller=_Hold(d))
        log = w.strides
        walker = np.asarray(log.walker, dtype=np.int64)
        st = np.asarray(log.state, dtype=np.float64).reshape(-1, 3)
        cost = np.asarray(log.cost, dtype=np.float64)
        state = np.full((e, n_strides, 3), np.nan)
        costs = np.full((e, n_strides), np.nan)
        for i in range(e):
            m = np.flatnonzero(walker == i)[:n_strides]
            state[i, : m.size] = st[m]
            costs[i, : m.size] = cost[m]
        return StrideBatch(
            state=state, cost=costs, finite=np.all(np.isfinite(state), axis=2),
            max_torque_nm=np.nanmax(np.abs(w.torque_nm), axis=1),
            ankle_min_rad=np.nanmin(w.theta_rad, axis=1),
            ankle_max_rad=np.nanmax(w.theta_rad, axis=1),
        )
