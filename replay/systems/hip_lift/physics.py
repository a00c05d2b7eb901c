"""The hip-lift simulator's vectorised core: E walkers, ropes and robots in lock step.

One run = ``cycles`` gait cycles of the affected leg from its heel strike, for every episode at
once (numpy over episodes, one Python loop over control steps). The walker does not depend on the
lift (which only raises the swing foot), so its gait is computed first, vectorised: gait phase of
each leg (per-cycle durations, joint-excursion and foot-drop variability drawn per cycle),
swing-foot geometry and toe clearance (:mod:`.walker`) at the record rate
(``record_hz``, 100 Hz). Then per control step (``control_hz``, 500 Hz):

1. the clearance of the swing foot = its geometric clearance + the current hip lift (recorded);
2. at the camera rate (``camera_hz``) the motion tracker samples both toe markers (noise
   ``marker_noise_m``); the patient state of the paper ``[Δx_p, ẋ_p,u]`` = [sound − affected toe
   forward position, sound toe forward velocity (backward difference of the camera samples)];
3. the robot's lift target: none (``"unassisted"``: the robot holds its home position, the rope
   just taut), the therapist's hand (``"demonstration"``, K_d = 0, :mod:`.therapist`), or the
   policy's ``x_r`` for the current patient state, held between camera frames (``"imitation"``,
   K_d = ``stiffness_imitation``: 911.29 N/m by default, the paper's 311.29 N/m by option);
   ``"baseline"`` is the paper's baseline: no cord (the affected foot walks normally), no rope
   (the robot holds home, disconnected), the patient's own gait;
4. rope tension ``T = max(0, T_0 + k_rope s + c_rope ṡ)`` while ``T_0 + k_rope s > 0`` for
   stretch ``s = lift_robot − y_lift`` (a rope only pulls; ``T_0`` the harness load of the
   patient model, :data:`PATIENTS`), sensed force on the end effector ``f_p = f_hand − T``;
5. robot: TDE impedance control (eq. 7) and the plant (eq. 1), :mod:`.robot`;
6. patient: the hip lift ``y_lift`` (from the supported rest) as a mass–spring–damper driven by
   the rope tension, ``m ÿ + b ẏ + k y = T − T_0`` (``k`` is how much the patient resists being
   lifted, not a musculoskeletal model).

Steps 4–6 run in :mod:`.loop`: a numba kernel over episodes × steps where numba is installed
(the ``fast`` extra), else one numpy loop over steps; both give the same trajectories (tested to
1e-9 against the path before the kernel, ``tests/hip_lift_today.py``).

Per swing (each foot, every cycle): minimum toe clearance in mid swing (10–90 % of the swing:
the clearance is ~0 at toe off and heel strike by definition), maximum toe clearance in swing.
Per cycle: peak rope force, peak robot lift-axis speed, all-finite.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from replay.systems.hip_lift.loop import (
    BACKENDS,
    RECORDED,
    LoopInputs,
    RopeLift,
    TherapistInputs,
    run_loop,
)
from replay.systems.hip_lift.robot import RobotParams, forward
from replay.systems.hip_lift.therapist import profile
from replay.systems.hip_lift.walker import Subjects, hip_height, leg_tables, toe_and_support

__all__ = [
    "HOME_JOINTS_RAD",
    "MID_SWING",
    "MODES",
    "PATIENTS",
    "HipLiftBatch",
    "HipLiftConfig",
    "HipLiftRun",
    "PatientModel",
    "Policy",
    "RopePatient",
    "gait_kinematics",
    "patient_states",
]

Array = NDArray[np.float64]
Policy = Callable[[Array], Array]
"""Imitation policy: patient states (E, 2) [Δx_p m, ẋ_p,u m/s] -> robot x_r (E,) or (E, 1), m."""

MODES: tuple[str, ...] = ("unassisted", "demonstration", "imitation", "baseline")
"""Run modes; ``"baseline"`` = the paper's baseline (no cord, no robot: the patient's own gait)."""



@dataclass(frozen=True)
class PatientModel:
    """A named patient model: the harness load ``harness_load_n`` T_0 the rope carries at the
    supported rest (N), and ``support_stiffness_n_per_m``: the stiffness below that rest (y < 0:
    the stance leg takes back the weight the harness gives up; None: the lift stiffness)."""

    harness_load_n: float
    support_stiffness_n_per_m: float | None


PATIENTS: dict[str, PatientModel] = {
    "cooperative": PatientModel(0.0, None),
    "bws": PatientModel(5.0 * 9.81, 20000.0),
}
"""Patient models by name (``HipLiftConfig.patient``).

