"""The hip-lift control loop: robot (eq. 1 + eq. 7), rope and patient, stepped at the control rate.

One call integrates E episodes over n control steps and records the loop's signals at every
``rec_every``-th step. Two implementations of the same equations, in the same floating-point
order:

- :func:`loop_numpy` — one Python loop over steps, numpy over episodes (:class:`.FusedLoop` +
  :class:`RopeLift`); always available;
- the compiled kernel (:func:`loop_compiled`, numba, the ``fast`` extra, imported lazily and cached
  on disk): one loop over episodes × steps on scalars, so no per-step Python overhead.
  ``tests/replay/systems/hip_lift/test_hip_lift_speed.py`` checks both give the same
  trajectories (to 1e-9) as the numpy loop.

:func:`run_loop` picks the compiled kernel when numba imports (``backend="auto"``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from replay.systems.hip_lift.robot import FusedLoop, RobotParams
from replay.systems.hip_lift.therapist import TherapistProfile, lift_profile

__all__ = [
    "BACKENDS",
    "RECORDED",
    "LoopInputs",
    "RopeLift",
    "TherapistInputs",
    "compiled_available",
    "loop_compiled",
    "loop_numpy",
    "run_loop",
    "therapist_targets",
]

Array = NDArray[np.float64]
BACKENDS: tuple[str, ...] = ("auto", "numba", "numpy")
RECORDED: tuple[str, ...] = ("robot_x_m", "robot_y_m", "joint1_rad", "joint2_rad",
                             "joint1_rad_s", "joint2_rad_s", "rope_force_n", "hand_force_n",
                             "hip_lift_m", "lift_speed_m_s", "robot_target_m")
"""The signals recorded by the loop, in the order of the (11, E, n_rec) output (``lift_speed_m_s``:
the end effector's lift-axis velocity ẋ_lift, m/s; ``robot_target_m``: the lift-axis target)."""


@dataclass(frozen=True)
class TherapistInputs:
    """The simulated therapist of a demonstration: the per-cycle draws from which the target lift
    r, ṙ is computed at every control step (:func:`therapist_targets`).

    ``cycle`` (E, n) the affected leg's cycle index per control step, ``t_s`` (n,) the step
    times; per episode and cycle (E, W): ``heel_strike_s``, ``amplitude_m``, ``shift`` (timing
    offset, fraction of the cycle); per episode (E,): ``cycle_s`` (the nominal cycle, the
    perceived period of the first cycle), ``stance_fraction``; ``lift_limit_m`` the robot's
    travel above home (the target is clamped there, ṙ = 0 while clamped).
    """

    profile: TherapistProfile
    cycle: NDArray[np.int64]
    t_s: Array
    heel_strike_s: Array
    amplitude_m: Array
    shift: Array
    cycle_s: Array
    stance_fraction: Array
    lift_limit_m: float


def therapist_targets(th: TherapistInputs) -> tuple[Array, Array]:
    """(r, ṙ) (E, n): the therapist's target lift (m) and its rate (m/s) at every control step.

    Perceived phase = time since the last affected heel strike / the previous cycle's duration;
    the previous cycle's lift is included where it runs past heel strike (:mod:`.therapist`).
    """
    ci = th.cycle
    e, width = th.heel_strike_s.shape
    off = (np.arange(e) * width)[:, None]
    f_ci, f_prev = ci + off, np.maximum(ci - 1, 0) + off
    first = ci == 0
    hs = th.heel_strike_s.ravel()
    t0 = hs.take(f_ci)
    t_prev = np.where(first, th.cycle_s[:, None], t0 - hs.take(f_prev))
    s_perc = (th.t_s[None, :] - t0) / t_prev
    amp_prev = np.where(first, 0.0, th.amplitude_m.ravel().take(f_prev))
    r, dr = lift_profile(th.profile, s_perc, t_prev, th.stance_fraction[:, None],
                         th.amplitude_m.ravel().take(f_ci), th.shift.ravel().take(f_ci),
                         amp_prev, th.shift.ravel().take(f_prev))
    over = r > th.lift_limit_m
    return np.minimum(r, th.lift_limit_m), np.where(over, 0.0, dr)


@dataclass(frozen=True)
class LoopInputs:
    """Everything one run of the loop needs (SI).

    ``th0`` (E, 2) initial joint angles (rad, at rest); ``target`` / ``v_target`` (E, n) the
    lift-axis target x_d (m, robot base frame) and ẋ_d (m/s) per control step, or ``therapist``
    (a demonstration: the target is home + the therapist's r, ẋ_d = 0, and the hand pushes);
    impedance
    ``m_d``, ``b_d``, ``k_d`` (2,) per Cartesian axis [hold, lift]; ``x_hold`` / ``home_y`` the
    home position of the end effector (m); rope ``k_rope`` (N/m), ``c_rope`` (N·s/m); patient
    ``m_pat`` (kg), ``b_pat`` (N·s/m), ``k_pat`` (N/m); hand ``k_hand``, ``b_hand`` and its
    damping feed-forward ``b_ff`` (= B_d); ``dt`` the control step (s); ``preload_n`` the
    harness load the rope carries at the patient's supported rest (N; 0: the rope just taut, the
    ``cooperative`` patient; see :data:`.physics.PATIENTS`): tension
    ``T = max(0, preload + k_rope s + c_rope ṡ)`` while ``preload + k_rope s > 0``, the patient
    ``m ÿ + b ẏ + k y = T − preload`` (y from the supported rest; ``k = k_below`` where y < 0,
    the stance leg taking back the weight the harness gave up; None: ``k_pat``) and, in a
    demonstration, the therapist's hand carries the preload as feed-forward.
    """

    true: RobotParams
    nominal: RobotParams
    th0: Array
    target: Array | None
    v_target: Array | None
    therapist: TherapistInputs | None
    m_d: Array
    b_d: Array
    k_d: Array
    x_hold: float
    home_y: float
    k_rope: float
    c_rope: float
    m_pat: float
    b_pat: float
    k_pat: float
    k_hand: float
    b_hand: float
    b_ff: float
    dt: float
    rec_every: int
    n_steps: int
    preload_n: float = 0.0
    k_below: float | None = None


class RopeLift:
    """The rope and the patient's hip lift for E episodes (physics module doc, items 4 and 6)."""

    def __init__(self, k_rope: float, c_rope: float, m: float, b: float, k: float,
                 n: int, preload_n: float = 0.0, k_below: float | None = None) -> None:
        self.k_rope, self.c_rope, self.m, self.b, self.k = k_rope, c_rope, m, b, k
        self.preload_n = preload_n
        self.k_below = k if k_below is None else k_below
        self.y = np.zeros(n)
        self.dy = np.zeros(n)

    def rope(self, x_lift: Array, v_lift: Array) -> Array:
        """Rope tension (E,) N for the robot's lift-axis displacement and velocity."""
        stretch = x_lift - self.y
        t = self.k_rope * stretch + self.c_rope * (v_lift - self.dy) + self.preload_n
        out: Array = np.maximum(0.0, t) * (self.k_rope * stretch + self.preload_n > 0.0)
        return out

    def step(self, rope: Array, dt: float) -> None:
        """Advance ``m ÿ + b ẏ + k y = T − preload`` by one step (semi-implicit Euler)."""
        k = self.k if self.k_below == self.k else np.where(self.y < 0.0, self.k_below, self.k)
        acc = (rope - self.preload_n - self.b * self.dy - k * self.y)
        self.dy = self.dy + dt * acc / self.m
        self.y = self.y + dt * self.dy


def _targets(li: LoopInputs) -> tuple[Array, Array, Array, Array]:
    """(target, v_target, r, dr), each (E, n), of a run (r = dr = 0 without a therapist)."""
    e, n = li.th0.shape[0], li.n_steps
    if li.therapist is not None:
        r, dr = therapist_targets(li.therapist)
        return li.home_y + r, np.zeros((e, n)), r, dr
    if li.target is None or li.v_target is None:
        raise ConfigError("hip-lift loop: a target (and its rate) or a therapist is needed")
    zeros = np.zeros((e, n))
    return li.target, li.v_target, zeros, zeros


def loop_numpy(li: LoopInputs) -> tuple[Array, Array]:
    """The loop in numpy over episodes: (recorded (11, E, n_rec), final state (E, 5)).

    Final state columns: θ1, θ2 (rad), θ̇1, θ̇2 (rad/s), y_lift (m).
    """
    e, n_steps = li.th0.shape[0], li.n_steps
    target, v_target, r, dr = _targets(li)
    demo = li.therapist is not None
    rec_every = li.rec_every
    arm = FusedLoop(li.true, li.nominal, li.th0, li.m_d, li.b_d, li.k_d, li.x_hold, li.dt)
    pat = RopeLift(li.k_rope, li.c_rope, li.m_pat, li.b_pat, li.k_pat, e, li.preload_n,
                   li.k_below)
    n_rec = (n_steps + rec_every - 1) // rec_every
    rec = np.zeros((len(RECORDED), e, n_rec))
    zeros = np.zeros(e)
    for k in range(n_steps):
        ex, ey, _, v_lift = arm.ee()
        x_lift = ey - li.home_y
        if demo:
            hand = (li.k_hand * (r[:, k] - x_lift) + li.b_hand * (dr[:, k] - v_lift)
                    + li.k_pat * r[:, k] + li.b_ff * dr[:, k] + li.preload_n)
        else:
            hand = zeros
        rope = pat.rope(x_lift, v_lift)
        if k % rec_every == 0:
            i = k // rec_every
            for j, val in enumerate((ex, ey, arm.t1, arm.t2, arm.w1, arm.w2, rope, hand, pat.y,
                                     v_lift, target[:, k])):
                rec[j, :, i] = val
        arm.step(hand - rope, target[:, k], v_target[:, k])
        pat.step(rope, li.dt)
    final = np.stack([arm.t1, arm.t2, arm.w1, arm.w2, pat.y], axis=1)
    return rec, final


def _params(li: LoopInputs) -> Array:
    """The scalar constants of the compiled kernel, in its order."""
    p, q = li.true, li.nominal
    cp, cq = FusedLoop.consts_of(p), FusedLoop.consts_of(q)
    return np.array([
        p.l1, p.l2, *cp, *cq, p.viscous1, p.viscous2, p.coulomb1, p.coulomb2,
        li.m_d[0], li.m_d[1], li.b_d[0], li.b_d[1], li.k_d[0], li.k_d[1], li.x_hold, li.home_y,
        li.k_rope, li.c_rope, li.m_pat, li.b_pat, li.k_pat, li.k_hand, li.b_hand, li.b_ff,
        li.dt, float(li.therapist is not None), float(li.rec_every), *_therapist_params(li),
        li.preload_n, li.k_pat if li.k_below is None else li.k_below,
    ], dtype=np.float64)


def _therapist_params(li: LoopInputs) -> tuple[float, float, float, float]:
    th = li.therapist
    if th is None:
        return 0.0, 0.0, 0.0, 0.0
    p = th.profile
    return (p.onset_before_toe_off, p.peak_in_swing, p.release_after_heel_strike,
            th.lift_limit_m)


def _kernel(par: Array, th0: Array, target: Array, v_target: Array, cyc: NDArray[np.int64],
            t_s: Array, hs: Array, amp: Array, shift: Array, subj: Array, rec: Array,
            final: Array) -> None:  # pragma: no cover - run compiled by numba
    """Scalar form of :func:`loop_numpy` and :func:`therapist_targets` (same operations in the
    same order), one episode at a time; fills ``rec`` (11, E, n_rec) and ``final`` (E, 5).

    Demonstration (``par[31]``): the therapist's target from ``cyc`` (E, n), ``t_s`` (n,), the
    per-cycle ``hs``, ``amp``, ``shift`` (E, W) and ``subj`` (E, 2) = [cycle_s, stance_fraction];
    otherwise the given ``target`` / ``v_target`` (E, n).
    """
    l1, l2 = par[0], par[1]
    a_p, m22c_p, hb_p, r2_p = par[2], par[3], par[4], par[5]
    a_q, m22c_q, hb_q, r2_q = par[6], par[7], par[8], par[9]
    visc1, visc2, coul1, coul2 = par[10], par[11], par[12], par[13]
    md0, md1, bd0, bd1, kd0, kd1 = par[14], par[15], par[16], par[17], par[18], par[19]
    x_hold, home_y = par[20], par[21]
    k_rope, c_rope, m_pat, b_pat, k_pat = par[22], par[23], par[24], par[25], par[26]
    k_hand, b_hand, b_ff, dt = par[27], par[28], par[29], par[30]
    demo = par[31] != 0.0
    rec_every = int(par[32])
    onset, peak, release, lift_limit = par[33], par[34], par[35], par[36]
    preload, k_below = par[37], par[38]
    n_ep, n_steps = th0.shape[0], t_s.shape[0]
    half_pi = 0.5 * math.pi
    for e in range(n_ep):
        t1, t2 = th0[e, 0], th0[e, 1]
        w1 = 0.0
        w2 = 0.0
        y = 0.0
        dy = 0.0
        started = False
        tp1 = tp2 = jp1 = jp2 = wp1 = wp2 = mp11 = mp12 = mp22 = cp1 = cp2 = 0.0
        for k in range(n_steps):
            c1, s1 = math.cos(t1), math.sin(t1)
            c12, s12 = math.cos(t1 + t2), math.sin(t1 + t2)
            x = l1 * c1 + l2 * c12
            yy = l1 * s1 + l2 * s12
            j11, j12 = -l1 * s1 - l2 * s12, -l2 * s12
            j21, j22 = l1 * c1 + l2 * c12, l2 * c12
            vx = j11 * w1 + j12 * w2
            vy = j21 * w1 + j22 * w2
            x_lift = yy - home_y
            if demo:  # therapist_targets + lift_profile + _bump, per step
                cc = cyc[e, k]
                t0 = hs[e, cc]
                if cc == 0:
                    pc = 0
                    t_prev = subj[e, 0]
                    amp_prev = 0.0
                else:
                    pc = cc - 1
                    t_prev = t0 - hs[e, pc]
                    amp_prev = amp[e, pc]
                s_now = (t_s[k] - t0) / t_prev
                sf = subj[e, 1]
                on = sf - onset
                pk = sf + peak * (1.0 - sf)
                off = 1.0 + release
                v1 = d1 = v0 = d0 = 0.0
                for j in range(2):  # this cycle's lift, then the previous one's tail
                    sh = shift[e, cc] if j == 0 else shift[e, pc]
                    sj = s_now if j == 0 else s_now + 1.0
                    b_on, b_pk, b_off = on + sh, pk + sh, off + sh
                    vj = dj = 0.0
                    if sj >= b_on and sj < b_pk:
                        w = max(b_pk - b_on, 1e-9)
                        xx = math.pi * ((sj - b_on) / w)
                        vj = 0.5 * (1.0 + -1.0 * math.cos(xx))
                        dj = half_pi * math.sin(xx) / w
                    elif sj >= b_pk and sj < b_off:
                        w = max(b_off - b_pk, 1e-9)
                        xx = math.pi * ((sj - b_pk) / w)
                        vj = 0.5 * (1.0 + 1.0 * math.cos(xx))
                        dj = -half_pi * math.sin(xx) / w
                    if j == 0:
                        v1, d1 = vj, dj
                    else:
                        v0, d0 = vj, dj
                r_k = amp[e, cc] * v1 + amp_prev * v0
                dr_k = (amp[e, cc] * d1 + amp_prev * d0) / t_prev
                if r_k > lift_limit:
                    r_k = lift_limit
                    dr_k = 0.0
                tgt = home_y + r_k
                v_tgt = 0.0
                hand = (k_hand * (r_k - x_lift) + b_hand * (dr_k - vy)
                        + k_pat * r_k + b_ff * dr_k + preload)
            else:
                tgt = target[e, k]
                v_tgt = v_target[e, k]
                hand = 0.0
            stretch = x_lift - y
            tt = k_rope * stretch + c_rope * (vy - dy) + preload
            taut = k_rope * stretch + preload > 0.0
            rope = (tt if (tt > 0.0 or tt != tt) else 0.0) * (1.0 if taut else 0.0)
            if k % rec_every == 0:
                i = k // rec_every
                rec[0, e, i] = x
                rec[1, e, i] = yy
                rec[2, e, i] = t1
                rec[3, e, i] = t2
                rec[4, e, i] = w1
                rec[5, e, i] = w2
                rec[6, e, i] = rope
                rec[7, e, i] = hand
                rec[8, e, i] = y
                rec[9, e, i] = vy
                rec[10, e, i] = tgt
            # controller (eq. 7), as FusedLoop.step
            f_lift = hand - rope
            c2, s2 = math.cos(t2), math.sin(t2)
            w12 = w1 + w2
            bx = -l1 * c1 * w1 * w1 - l2 * c12 * w12 * w12
            by = -l1 * s1 * w1 * w1 - l2 * s12 * w12 * w12
            ax = -(bd0 * vx + kd0 * (x - x_hold)) / md0
            ay = -(bd1 * (vy - v_tgt) + kd1 * (yy - tgt) - f_lift) / md1
            det = j11 * j22 - j12 * j21
            ux, uy = ax - bx, ay - by
            q1 = (j22 * ux - j12 * uy) / det
            q2 = (-j21 * ux + j11 * uy) / det
            n11, n12, n22 = a_q + 2.0 * hb_q * c2, m22c_q + hb_q * c2, m22c_q + r2_q
            hq = hb_q * s2
            cc1, cc2 = -hq * (2.0 * w1 * w2 + w2 * w2), hq * w1 * w1
            jt1, jt2 = j21 * f_lift, j22 * f_lift
            if started:  # eq. 4
                a1, a2 = (w1 - wp1) / dt, (w2 - wp2) / dt
                nt1 = tp1 + jp1 - (mp11 * a1 + mp12 * a2) - cp1
                nt2 = tp2 + jp2 - (mp12 * a1 + mp22 * a2) - cp2
            else:
                nt1 = nt2 = 0.0
            tau1 = n11 * q1 + n12 * q2 + cc1 + nt1 - jt1
            tau2 = n12 * q1 + n22 * q2 + cc2 + nt2 - jt2
            tp1, tp2, jp1, jp2, wp1, wp2 = tau1, tau2, jt1, jt2, w1, w2
            mp11, mp12, mp22, cp1, cp2 = n11, n12, n22, cc1, cc2
            started = True
            # plant (eq. 1)
            m11, m12, m22 = a_p + 2.0 * hb_p * c2, m22c_p + hb_p * c2, m22c_p + r2_p
            hp = hb_p * s2
            r1 = (tau1 + jt1 + hp * (2.0 * w1 * w2 + w2 * w2)
                  - visc1 * w1 - coul1 * math.tanh(w1 / 0.01))
            r2 = (tau2 + jt2 - hp * w1 * w1 - visc2 * w2 - coul2 * math.tanh(w2 / 0.01))
            dm = m11 * m22 - m12 * m12
            w1 = w1 + dt * (m22 * r1 - m12 * r2) / dm
            w2 = w2 + dt * (-m12 * r1 + m11 * r2) / dm
            t1 = t1 + dt * w1
            t2 = t2 + dt * w2
            # patient (semi-implicit Euler), as RopeLift.step
            kk = k_below if y < 0.0 else k_pat
            acc = (rope - preload - b_pat * dy - kk * y)
            dy = dy + dt * acc / m_pat
            y = y + dt * dy
        final[e, 0] = t1
        final[e, 1] = t2
        final[e, 2] = w1
        final[e, 3] = w2
        final[e, 4] = y


_COMPILED: list[Callable[..., None]] = []


def _compile() -> Callable[..., None] | None:
    """The numba-compiled kernel (cached on disk), or None where numba is not installed."""
    if _COMPILED:
        return _COMPILED[0]
    try:
        import numba
    except ImportError:
        return None
    njit: Any = numba.njit
    fn: Callable[..., None] = njit(cache=True, nogil=True)(_kernel)
    _COMPILED.append(fn)
    return fn


def compiled_available() -> bool:
    """True where the compiled kernel can be used (numba installed: the ``fast`` extra)."""
    return _compile() is not None


def loop_compiled(li: LoopInputs) -> tuple[Array, Array]:
    """:func:`loop_numpy` by the numba kernel; :class:`ConfigError` without numba."""
    fn = _compile()
    if fn is None:
        raise ConfigError("hip-lift: backend 'numba' needs numba: pip install 'gaitdata[fast]' "
                          "(or use backend 'numpy')")
    e, n_steps = li.th0.shape[0], li.n_steps
    n_rec = (n_steps + li.rec_every - 1) // li.rec_every
    rec = np.zeros((len(RECORDED), e, n_rec))
    final = np.zeros((e, 5))
    c = np.ascontiguousarray
    none2, none_i = np.zeros((1, 1)), np.zeros((1, 1), dtype=np.int64)
    th = li.therapist
    if th is not None:
        cyc, t_s = c(th.cycle, dtype=np.int64), c(th.t_s, dtype=np.float64)
        hs, amp = c(th.heel_strike_s, dtype=np.float64), c(th.amplitude_m, dtype=np.float64)
        shift = c(th.shift, dtype=np.float64)
        subj = c(np.stack([th.cycle_s, th.stance_fraction], axis=1), dtype=np.float64)
        target = v_target = none2
    else:
        if li.target is None or li.v_target is None:
            raise ConfigError("hip-lift loop: a target (and its rate) or a therapist is needed")
        cyc, hs, amp, shift, subj = none_i, none2, none2, none2, none2
        t_s = np.zeros(n_steps)
        target, v_target = c(li.target, dtype=np.float64), c(li.v_target, dtype=np.float64)
    fn(_params(li), c(li.th0, dtype=np.float64), target, v_target, cyc, t_s, hs, amp, shift,
       subj, rec, final)
    return rec, final


def run_loop(li: LoopInputs, backend: str = "auto") -> tuple[Array, Array]:
    """The loop by ``backend`` (see :data:`BACKENDS`; ``auto``: compiled where available)."""
    if backend not in BACKENDS:
        raise ConfigError(f"hip-lift: backend {backend!r}: expected one of {', '.join(BACKENDS)}")
    if backend == "numpy" or (backend == "auto" and not compiled_available()):
        return loop_numpy(li)
    return loop_compiled(li)
