"""A human–prosthesis knee simulator with 4-phase FSM impedance control, vectorised over subjects.

The model (integrated per subject and gait cycle)
=================================================

A gait cycle runs from heel strike to the next heel strike and is integrated with a *fixed* number
of steps ``n_steps = ceil(fs_hz * max_cycle_s)`` (625 by default) by semi-implicit Euler, so each
subject's cycle duration ``T_c`` sets its own step ``dt = T_c / n_steps`` (>= ``fs_hz``, 500 Hz by
default) and the whole batch advances in lock step (numpy over subjects, no loop over subjects).
State: knee flexion ``θ`` (rad, flexion positive) and ``ω = dθ/dt`` (rad/s).

*Prosthesis.* The paper's finite-state impedance controller: per phase ``I = [K, B, θe]`` (eq. 1)
and the knee torque ``T = K(θ − θe) + Bω`` (eq. 2), clipped to ``±torque_limit_nm`` (``T > 0``
resists flexion). Phase transitions (Sec. II-A):

- STF → STE at peak stance flexion: the knee has extended ``peak_drop_rad`` (0.5°) below its
  running maximum (a downward zero crossing of ``ω`` with hysteresis; fallback: 55 % of stance);
- STE → SWF at toe off as the FSM sees it: the load cell unloads below ``unload_bw`` body weights
  (end of double support, ~54 % of the cycle), at the latest at the physical toe off;
- SWF → SWE at peak swing flexion, detected the same way (fallback: 95 % of the cycle);
- SWE → STF at heel strike (the start of the next cycle).

A passive extension stop (bumper, ``stop_stiffness_nm_per_rad`` with Hunt–Crossley-like damping)
acts below 0°, as on every prosthetic knee; it is not device torque (not clipped, not in the peak).

*Swing* (after the physical toe off at the subject's stance fraction, ~60 %): the shank + foot is
a rigid body hanging from the knee, whose position follows the thigh. The thigh angle ``φ(t)`` from
vertical follows the subject's hip trajectory: Winter's normative hip angle
(``gaitdata/data/winter_joint_angles.csv``, a 6-harmonic Fourier fit) scaled per subject in
amplitude and offset and played over the subject's cycle duration; the knee moves on a circle of
radius ``L_thigh`` about the hip (hip translation neglected). With the shank angle ``ψ = φ − θ``,
mass ``m``, COM distance ``l`` and inertia ``I_k`` about the knee, Newton–Euler about the knee::

    I_k ψ'' = −m l [(g + a_y) sin ψ + a_x cos ψ] + T − b_f ω
    a_x = L_th (φ'' cos φ − φ'^2 sin φ),  a_y = L_th (φ'' sin φ + φ'^2 cos φ)   (knee acceleration)

hence ``I_k θ'' = I_k φ'' + m l [(g + a_y) sin ψ + a_x cos ψ] − T − b_f ω``: an accelerating thigh
flexes the knee, its deceleration in late swing extends it. ``I_k`` includes the actuator's
reflected inertia (``reflected_inertia_kgm2``) and ``b_f`` the transmission friction.

*Stance*: the foot is on the ground and the body load flexes the knee. The external knee moment
is the vertical ground reaction times its moment arm about the knee::

    M_load = m_body g f(s) [r(s) + λ sin θ]          s = stance fraction in [0, 1)
    I_st θ'' = M_load − T − b_h ω

with the double-hump GRF ``f(s) = 1.21 sin(πs)(1 − 0.34 cos 4πs)`` (peaks 1.15 BW, valley
0.8 BW, Winter's shape); a moment arm ``r(s)`` positive (flexing, GRF behind the knee) in loading
response (7 cm at 8.5 % of stance), negative in mid stance (−2 cm at 56 %), positive in pre-swing;
a flexion-dependent arm ``λ sin θ`` (``load_arm_gain_m``: the geometric ~0.2 m reduced by the
wearer's hip/trunk compensation); ``I_st`` the limb and body reflected at the knee and ``b_h`` the
residual limb / socket / contralateral-leg dissipation. The loading-response peak moment
(~0.5 N·m/kg) and the mid-stance extension moment match Winter's knee moment curves in sign and
order of magnitude.

*Anthropometry* (Winter, Biomechanics and Motor Control of Human Movement, Table 4.1): shank
0.0465 and foot 0.0145 of body mass, shank 0.246 and thigh 0.245 of height, shank COM at 0.433 of
its length from the knee, radii of gyration 0.302 (shank) and 0.475 (foot) of segment length. A
prosthetic shank + foot is lighter than the biological one: masses × ``prosthesis_mass_ratio``
(0.35: ~1.6 kg for 75 kg; the powered knee's motor sits at the knee, its inertia is reflected).

*Subjects* (subject id -> parameters, from ``population_seed``): body mass 60–90 kg, height
1.60–1.90 m, cycle duration 1.03–1.12 s, stance fraction 0.585–0.605, thigh amplitude ×0.9–1.1
and offset ±2°, load ×0.85–1.15, swing drive ×0.9–1.1. *Per-cycle variability* (× ``noise``):
cycle duration (sd 1.5 %), load (3 %), thigh amplitude (2 %), stance fraction (0.5 % of cycle).

*Observation* per cycle (eq. 3): control points from the FSM phase labels (max in STF and SWF, min
in STE and SWE, :func:`.targets.control_points` semantics), errors against
:func:`.targets.target_points`: peak error (rad) and duration error (fraction of the cycle).

Calibration (measured, see tests/replay/test_sim_physics.py): :data:`NOMINAL_IMPEDANCE` (stance
K 3.5 N·m/deg, swing K 0.45–0.7 N·m/deg) gives the average subject control points within 0.4° and
0.9 % of the targets (knee curve ~4° RMS from Winter's, correlation 0.99); across subjects the
nominal peak errors have sd 0.4–1.6°. From :data:`SAFE_RANGE` the initial peak errors are
1.9–3.8° (median per phase), up to ~8° (90th percentile). One Table I step of a phase's θe moves
its own peak by 0.9–1.3° per degree; raising STF stiffness lowers the stance-flexion peak
(−0.2° per 0.1 N·m/deg), raising SWF damping lowers the swing peak; the full sign table is tested.
Known limitation: the swing-extension duration (its minimum sits at the extension stop just before
heel strike — when the knee reaches the stop only at the end of swing, at the cycle's last samples,
99.7–99.8 % against the target's 97.4 %: a true turning point, not a truncated window) varies by
~1 % of the cycle between subjects and moves only 0.24–0.64 % per Table I step of the SWE
parameters, so it can leave the ±2 % band while the SWE peak is tuned. Settings with every phase
in the band exist for every simulated person, within 10 Table I steps of 119 of the sweep's 120
starts (bench/bench_knee_oracle.py; datasets/knee-fsm-sim/SWEEP.md §6–7).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from importlib import resources

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from replay.systems.knee_fsm.problem import (
    ACTION_NAMES,
    NOMINAL_IMPEDANCE,
    SAFE_RANGE,
    impedance_from_deg,
    impedance_to_deg,
)
from replay.systems.knee_fsm.targets import target_points

__all__ = [
    "NOMINAL_IMPEDANCE",
    "SAFE_RANGE",
    "KneeFSMBatch",
    "SimConfig",
    "SimResult",
    "SimTrace",
    "impedance_from_deg",
    "impedance_to_deg",
]

_DEG = math.pi / 180.0
_G = 9.81




@dataclass(frozen=True)
class SimConfig:
    """Configuration of :class:`KneeFSMBatch` (all SI).

    ``fs_hz``: minimum integration rate; the steps per cycle are ``ceil(fs_hz * max_cycle_s)``.
    ``cycles_per_update``: cycles one impedance update is held for (env step; the paper's 4).
    ``torque_limit_nm``: device torque limit (|T| clipped to it). ``noise``: multiplier of the
    per-cycle variability (0 = every cycle of a subject identical). ``subject_spread``: multiplier
    of the between-subject spread (0 = every subject is the average subject).
    ``population_seed``: the seed of the cohort (subject id -> parameters).
    ``knee_range_rad``: the knee range of motion considered safe (the env terminates outside it).
    """

    fs_hz: float = 500.0
    cycles_per_update: int = 4
    torque_limit_nm: float = 100.0
    noise: float = 1.0
    subject_spread: float = 1.0
    max_cycle_s: float = 1.25
    prosthesis_mass_ratio: float = 0.35
    load_arm_gain_m: float = 0.05
    stance_inertia_kgm2: float = 0.10
    stance_damping_nms: float = 5.0
    friction_nms: float = 1.0
    reflected_inertia_kgm2: float = 0.06
    unload_bw: float = 0.5
    peak_drop_rad: float = 0.5 * _DEG
    stop_stiffness_nm_per_rad: float = 500.0
    stop_damping_s: float = -0.3
    knee_range_rad: tuple[float, float] = (-10.0 * _DEG, 100.0 * _DEG)
    cadence: str = "natural"
    population_seed: int = 0

    def __post_init__(self) -> None:
        problems = []
        if not (self.fs_hz >= 100.0 and math.isfinite(self.fs_hz)):
            problems.append(
                f"SimConfig.fs_hz={self.fs_hz}: expected a rate >= 100 Hz (default 500)"
            )
        if self.cycles_per_update < 1:
            problems.append(f"SimConfig.cycles_per_update={self.cycles_per_update}: expected >= 1")
        if not self.torque_limit_nm > 0:
            problems.append(f"SimConfig.torque_limit_nm={self.torque_limit_nm}: expected > 0")
        if self.noise < 0 or self.subject_spread < 0:
            problems.append("SimConfig.noise and subject_spread: expected >= 0")
        if not self.max_cycle_s >= 1.2:
            problems.append(f"SimConfig.max_cycle_s={self.max_cycle_s}: expected >= 1.2 s")
        if self.cadence not in ("slow", "natural", "fast"):
            problems.append(f"SimConfig.cadence={self.cadence!r}: expected slow, natural or fast")
        if problems:
            raise ConfigError(problems)

    @property
    def n_steps(self) -> int:
        """Integration steps per gait cycle."""
        return math.ceil(self.fs_hz * self.max_cycle_s)


@dataclass
class SimResult:
    """Per-cycle outcome of :meth:`KneeFSMBatch.run` (B subjects × n cycles)."""

    errors: NDArray[np.float64]
    """(B, n, 8): per phase [peak error rad, duration error fraction], phase-major (eq. 3)."""
    control_points: NDArray[np.float64]
    """(B, n, 4, 2): per phase (knee angle rad, time fraction of the cycle)."""
    knee_norm_rad: NDArray[np.float64]
    """(B, n, 101): knee angle at 0, 1, …, 100 % of the cycle (100 % = next heel strike)."""
    peak_torque_nm: NDArray[np.float64]
    """(B, n): max |T| of the impedance law before clipping, N·m."""
    clipped: NDArray[np.bool_]
    """(B, n): the torque limit was reached in the cycle."""
    knee_min_rad: NDArray[np.float64]
    """(B, n): minimum knee angle, rad."""
    knee_max_rad: NDArray[np.float64]
    """(B, n): maximum knee angle, rad."""
    finite: NDArray[np.bool_]
    """(B, n): the cycle stayed finite (no NaN/inf, and |θ| < 10 rad: not diverging)."""
    cycle_s: NDArray[np.float64]
    """(B, n): cycle duration, s."""
    toe_off_frac: NDArray[np.float64]
    """(B, n): toe off as a fraction of the cycle."""


@dataclass
class SimTrace:
    """High-rate record of one subject (:meth:`KneeFSMBatch.trace`); t = 0 at its first heel strike.

    Arrays of length n = cycles · n_steps + 1 (the last sample is the final heel strike).
    """

    t_s: NDArray[np.float64]
    """(n,) sample times (sim steps, >= fs_hz; the last sample is the final heel strike)."""
    knee_rad: NDArray[np.float64]
    knee_vel_rad_s: NDArray[np.float64]
    load_n: NDArray[np.float64]
    """(n,) vertical load on the prosthesis, N, positive when loaded (0 in swing)."""
    fsm_state: NDArray[np.int64]
    """(n,) :data:`.problem.PHASE_STATE` codes."""
    torque_nm: NDArray[np.float64]
    """(n,) applied knee torque (after clipping), N·m, positive resisting flexion."""
    heel_strike_s: NDArray[np.float64]
    """(n_cycles + 1,) heel-strike times (cycle boundaries)."""
    toe_off_s: NDArray[np.float64]
    """(n_cycles,) toe-off times."""
    update_s: NDArray[np.float64]
    """(n_updates,) times at which each schedule row took effect (heel strikes)."""
    impedance: NDArray[np.float64]
    """(n_updates, 12) the schedule, SI."""
    result: SimResult = field(repr=False)
    """Per-cycle results of the traced cycles (B = 1)."""


# ---------------------------------------------------------------------------------------------
# Normative thigh trajectory: Winter's hip angle, natural cadence, 6-harmonic Fourier series.

_N_HARM = 6


def _hip_fourier(cadence: str) -> NDArray[np.float64]:
    text = resources.files("gaitdata").joinpath("data/winter_joint_angles.csv").read_text()
    lines = [ln for ln in text.splitlines() if ln and not ln.startswith("#")]
    rows = [
        (float(r["percent_stride"]), float(r["hip_deg_mean"]))
        for r in csv.DictReader(lines)
        if r["cadence"] == cadence
    ]
    if not rows:
        raise ConfigError(f"SimConfig.cadence={cadence!r}: expected slow, natural or fast")
    arr = np.asarray(rows)[:-1]  # drop 100 % (= 0 %)
    s = arr[:, 0] / 100.0
    y = arr[:, 1] * _DEG
    cols = [np.ones_like(s)]
    for k in range(1, _N_HARM + 1):
        cols += [np.cos(2 * np.pi * k * s), np.sin(2 * np.pi * k * s)]
    coef, *_ = np.linalg.lstsq(np.stack(cols, axis=1), y, rcond=None)
    return np.asarray(coef)


def _fourier_eval(
    coef: NDArray[np.float64], s: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Value and first/second derivatives with respect to s of the series at ``s`` (any shape)."""
    v = np.full(s.shape, coef[0])
    d1 = np.zeros(s.shape)
    d2 = np.zeros(s.shape)
    for k in range(1, _N_HARM + 1):
        w = 2 * np.pi * k
        c, sn = np.cos(w * s), np.sin(w * s)
        a, b = coef[2 * k - 1], coef[2 * k]
        v += a * c + b * sn
        d1 += w * (-a * sn + b * c)
        d2 += -w * w * (a * c + b * sn)
    return v, d1, d2


def _grf_profile(s: NDArray[np.float64]) -> NDArray[np.float64]:
    """Vertical ground reaction over stance fraction s in [0, 1), in body weights (double hump).

    ``1.057 h^0.6`` with ``h = 1.21 sin(πs)(1 − 0.34 cos 4πs)``: peaks 1.15 BW at 25 % / 75 % of
    stance, valley 0.93 BW, and the steep loading/unloading edges of a measured GRF (10 % BW is
    crossed ~6 ms after heel strike and before toe off, as a load-cell event detector expects).
    """
    inside = (s >= 0) & (s < 1)
    h = 1.21 * np.sin(np.pi * np.where(inside, s, 0.0)) * (1 - 0.34 * np.cos(4 * np.pi * s))
    return np.where(inside, 1.057 * np.maximum(h, 0.0) ** 0.6, 0.0)


def _moment_arm(s: NDArray[np.float64]) -> NDArray[np.float64]:
    """Moment arm of the GRF about the knee over stance fraction s (m, positive = flexing)."""
    return (
        0.070 * np.exp(-0.5 * ((s - 0.085) / 0.09) ** 2)
        - 0.020 * np.exp(-0.5 * ((s - 0.565) / 0.14) ** 2)
        + 0.020 * np.exp(-0.5 * ((s - 0.95) / 0.06) ** 2)
    )


# ---------------------------------------------------------------------------------------------


class KneeFSMBatch:
    """B simulated prosthesis wearers walking with a 4-phase FSM impedance controller.

    Batch member ``b`` is subject ``first_subject + b`` (or ``subjects[b]``). A subject id names the
    same simulated person for every seed: its parameters come from
    ``SeedSequence(config.population_seed, spawn_key=(id,))``; ``seed`` drives the per-cycle
    variability, from ``SeedSequence(seed, spawn_key=(id, k))`` (k counts repeats of an id in the
    batch), so a batch gives the same per-subject results as one-subject simulators. The
    simulator is stateful: :meth:`run`
    continues the walk (knee state carries over heel strike); :meth:`reset` restarts it.
    """

    def __init__(
        self,
        n_subjects: int = 1,
        *,
        seed: int = 0,
        config: SimConfig | None = None,
        first_subject: int = 0,
        subjects: Sequence[int] | None = None,
    ) -> None:
        if n_subjects < 1:
            raise ConfigError(f"KneeFSMBatch n_subjects={n_subjects}: expected >= 1")
        if subjects is None:
            ids = [int(first_subject) + i for i in range(int(n_subjects))]
        else:
            ids = [int(v) for v in subjects]
            if len(ids) != n_subjects or min(ids) < 0:
                raise ConfigError(
                    f"KneeFSMBatch subjects has {len(ids)} ids for n_subjects={n_subjects}: "
                    "give one non-negative subject id per batch member"
                )
        self.config = config if config is not None else SimConfig()
        self.n_subjects = len(ids)
        self.seed = int(seed)
        self.subject_ids = ids
        # repeated ids get independent variability streams (occurrence number in the key)
        seen: dict[int, int] = {}
        self._occurrence = []
        for v in ids:
            self._occurrence.append(seen.get(v, 0))
            seen[v] = seen.get(v, 0) + 1
        self.targets = target_points(self.config.cadence)  # (4, 2)
        self._hip = _hip_fourier(self.config.cadence)
        self._sample_subjects()
        self.reset()

    # -- subjects -------------------------------------------------------------------------------
    def _sample_subjects(self) -> None:
        cfg = self.config
        b = self.n_subjects
        u = np.empty((b, 8))
        for i, sid in enumerate(self.subject_ids):
            ss = np.random.SeedSequence(cfg.population_seed, spawn_key=(sid,))
            u[i] = np.random.default_rng(ss).uniform(-1.0, 1.0, size=8)
        u *= cfg.subject_spread
        self.body_mass_kg = 75.0 + 15.0 * u[:, 0]
        self.height_m = 1.75 + 0.15 * u[:, 1]
        self.cycle_s = 1.075 + 0.045 * u[:, 2]
        self.stance_frac = 0.595 + 0.01 * u[:, 3]
        self.thigh_amp = 1.0 + 0.10 * u[:, 4]
        self.thigh_offset_rad = 2.0 * _DEG * u[:, 5]
        self.load_scale = 1.0 + 0.15 * u[:, 6]
        self.swing_drive = 1.0 + 0.10 * u[:, 7]
        # anthropometry (Winter Table 4.1), prosthetic shank+foot lighter by prosthesis_mass_ratio
        m_sh = 0.0465 * self.body_mass_kg * cfg.prosthesis_mass_ratio
        m_ft = 0.0145 * self.body_mass_kg * cfg.prosthesis_mass_ratio
        l_sh = 0.246 * self.height_m
        l_ft = 0.152 * self.height_m
        self.thigh_len_m = 0.245 * self.height_m
        self.shank_mass_kg = m_sh + m_ft
        self.ml = m_sh * 0.433 * l_sh + m_ft * l_sh  # m l, kg·m
        self.inertia_kgm2 = cfg.reflected_inertia_kgm2 + (
            m_sh * (0.302 * l_sh) ** 2
            + m_sh * (0.433 * l_sh) ** 2
            + m_ft * (0.475 * l_ft) ** 2
            + m_ft * l_sh**2
        )

    def reset(self) -> None:
        """Restart the walk: knee at 4° and at rest at heel strike; noise streams re-seeded."""
        b = self.n_subjects
        self.theta = np.full(b, 4.0 * _DEG)
        self.omega = np.zeros(b)
        self.t_s = np.zeros(b)
        self.cycle_count = 0
        self._noise_rngs = [
            np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(sid, occ)))
            for sid, occ in zip(self.subject_ids, self._occurrence, strict=True)
        ]

    # -- the integrator ---------------------------------------------------------------------------
    def _cycle_inputs(self, n_cycles: int) -> dict[str, NDArray[np.float64]]:
        """Per-cycle variability (B, n_cycles) drawn from each subject's stream."""
        z = np.stack([r.standard_normal((n_cycles, 4)) for r in self._noise_rngs])  # (B, n, 4)
        z = np.clip(z, -3.0, 3.0) * self.config.noise
        return {
            "cycle_s": self.cycle_s[:, None] * (1.0 + 0.015 * z[:, :, 0]),
            "load": self.load_scale[:, None] * (1.0 + 0.03 * z[:, :, 1]),
            "thigh": self.thigh_amp[:, None] * (1.0 + 0.02 * z[:, :, 2]),
            "stance": self.stance_frac[:, None] + 0.005 * z[:, :, 3],
        }

    def run(self, impedance: NDArray[np.float64], n_cycles: int) -> SimResult:
        """Walk ``n_cycles`` cycles with ``impedance`` (B, 12) or (12,) SI held fixed.

        Continues the walk from the previous call; see :class:`SimResult` for the outputs.
        """
        imp = self._check_impedance(impedance)
        res, _ = self._run(np.repeat(imp[:, None, :], int(n_cycles), axis=1), record=False)
        return res

    def trace(
        self,
        impedance_schedule: NDArray[np.float64],
        subject: int = 0,
        cycles_per_update: int | None = None,
    ) -> SimTrace:
        """High-rate trace of batch subject ``subject`` under a schedule (U, 12) SI.

        Each row is held for ``cycles_per_update`` cycles (default ``config.cycles_per_update``) and
        takes effect at a heel strike. Uses a one-subject simulator of the same subject and seed
        (the batch's own state is untouched), starting from :meth:`reset` conditions.
        """
        if not 0 <= subject < self.n_subjects:
            raise ConfigError(f"trace subject={subject}: expected 0 <= subject < {self.n_subjects}")
        sched = np.asarray(impedance_schedule, dtype=np.float64)
        if sched.ndim != 2 or sched.shape[1] != 12 or sched.shape[0] < 1:
            raise ConfigError(
                f"trace impedance_schedule shape {sched.shape}: expected (n_updates, 12) SI"
            )
        c = int(cycles_per_update or self.config.cycles_per_update)
        one = KneeFSMBatch(
            1, seed=self.seed, config=self.config, subjects=[self.subject_ids[subject]]
        )
        one._occurrence = [self._occurrence[subject]]
        one.reset()
        if not np.isfinite(sched).all():
            raise ConfigError("trace impedance_schedule: expected finite values (SI)")
        per_cycle = np.repeat(sched, c, axis=0)[None]  # (1, U*c, 12)
        res, rec = one._run(per_cycle, record=True)
        assert rec is not None

        def ext(key: str, last: float) -> NDArray[np.float64]:
            return np.concatenate([rec[key][0], [last]])

        hs = rec["heel_strike_s"][0]
        return SimTrace(
            t_s=ext("t_s", float(hs[-1])),
            knee_rad=ext("knee_rad", float(one.theta[0])),
            knee_vel_rad_s=ext("knee_vel_rad_s", float(one.omega[0])),
            load_n=ext("load_n", 0.0),
            fsm_state=ext("fsm_state", 0.0).astype(np.int64),
            torque_nm=ext("torque_nm", float(rec["torque_nm"][0, -1])),
            heel_strike_s=hs,
            toe_off_s=rec["toe_off_s"][0],
            update_s=hs[:-1:c].copy(),
            impedance=sched.copy(),
            result=res,
        )

    def run_recorded(
        self, impedance: NDArray[np.float64], n_cycles: int
    ) -> tuple[SimResult, dict[str, NDArray[np.float64]]]:
        """:meth:`run` plus every subject's high-rate arrays, each (B, m), m = n_cycles·n_steps.

        Keys: ``t_s`` (time since :meth:`reset`), ``knee_rad``, ``knee_vel_rad_s``, ``load_n``,
        ``fsm_state`` (PHASE_STATE codes as float), ``torque_nm``, and ``heel_strike_s``
        (B, n_cycles + 1), ``toe_off_s`` (B, n_cycles). Consecutive calls give contiguous samples.
        """
        imp = self._check_impedance(impedance)
        res, rec = self._run(np.repeat(imp[:, None, :], int(n_cycles), axis=1), record=True)
        assert rec is not None
        return res, rec

    def _check_impedance(self, impedance: NDArray[np.float64]) -> NDArray[np.float64]:
        imp = np.asarray(impedance, dtype=np.float64)
        if imp.ndim == 1:
            imp = np.broadcast_to(imp, (self.n_subjects, imp.shape[0]))
        if imp.shape[-1] != 12 or (
            imp.ndim == 2 and imp.shape[0] != self.n_subjects and imp.shape[0] < 1
        ):
            raise ConfigError(
                f"impedance shape {imp.shape}: expected (12,) or ({self.n_subjects}, 12) in "
                f"ACTION_NAMES order ({ACTION_NAMES[0]}, …), SI"
            )
        if imp.ndim == 2 and imp.shape[0] != self.n_subjects:
            raise ConfigError(f"impedance shape {imp.shape}: expected ({self.n_subjects}, 12)")
        return np.ascontiguousarray(imp)

    def _run(
        self, imp_cycles: NDArray[np.float64], *, record: bool
    ) -> tuple[SimResult, dict[str, NDArray[np.float64]] | None]:
        """Integrate cycles with per-cycle impedance ``imp_cycles`` (B, n_cycles, 12)."""
        cfg = self.config
        b, n_cycles, _ = imp_cycles.shape
        n = cfg.n_steps
        inputs = self._cycle_inputs(n_cycles)
        s_grid = np.arange(n) / n  # cycle fraction of each step (step i covers [i, i+1) * dt)

        out_cp = np.full((b, n_cycles, 4, 2), np.nan)
        out_norm = np.empty((b, n_cycles, 101))
        out_peak_t = np.empty((b, n_cycles))
        out_clip = np.zeros((b, n_cycles), dtype=bool)
        out_min = np.empty((b, n_cycles))
        out_max = np.empty((b, n_cycles))
        out_finite = np.empty((b, n_cycles), dtype=bool)
        out_cycle = inputs["cycle_s"].copy()
        out_toe = np.empty((b, n_cycles))
        recs: dict[str, list[NDArray[np.float64]]] = {
            k: [] for k in ("t", "q", "w", "load", "ph", "tq")
        }
        hs_times = [self.t_s.copy()]
        toe_times = []

        rows = np.arange(b)
        k_stop = cfg.stop_stiffness_nm_per_rad
        k_stop_d = k_stop * cfg.stop_damping_s
        tlim = cfg.torque_limit_nm
        for c in range(n_cycles):
            tc = inputs["cycle_s"][:, c]
            dt = tc / n
            stance = inputs["stance"][:, c]
            toe_idx = np.ceil(stance * n).astype(np.int64)
            out_toe[:, c] = toe_idx / n
            # --- precomputed drive terms (B, n) ---
            s_st = s_grid[None, :] / stance[:, None]  # stance fraction
            in_stance = s_st < 1.0
            w_body = self.body_mass_kg * _G * inputs["load"][:, c]
            f_grf = _grf_profile(s_st)
            m0 = (w_body[:, None] * f_grf * _moment_arm(s_st)) / cfg.stance_inertia_kgm2
            m1 = (w_body[:, None] * f_grf * cfg.load_arm_gain_m) / cfg.stance_inertia_kgm2
            amp = inputs["thigh"][:, c][:, None] * self.swing_drive[:, None]
            hv, hd1, hd2 = _fourier_eval(self._hip, s_grid)
            phi = amp * (hv - self._hip[0])[None, :] + self._hip[0] + self.thigh_offset_rad[:, None]
            phid = amp * hd1[None, :] / tc[:, None]
            phidd = amp * hd2[None, :] / (tc**2)[:, None]
            lth = self.thigh_len_m[:, None]
            ax = lth * (phidd * np.cos(phi) - phid**2 * np.sin(phi))
            ay = lth * (phidd * np.sin(phi) + phid**2 * np.cos(phi))
            inv_i = 1.0 / self.inertia_kgm2[:, None]
            sw = ~in_stance
            a_sin = np.where(sw, self.ml[:, None] * (_G + ay) * inv_i, 0.0)
            a_cos = np.where(sw, self.ml[:, None] * ax * inv_i, 0.0)
            a_phi = np.where(sw, phidd, 0.0)
            inv_eff = np.where(sw, inv_i, 1.0 / cfg.stance_inertia_kgm2)
            damp_eff = np.where(sw, cfg.friction_nms, cfg.stance_damping_nms)
            phi_sw = np.where(sw, phi, 0.0)
            # impedance per phase (B, 4)
            imp = imp_cycles[:, c, :].reshape(b, 4, 3)
            k_ph, b_ph, e_ph = imp[:, :, 0], imp[:, :, 1], imp[:, :, 2]
            stf_max = np.floor(0.55 * stance * n).astype(np.int64)
            # the FSM sees "toe off" when the load cell unloads below unload_bw body weights (end of
            # double support), at the latest at the physical toe off
            unloading = (s_st > 0.5) & (f_grf < cfg.unload_bw)
            unload_idx = np.where(unloading.any(axis=1), np.argmax(unloading, axis=1), toe_idx)
            swf_max = int(0.95 * n)

            # row-major (n, B) copies so that each step reads contiguous rows
            c0_t = np.ascontiguousarray((a_phi + m0).T)
            m1_t = np.ascontiguousarray(m1.T)
            as_t = np.ascontiguousarray(a_sin.T)
            ac_t = np.ascontiguousarray(a_cos.T)
            ie_t = np.ascontiguousarray(inv_eff.T)
            de_t = np.ascontiguousarray(damp_eff.T)
            ph_t = np.ascontiguousarray(phi_sw.T)
            steps = np.arange(n)[:, None]
            force1 = steps >= stf_max[None, :]
            at2 = 2 * (steps >= unload_idx[None, :]).astype(np.int64)
            after_unload = steps > unload_idx[None, :]
            force3 = (steps >= swf_max) & after_unload
            k_flat = np.ascontiguousarray(k_ph).ravel()
            b_flat = np.ascontiguousarray(b_ph).ravel()
            e_flat = np.ascontiguousarray(e_ph).ravel()
            rows4 = 4 * rows
            toe_min, toe_max = int(toe_idx.min()), int(toe_idx.max())

            q_hist_t = np.empty((n + 1, b))
            ph_hist_t = np.empty((n, b), dtype=np.int8)
            tq_hist_t = np.empty((n, b)) if record else None
            w_hist_t = np.empty((n, b)) if record else None
            peak_t = np.zeros(b)
            theta, omega = self.theta, self.omega
            phase = np.zeros(b, dtype=np.int64)
            # peak detection with hysteresis: the knee has extended peak_drop_rad below its
            # running maximum in the phase (robust to a pause in flexion)
            q_run = theta.copy()
            drop = cfg.peak_drop_rad
            for i in range(n):
                q_hist_t[i] = theta
                if w_hist_t is not None:
                    w_hist_t[i] = omega
                # FSM transitions at the start of step i (monotonic within a cycle)
                if i > 0:
                    np.maximum(q_run, theta, out=q_run)
                    past = theta < q_run - drop
                    phase = phase + ((phase == 0) & (past | force1[i]))
                    entering = (phase < 2) & (at2[i] == 2)
                    phase = np.maximum(phase, at2[i])
                    q_run = np.where(entering, theta, q_run)
                    phase = phase + ((phase == 2) & ((past & after_unload[i]) | force3[i]))
                ph_hist_t[i] = phase
                idx = rows4 + phase
                tq = k_flat.take(idx) * (theta - e_flat.take(idx)) + b_flat.take(idx) * omega
                np.maximum(peak_t, np.abs(tq), out=peak_t)
                tq = np.minimum(np.maximum(tq, -tlim), tlim)
                if tq_hist_t is not None:
                    tq_hist_t[i] = tq
                # passive extension stop (bumper) of the prosthesis below 0°: not device torque
                stop = np.minimum(theta, 0.0) * (k_stop + k_stop_d * omega)
                acc = c0_t[i] - (tq + stop + de_t[i] * omega) * ie_t[i]
                if i < toe_min or i >= toe_max:  # the stance-only or swing-only terms
                    if i < toe_min:
                        acc += m1_t[i] * np.sin(theta)
                    else:
                        psi = ph_t[i] - theta
                        acc += as_t[i] * np.sin(psi)
                        acc += ac_t[i] * np.cos(psi)
                else:  # some subjects in stance, some in swing (the terms are 0 where unused)
                    psi = ph_t[i] - theta
                    acc += as_t[i] * np.sin(psi)
                    acc += ac_t[i] * np.cos(psi)
                    acc += m1_t[i] * np.sin(theta)
                omega = omega + dt * acc
                theta = theta + dt * omega
            q_hist_t[n] = theta
            q_hist = q_hist_t.T
            ph_hist = ph_hist_t.T
            tq_hist = tq_hist_t.T if tq_hist_t is not None else None
            ok = np.isfinite(theta) & np.isfinite(omega)
            theta = np.where(ok, theta, 0.0)
            omega = np.where(ok, omega, 0.0)
            self.theta, self.omega = theta, omega

            # --- per-cycle outcome (vectorised control points, knee.control_points semantics) ---
            qh = q_hist[:, :n]
            for k in range(4):
                mask = ph_hist == k
                has = mask.any(axis=1)
                if k in (0, 2):
                    idx = np.argmax(np.where(mask, qh, -np.inf), axis=1)
                else:
                    idx = np.argmin(np.where(mask, qh, np.inf), axis=1)
                out_cp[:, c, k, 0] = np.where(has, qh[rows, idx], np.nan)
                out_cp[:, c, k, 1] = np.where(has, idx / n, np.nan)
            pos = np.linspace(0.0, n, 101)
            lo = np.minimum(np.floor(pos).astype(np.int64), n - 1)
            fr = pos - lo
            out_norm[:, c, :] = q_hist[:, lo] * (1 - fr) + q_hist[:, lo + 1] * fr
            out_peak_t[:, c] = peak_t
            out_clip[:, c] = peak_t > tlim
            out_min[:, c] = np.min(q_hist, axis=1)
            out_max[:, c] = np.max(q_hist, axis=1)
            out_finite[:, c] = np.all(np.isfinite(q_hist), axis=1)

            if record:
                assert tq_hist is not None
                t0 = self.t_s
                recs["t"].append(t0[:, None] + np.arange(n)[None, :] * dt[:, None])
                recs["q"].append(qh)
                assert w_hist_t is not None
                recs["w"].append(w_hist_t.T)
                recs["load"].append(np.where(in_stance, f_grf * w_body[:, None], 0.0))
                recs["ph"].append(ph_hist.astype(np.float64))
                recs["tq"].append(tq_hist)
                toe_times.append(t0 + toe_idx * dt)
            self.t_s = self.t_s + tc
            hs_times.append(self.t_s.copy())
            self.cycle_count += 1

        err = out_cp - self.targets[None, None, :, :]
        res = SimResult(
            errors=err.reshape(b, n_cycles, 8),
            control_points=out_cp,
            knee_norm_rad=out_norm,
            peak_torque_nm=out_peak_t,
            clipped=out_clip,
            knee_min_rad=out_min,
            knee_max_rad=out_max,
            finite=out_finite & (out_min > -10.0) & (out_max < 10.0),  # |θ| < 10 rad: not diverged
            cycle_s=out_cycle,
            toe_off_frac=out_toe,
        )
        if not record:
            return res, None
        rec: dict[str, NDArray[np.float64]] = {
            name: np.concatenate(recs[key], axis=1)
            for name, key in (
                ("t_s", "t"),
                ("knee_rad", "q"),
                ("knee_vel_rad_s", "w"),
                ("load_n", "load"),
                ("fsm_state", "ph"),
                ("torque_nm", "tq"),
            )
        }
        rec["heel_strike_s"] = np.stack(hs_times, axis=1)
        rec["toe_off_s"] = np.stack(toe_times, axis=1)
        return res, rec