``"cooperative"`` (the default): a cooperative able-bodied participant, the rope just taut at
rest (T_0 = 0). ``"bws"``: the same participant under body-weight support from the robot's
harness: the rope carries T_0 = 5 kg × 9.81 m/s² = 49.05 N at rest — the paper's set-up (a
waist harness hung from a Motoman SIA-5F, rated payload 5 kg; the paper gives no support
percentage, see docs/systems/hip-lift.md) — carried by the therapist's hand in a demonstration,
by the impedance (eq. 5, no load feed-forward, as the paper) otherwise; below the supported rest
the stance leg carries the weight (20 kN/m, the order of the leg's vertical stiffness in
walking; an assumption, not from the paper)."""
HOME_JOINTS_RAD = (-0.6, 1.9)
"""Robot home joint angles: the lift axis at rest, rope just taut."""
MID_SWING = (0.10, 0.90)
"""The part of each swing (fractions of the swing) where the minimum toe clearance is taken."""


@dataclass(frozen=True)
class HipLiftConfig:
    """Configuration of the hip-lift simulator (SI; see the module docs for the model).

    Gait: ``cycles`` per episode (the paper: 10 per demonstration), ``cycle_s`` and
    ``stance_fraction`` ranges over subjects, ``cycle_sd`` per-cycle variability, ``height_m``,
    ``foot_drop_deg`` the cord's plantarflexion (range over subjects). Patient lift:
    ``lift_stiffness_n_per_m``, ``lift_damping_ns_per_m``, ``lift_mass_kg``; rope:
    ``rope_stiffness_n_per_m``, ``rope_damping_ns_per_m``. Robot: ``robot`` (plant),
    ``nominal_fraction`` (M̄, C̄ = true × this), impedance ``mass_d`` / ``damping_d`` (paper),
    ``stiffness_demonstration`` (0) and ``stiffness_imitation`` (911.29 N/m, the stiff-arm value;
    the paper's imitations used 311.29 N/m with ``velocity_feedforward`` off), the held axis
    ``hold_stiffness`` / ``hold_damping``. Therapist: ``therapist_skill``, ``therapist_lift_m``
    (mean peak target). Patient: ``patient`` (a name of :data:`PATIENTS`). Sensing:
    ``camera_hz``, ``marker_noise_m``. Limits (gates):
    ``rope_force_limit_n``, ``robot_speed_limit_m_s``, ``lift_limit_m`` (robot target above home).
    ``noise`` and ``subject_spread`` multiply the per-cycle and between-subject variability.
    """

    control_hz: float = 500.0
    camera_hz: float = 100.0
    record_hz: float = 100.0
    cycles: int = 10
    cycle_s: tuple[float, float] = (1.02, 1.16)
    cycle_sd: float = 0.015
    kinematic_sd: float = 0.04
    drop_sd_deg: float = 1.5
    stance_fraction: tuple[float, float] = (0.60, 0.63)
    height_m: tuple[float, float] = (1.65, 1.90)
    foot_drop_deg: tuple[float, float] = (15.0, 21.0)
    lift_stiffness_n_per_m: float = 80.0
    lift_damping_ns_per_m: float = 25.0
    lift_mass_kg: float = 2.0
    rope_stiffness_n_per_m: float = 4000.0
    rope_damping_ns_per_m: float = 20.0
    robot: RobotParams = field(default_factory=RobotParams)
    nominal_fraction: float = 0.7
    mass_d: float = 4.94
    damping_d: float = 80.52
    stiffness_demonstration: float = 0.0
    stiffness_imitation: float = 911.29
    velocity_feedforward: bool = True
    hold_stiffness: float = 3000.0
    hold_damping: float = 300.0
    therapist_skill: str = "experienced"
    therapist_lift_m: float = 0.065
    marker_noise_m: float = 0.0003
    rope_force_limit_n: float = 150.0
    robot_speed_limit_m_s: float = 1.0
    lift_limit_m: float = 0.15
    noise: float = 1.0
    subject_spread: float = 1.0
    population_seed: int = 0
    patient: str = "cooperative"

    def __post_init__(self) -> None:
        problems = []
        pos = ("control_hz", "camera_hz", "record_hz", "lift_mass_kg", "rope_stiffness_n_per_m",
               "mass_d", "rope_force_limit_n", "robot_speed_limit_m_s", "lift_limit_m")
        for name in pos:
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                problems.append(f"hip-lift: {name}={v!r}: expected a positive number")
        nonneg = ("lift_stiffness_n_per_m", "lift_damping_ns_per_m", "rope_damping_ns_per_m",
                  "damping_d", "stiffness_demonstration", "stiffness_imitation", "noise",
                  "subject_spread", "marker_noise_m", "cycle_sd", "therapist_lift_m",
                  "kinematic_sd", "drop_sd_deg")
        for name in nonneg:
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                problems.append(f"hip-lift: {name}={v!r}: expected a number >= 0")
        if not (isinstance(self.cycles, int) and self.cycles >= 1):
            problems.append(f"hip-lift: cycles={self.cycles!r}: expected an integer >= 1")
        rates_ok = all(isinstance(getattr(self, n), int | float) and getattr(self, n) > 0
                       for n in ("control_hz", "camera_hz", "record_hz"))
        if rates_ok:
            r_rec, r_cam = self.control_hz / self.record_hz, self.control_hz / self.camera_hz
            if not (abs(r_rec - round(r_rec)) < 1e-9 and abs(r_cam - round(r_cam)) < 1e-9
                    and round(r_rec) >= 1 and round(r_cam) % round(r_rec) == 0):
                problems.append(
                    "hip-lift: control_hz must be a whole multiple of record_hz, and record_hz "
                    "of camera_hz (e.g. 500, 100, 100)")
        if not 0.0 < self.nominal_fraction < 2.0:
            problems.append(
                f"hip-lift: nominal_fraction={self.nominal_fraction}: expected in (0, 2) "
                "(TDE is stable for M̄ < 2 M)"
            )
        for name in ("cycle_s", "stance_fraction", "height_m", "foot_drop_deg"):
            lo, hi = getattr(self, name)
            if not lo <= hi:
                problems.append(f"hip-lift: {name}=({lo}, {hi}): expected low <= high")
        lo, hi = self.stance_fraction
        if not 0.5 < lo <= hi < 0.8:
            problems.append("hip-lift: stance_fraction: expected within (0.5, 0.8)")
        if self.patient not in PATIENTS:
            problems.append(f"hip-lift: patient={self.patient!r}: expected one of "
                            f"{', '.join(PATIENTS)}")
        try:
            profile(self.therapist_skill)
        except ConfigError as err:
            problems.extend(err.problems)
        if problems:
            raise ConfigError(problems)


@dataclass
class HipLiftRun:
    """Result of :meth:`HipLiftBatch.run` for E episodes and C cycles (SI).

    ``min_clearance_m`` / ``max_clearance_m``: dict foot ("affected", "sound") -> (E, C) per
    swing; ``peak_rope_force_n``, ``peak_robot_speed_m_s``, ``finite`` (E, C) per cycle;
    ``trace``: per-signal (E, n) arrays at ``record_hz`` (``t_s`` (n,)), see :data:`TRACE`.
    """

    mode: str
    min_clearance_m: dict[str, Array]
    max_clearance_m: dict[str, Array]
    peak_rope_force_n: Array
    peak_robot_speed_m_s: Array
    finite: NDArray[np.bool_]
    trace: dict[str, Array]
    heel_strike_s: Array
    """(E, C + 1) affected-leg heel strikes, s."""
    toe_off_s: dict[str, Array]
    """foot -> (E, C) toe-off times of the swings, s."""
    subjects: Subjects


TRACE: dict[str, str] = {
    "toe_affected_x_m": "affected toe marker, forward (treadmill frame)",
    "toe_affected_y_m": "affected toe marker height above the belt (= toe clearance)",
    "toe_sound_x_m": "sound toe marker, forward",
    "toe_sound_y_m": "sound toe marker height",
    "robot_x_m": "end effector, held axis (robot base frame)",
    "robot_y_m": "end effector, lift axis (robot base frame): x_r",
    "robot_target_m": "lift-axis target x_r,d (imitation) / therapist target (demonstration)",
    "joint1_rad": "robot joint 1", "joint2_rad": "robot joint 2",
    "joint1_rad_s": "robot joint 1 velocity", "joint2_rad_s": "robot joint 2 velocity",
    "force_sensor_n": "wrist force sensor, lift axis (hand − rope)",
    "rope_force_n": "rope tension",
    "hand_force_n": "therapist's hand force",
    "hip_lift_m": "patient hip lift y_lift",
    "phase_affected": "affected-leg gait phase in [0, 1) from heel strike",
}


class HipLiftBatch:
    """E simulated patient + robot pairs; subjects from the cohort seed, noise from ``seed``.

    ``backend``: the control loop's implementation (:mod:`.loop`): ``"auto"`` (compiled where
    numba is installed), ``"numba"`` or ``"numpy"``; all give the same trajectories.
    """

    def __init__(
        self,
        n: int,
        *,
        seed: int = 0,
        config: HipLiftConfig | None = None,
        subjects: Sequence[int] | None = None,
        backend: str = "auto",
    ) -> None:
        if n < 1:
            raise ConfigError(f"hip-lift: n_episodes={n}: expected >= 1")
        self.n = int(n)
        self.config = config if config is not None else HipLiftConfig()
        self.seed = int(seed)
        if backend not in BACKENDS:
            raise ConfigError(
                f"hip-lift: backend {backend!r}: expected one of {', '.join(BACKENDS)}")
        self.backend = backend
        ids = [0] * self.n if subjects is None else [int(s) for s in subjects]
        if len(ids) != self.n:
            raise ConfigError(f"hip-lift: {len(ids)} subjects for {self.n} episodes")
        self.subject_ids = ids
        self.subjects = self._subjects(ids)
        self.tables = leg_tables()
        self._runs = 0

    def _subjects(self, ids: Sequence[int]) -> Subjects:
        c = self.config
        u = np.array([
            np.random.default_rng(np.random.SeedSequence(c.population_seed, spawn_key=(i,)))
            .uniform(0.0, 1.0, 5) for i in ids
        ])
        u = 0.5 + (u - 0.5) * min(c.subject_spread, 1.0)

        def pick(r: tuple[float, float], col: int) -> Array:
            return r[0] + (r[1] - r[0]) * u[:, col]

        cyc = pick(c.cycle_s, 1)
        h = pick(c.height_m, 0)
        return Subjects(
            height_m=h, cycle_s=cyc, stance_fraction=pick(c.stance_fraction, 2),
            drop_rad=np.deg2rad(pick(c.foot_drop_deg, 3)),
        )

    # ------------------------------------------------------------------------------------
    def run(self, mode: str, policy: Policy | None = None, *, cycles: int | None = None,
            seed: int | None = None) -> HipLiftRun:
        """Simulate ``cycles`` (default ``config.cycles``) in ``mode`` (see :data:`MODES`)."""
        if mode not in MODES:
            raise ConfigError(f"hip-lift: mode {mode!r}: expected one of {', '.join(MODES)}")
        if mode == "imitation" and policy is None:
            raise ConfigError("hip-lift: imitation needs a policy (patient state -> x_r)")
        c = self.config
        n_cyc = c.cycles if cycles is None else int(cycles)
        run_seed = self.seed if seed is None else int(seed)
        rng = np.random.default_rng(np.random.SeedSequence(run_seed, spawn_key=(MODES.index(mode),
                                                                                 self._runs)))
        self._runs += 1
        return _simulate(self, mode, policy, n_cyc, rng)


class RopePatient(RopeLift):
    """The rope and the patient's hip lift for E episodes (module doc, items 4 and 6)."""

    def __init__(self, c: HipLiftConfig, n: int) -> None:
        super().__init__(c.rope_stiffness_n_per_m, c.rope_damping_ns_per_m, c.lift_mass_kg,
                         c.lift_damping_ns_per_m, c.lift_stiffness_n_per_m, n,
                         PATIENTS[c.patient].harness_load_n,
                         PATIENTS[c.patient].support_stiffness_n_per_m)
        self.c = c


def gait_kinematics(
    b: HipLiftBatch, n_cyc: int, rng: np.random.Generator, cord: bool = True
) -> tuple[Array, dict[str, Array], NDArray[np.bool_]]:
    """Gait of every episode (independent of the lift, which only adds to the swing foot's height).

    ``cord``: the affected foot wears the foot-drop cord (False: the paper's baseline, a normal
    foot; the same random draws either way).

    Returns (heel strikes (E, C + 2), arrays, camera mask): ``t``, ``cycle``, ``t0`` at every
    control step (n,) / (E, n); the geometry (``phase``, toe positions, ``swing_*``) at the record
    steps (every ``control_hz / record_hz``-th, (E, n_rec)); the camera mask (n_rec,) marks the
    record samples that are tracker frames.
    """
    c, sub, tab, e = b.config, b.subjects, b.tables, b.n
    dt = 1.0 / c.control_hz
    durs = sub.cycle_s[:, None] * (1.0 + c.cycle_sd * c.noise * rng.standard_normal((e, n_cyc + 1)))
    hs = np.concatenate([np.zeros((e, 1)), np.cumsum(durs, axis=1)], axis=1)  # (E, C + 2)
    t_end = float(hs[:, n_cyc].max())
    n_steps = math.ceil(t_end / dt) + 1
    t = np.arange(n_steps) * dt
    idx = np.stack([np.minimum(np.searchsorted(hs[i], t, side="right") - 1, n_cyc)
                    for i in range(e)])  # (E, n): cycle index per step
    # per-row lookups by flat index (np.take: the same values as hs[rows, idx], several times
    # faster than two-dimensional fancy indexing)
    width = hs.shape[1]
    flat = idx + (np.arange(e) * width)[:, None]
    t0 = hs.ravel().take(flat)
    period = hs.ravel().take(flat + 1) - t0
    rec_every = round(c.control_hz / c.record_hz)
    g = slice(0, None, rec_every)  # geometry on the record grid only
    flat_g = flat[:, g]
    s_a = np.clip((t[None, g] - t0[:, g]) / period[:, g], 0.0, 1.0 - 1e-12)
    hh, sf = sub.height_m[:, None], sub.stance_fraction[:, None]
    # gait-to-gait variability: per leg and cycle, joint excursion factors and the cord's drop
    f = 1.0 + c.kinematic_sd * c.noise * rng.standard_normal((2, 3, e, n_cyc + 2))
    drop = sub.drop_rad[:, None] + np.deg2rad(c.drop_sd_deg) * c.noise * rng.standard_normal(
        (e, n_cyc + 2))
    s_s = np.mod(s_a + 0.5, 1.0)
    flat_s = flat_g + (s_a >= 0.5)  # the sound leg's own cycle (it starts half a cycle later)
    sc_a = (f[0, 0].ravel().take(flat_g), f[0, 1].ravel().take(flat_g),
            f[0, 2].ravel().take(flat_g))
    sc_s = (f[1, 0].ravel().take(flat_s), f[1, 1].ravel().take(flat_s),
            f[1, 2].ravel().take(flat_s))
    drop_a = drop.ravel().take(flat_g)
    tx_a, ty_a, sup_a, st_a = toe_and_support(tab, s_a, hh, sf, drop_a if cord else None, sc_a)
    tx_s, ty_s, sup_s, st_s = toe_and_support(tab, s_s, hh, sf, None, sc_s)
    y_hip = hip_height(sup_a, st_a, sup_s, st_s)
    cam_every = round(c.control_hz / c.camera_hz) // rec_every
    cam = np.arange(s_a.shape[1]) % cam_every == 0
    kin = {
        "t": t, "cycle": idx.astype(np.float64), "t0": t0, "period": period, "phase": s_a,
        "toe_a_x": tx_a, "toe_a_y0": y_hip + ty_a, "toe_s_x": tx_s, "toe_s_y0": y_hip + ty_s,
        "swing_a": 1.0 - st_a, "swing_s": 1.0 - st_s,
    }
    return hs, kin, cam


def patient_states(
    kin: dict[str, Array], cam: NDArray[np.bool_], camera_hz: float, noise_m: float,
    rng: np.random.Generator,
) -> tuple[Array, Array, Array]:
    """The tracker's toe markers at camera frames and the paper's patient state.

    Returns (affected toe x (E, F), sound toe x (E, F), state (E, F, 2) = [Δx_p, ẋ_p,u]) with
    Δx_p = sound − affected forward toe position, ẋ_p,u the sound toe's backward-difference
    forward velocity (0 at the first frame).
    """
    xa = kin["toe_a_x"][:, cam]
    xs = kin["toe_s_x"][:, cam]
    xa = xa + noise_m * rng.standard_normal(xa.shape)
    xs = xs + noise_m * rng.standard_normal(xs.shape)
    v = np.zeros_like(xs)
    v[:, 1:] = np.diff(xs, axis=1) * camera_hz
    return xa, xs, np.stack([xs - xa, v], axis=2)


def _simulate(
    b: HipLiftBatch, mode: str, policy: Policy | None, n_cyc: int, rng: np.random.Generator
) -> HipLiftRun:
    c, sub, e = b.config, b.subjects, b.n
    dt = 1.0 / c.control_hz
    baseline = mode == "baseline"
    hs, kin, cam = gait_kinematics(b, n_cyc, rng, cord=not baseline)
    n_steps = kin["t"].size
    rec_every = round(c.control_hz / c.record_hz)
    cam_every = round(c.control_hz / c.camera_hz)
    xa_cam, xs_cam, state = patient_states(kin, cam, c.camera_hz, c.marker_noise_m, rng)
    cam_idx = np.arange(n_steps) // cam_every  # the latest camera frame at each control step
    rp = c.robot
    th = np.tile(np.asarray(HOME_JOINTS_RAD), (e, 1))
    home = forward(rp, th)[0]
    # the lift-axis target per step (absolute, robot base frame), or the therapist's draws
    target: Array | None = None
    v_target: Array | None = None
    therapist = None
    prof = profile(c.therapist_skill)
    if mode == "imitation" and policy is not None:
        f = state.shape[1]
        xr = np.asarray(policy(state.reshape(e * f, 2)), dtype=np.float64).reshape(e, f)
        xr = np.clip(xr, home[1], home[1] + c.lift_limit_m)
        target = xr[:, cam_idx]
        v_target = np.zeros((e, n_steps))
        if c.velocity_feedforward:  # ẋ_d: backward difference of the held targets
            vd = np.zeros_like(xr)
            vd[:, 1:] = np.diff(xr, axis=1) * c.camera_hz
            v_target = vd[:, cam_idx]
    elif mode == "demonstration":
        amp = c.therapist_lift_m * np.clip(
            1.0 + prof.amplitude_sd * c.noise * rng.standard_normal((e, n_cyc + 2)), 0.2, None)
        shift = prof.timing_sd * c.noise * rng.standard_normal((e, n_cyc + 2))
        therapist = TherapistInputs(
            profile=prof, cycle=kin["cycle"].astype(np.int64), t_s=kin["t"], heel_strike_s=hs,
            amplitude_m=amp, shift=shift, cycle_s=sub.cycle_s,
            stance_fraction=sub.stance_fraction, lift_limit_m=c.lift_limit_m)
    else:
        target = np.full((e, n_steps), home[1])
        v_target = np.zeros((e, n_steps))
    k_lift = c.stiffness_demonstration if mode == "demonstration" else c.stiffness_imitation
    li = LoopInputs(
        true=rp, nominal=rp.scaled(c.nominal_fraction), th0=th, target=target,
        v_target=v_target, therapist=therapist,
        m_d=np.array([c.mass_d, c.mass_d]), b_d=np.array([c.hold_damping, c.damping_d]),
        k_d=np.array([c.hold_stiffness, k_lift]), x_hold=float(home[0]), home_y=float(home[1]),
        k_rope=0.0 if baseline else c.rope_stiffness_n_per_m,
        c_rope=0.0 if baseline else c.rope_damping_ns_per_m, m_pat=c.lift_mass_kg,
        b_pat=c.lift_damping_ns_per_m, k_pat=c.lift_stiffness_n_per_m,
        k_hand=prof.hand_stiffness_n_per_m, b_hand=prof.hand_damping_ns_per_m, b_ff=c.damping_d,
        dt=dt, rec_every=rec_every, n_steps=n_steps,
        preload_n=0.0 if baseline else PATIENTS[c.patient].harness_load_n,
        k_below=None if baseline else PATIENTS[c.patient].support_stiffness_n_per_m,
    )
    rec_arr, final = run_loop(li, b.backend)
    rec = dict(zip(RECORDED, rec_arr, strict=True))
    lift_speed = rec.pop("lift_speed_m_s")
    finite: NDArray[np.bool_] = np.asarray(np.isfinite(final).all(axis=1))
    sel = np.arange(0, n_steps, rec_every)
    trace = dict(rec)
    trace["t_s"] = np.broadcast_to(kin["t"][sel], (e, sel.size)).copy()
    trace["toe_affected_x_m"] = kin["toe_a_x"]
    trace["toe_sound_x_m"] = kin["toe_s_x"]
    trace["toe_affected_y_m"] = kin["toe_a_y0"] + kin["swing_a"] * rec["hip_lift_m"]
    trace["toe_sound_y_m"] = kin["toe_s_y0"] + kin["swing_s"] * rec["hip_lift_m"]
    trace["force_sensor_n"] = rec["hand_force_n"] - rec["rope_force_n"]
    trace["phase_affected"] = kin["phase"]
    trace["camera_t_s"] = np.broadcast_to(kin["t"][sel][cam], (e, int(cam.sum()))).copy()
    trace["camera_toe_affected_x_m"] = xa_cam
    trace["camera_toe_sound_x_m"] = xs_cam
    trace["camera_state_dx_m"] = state[:, :, 0]
    trace["camera_state_v_m_s"] = state[:, :, 1]
    return _metrics(b, mode, trace, hs[:, : n_cyc + 1], n_cyc, finite, lift_speed)


def _segments(ufunc: np.ufunc, vals: Array, t: Array, lo: Array, hi: Array,
              empty: float) -> Array:
    """``ufunc`` reduced over the samples of each row with ``lo <= t < hi`` (E, C); ``empty``
    where a window holds no sample. ``vals`` (E, n) on the sorted grid ``t`` (n,); ``lo``, ``hi``
    (E, C) the windows of each row (same samples as masking ``(t >= lo) & (t < hi)``)."""
    e, n = vals.shape
    off = (np.arange(e) * n)[:, None]
    starts = (np.searchsorted(t, lo, side="left") + off).ravel()
    ends = (np.searchsorted(t, hi, side="left") + off).ravel()
    idx = np.empty(2 * starts.size, dtype=np.intp)
    idx[0::2], idx[1::2] = starts, ends
    ext = np.append(vals.ravel(), empty)  # a window may end at the last sample
    out: Array = ufunc.reduceat(ext, idx)[0::2]
    out[ends <= starts] = empty
    return out.reshape(lo.shape)


def _metrics(
    b: HipLiftBatch, mode: str, trace: dict[str, Array], hs: Array, n_cyc: int,
    finite_all: NDArray[np.bool_], lift_speed: Array,
) -> HipLiftRun:
    """Per-swing clearance and per-cycle peaks from the recorded trace (``lift_speed`` (E, n):
    the end effector's lift-axis velocity at the record steps, m/s)."""
    sub = b.subjects
    t = trace["t_s"][0]
    sf = sub.stance_fraction[:, None]
    period = np.diff(hs, axis=1)  # (E, C)
    mins: dict[str, Array] = {}
    maxs: dict[str, Array] = {}
    toe_off: dict[str, Array] = {}
    # affected swing of cycle c: [hs_c + sf T_c, hs_{c+1}); sound: half a cycle earlier
    starts = {"affected": hs[:, :-1] + sf * period, "sound": hs[:, :-1] + (sf - 0.5) * period}
    for foot, key in (("affected", "toe_affected_y_m"), ("sound", "toe_sound_y_m")):
        lo = starts[foot]
        hi = lo + (1.0 - sf) * period
        toe_off[foot] = lo
        w_lo = lo + MID_SWING[0] * (hi - lo)
        w_hi = lo + MID_SWING[1] * (hi - lo)
        mins[foot] = _segments(np.minimum, trace[key], t, w_lo, w_hi, np.inf)
        maxs[foot] = _segments(np.maximum, trace[key], t, lo, hi, -np.inf)
    c_lo, c_hi = hs[:, :-1], hs[:, 1:]
    rope = _segments(np.maximum, trace["rope_force_n"], t, c_lo, c_hi, -np.inf)
    spd = _segments(np.maximum, np.abs(lift_speed), t, c_lo, c_hi, -np.inf)
    bad = np.zeros(lift_speed.shape)
    for k in TRACE:
        bad += ~np.isfinite(trace[k])
    fin = (_segments(np.maximum, bad, t, c_lo, c_hi, 0.0) == 0.0) & finite_all[:, None]
    for foot in mins:
        fin &= np.isfinite(mins[foot]) & np.isfinite(maxs[foot])
    return HipLiftRun(
        mode=mode, min_clearance_m=mins, max_clearance_m=maxs, peak_rope_force_n=rope,
        peak_robot_speed_m_s=spd, finite=fin, trace=trace, heel_strike_s=hs, toe_off_s=toe_off,
        subjects=sub,
    )
