"""Today's hip-lift path (before the compiled loop), kept verbatim as the reference of the
equality tests: gait kinematics, therapist profile, the numpy loop over control steps
(:class:`FusedLoop` + :class:`RopePatient`) and the metrics, as of commit 0c6829d.

``simulate_today(batch, mode, policy, cycles, rng)`` returns the :class:`HipLiftRun` that
``HipLiftBatch.run`` returned then for the same generator.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from replay.systems.hip_lift.physics import (
    HOME_JOINTS_RAD,
    MID_SWING,
    TRACE,
    HipLiftBatch,
    HipLiftRun,
    Policy,
    RopePatient,
    patient_states,
)
from replay.systems.hip_lift.robot import FusedLoop, forward, jacobian
from replay.systems.hip_lift.therapist import TherapistProfile, profile
from replay.systems.hip_lift.walker import hip_height, toe_and_support

Array = NDArray[np.float64]


def gait_kinematics_today(
    b: HipLiftBatch, n_cyc: int, rng: np.random.Generator
) -> tuple[Array, dict[str, Array], NDArray[np.bool_]]:
    """Gait of every episode (independent of the lift, which only adds to the swing foot's height).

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
    rows = np.arange(e)[:, None]
    t0 = hs[rows, idx]
    period = hs[rows, idx + 1] - t0
    s_a = np.clip((t[None, :] - t0) / period, 0.0, 1.0 - 1e-12)
    rec_every = round(c.control_hz / c.record_hz)
    g = slice(0, None, rec_every)  # geometry on the record grid only
    idx_g, s_a, rows_g = idx[:, g], s_a[:, g], rows
    hh, sf = sub.height_m[:, None], sub.stance_fraction[:, None]
    # gait-to-gait variability: per leg and cycle, joint excursion factors and the cord's drop
    f = 1.0 + c.kinematic_sd * c.noise * rng.standard_normal((2, 3, e, n_cyc + 2))
    drop = sub.drop_rad[:, None] + np.deg2rad(c.drop_sd_deg) * c.noise * rng.standard_normal(
        (e, n_cyc + 2))
    s_s = np.mod(s_a + 0.5, 1.0)
    idx_s = idx_g + (s_a >= 0.5)  # the sound leg's own cycle (it starts half a cycle later)
    sc_a = (f[0, 0][rows_g, idx_g], f[0, 1][rows_g, idx_g], f[0, 2][rows_g, idx_g])
    sc_s = (f[1, 0][rows_g, idx_s], f[1, 1][rows_g, idx_s], f[1, 2][rows_g, idx_s])
    tx_a, ty_a, sup_a, st_a = toe_and_support(tab, s_a, hh, sf, drop[rows_g, idx_g], sc_a)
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


def simulate_today(
    b: HipLiftBatch, mode: str, policy: Policy | None, n_cyc: int, rng: np.random.Generator
) -> HipLiftRun:
    c, sub, e = b.config, b.subjects, b.n
    dt = 1.0 / c.control_hz
    hs, kin, cam = gait_kinematics_today(b, n_cyc, rng)
    n_steps = kin["t"].size
    rec_every = round(c.control_hz / c.record_hz)
    cam_every = round(c.control_hz / c.camera_hz)
    xa_cam, xs_cam, state = patient_states(kin, cam, c.camera_hz, c.marker_noise_m, rng)
    cam_idx = np.arange(n_steps) // cam_every  # the latest camera frame at each control step
    rp = c.robot
    th = np.tile(np.asarray(HOME_JOINTS_RAD), (e, 1))
    dth = np.zeros((e, 2))
    home = forward(rp, th)[0]
    # the lift-axis target per step (absolute, robot base frame) and the hand's force terms
    target = np.full((e, n_steps), home[1])
    v_target = np.zeros((e, n_steps))
    r = dr = np.zeros((e, n_steps))
    prof = profile(c.therapist_skill)
    if mode == "imitation" and policy is not None:
        f = state.shape[1]
        xr = np.asarray(policy(state.reshape(e * f, 2)), dtype=np.float64).reshape(e, f)
        xr = np.clip(xr, home[1], home[1] + c.lift_limit_m)
        target = xr[:, cam_idx]
        if c.velocity_feedforward:  # ẋ_d: backward difference of the held targets
            vd = np.zeros_like(xr)
            vd[:, 1:] = np.diff(xr, axis=1) * c.camera_hz
            v_target = vd[:, cam_idx]
    elif mode == "demonstration":
        amp = c.therapist_lift_m * np.clip(
            1.0 + prof.amplitude_sd * c.noise * rng.standard_normal((e, n_cyc + 2)), 0.2, None)
        shift = prof.timing_sd * c.noise * rng.standard_normal((e, n_cyc + 2))
        rows = np.arange(e)[:, None]
        ci = kin["cycle"].astype(np.int64)
        prev = np.maximum(ci - 1, 0)
        t_prev = np.where(ci > 0, hs[rows, ci] - hs[rows, prev], sub.cycle_s[:, None])
        s_perc = (kin["t"][None, :] - kin["t0"]) / t_prev
        amp_prev = np.where(ci > 0, amp[rows, prev], 0.0)
        r, dr = _lift_profile(prof, s_perc, t_prev, sub.stance_fraction[:, None], amp[rows, ci],
                             shift[rows, ci], amp_prev, shift[rows, prev])
        over = r > c.lift_limit_m
        r = np.minimum(r, c.lift_limit_m)
        dr = np.where(over, 0.0, dr)
        target = home[1] + r
    k_lift = c.stiffness_demonstration if mode == "demonstration" else c.stiffness_imitation
    m_d = np.array([c.mass_d, c.mass_d])
    b_d = np.array([c.hold_damping, c.damping_d])
    k_d = np.array([c.hold_stiffness, k_lift])
    arm = FusedLoop(rp, rp.scaled(c.nominal_fraction), th, m_d, b_d, k_d, float(home[0]), dt)
    pat = RopePatient(c, e)
    n_rec = (n_steps + rec_every - 1) // rec_every
    rec = {k: np.zeros((e, n_rec)) for k in ("robot_x_m", "robot_y_m", "joint1_rad", "joint2_rad",
                                             "joint1_rad_s", "joint2_rad_s", "rope_force_n",
                                             "hand_force_n", "hip_lift_m")}
    k_hand, b_hand = prof.hand_stiffness_n_per_m, prof.hand_damping_ns_per_m
    demo = mode == "demonstration"
    zeros = np.zeros(e)
    k_pat = c.lift_stiffness_n_per_m
    home_y = float(home[1])
    for k in range(n_steps):
        ex, ey, _, v_lift = arm.ee()
        x_lift = ey - home_y
        if demo:
            hand = (k_hand * (r[:, k] - x_lift) + b_hand * (dr[:, k] - v_lift)
                    + k_pat * r[:, k] + c.damping_d * dr[:, k])
        else:
            hand = zeros
        rope = pat.rope(x_lift, v_lift)
        if k % rec_every == 0:
            i = k // rec_every
            for name, val in (("robot_x_m", ex), ("robot_y_m", ey),
                              ("joint1_rad", arm.t1), ("joint2_rad", arm.t2),
                              ("joint1_rad_s", arm.w1), ("joint2_rad_s", arm.w2),
                              ("rope_force_n", rope), ("hand_force_n", hand),
                              ("hip_lift_m", pat.y)):
                rec[name][:, i] = val
        arm.step(hand - rope, target[:, k], v_target[:, k])
        pat.step(rope, dt)
    y = pat.y
    th = np.stack([arm.t1, arm.t2], axis=1)
    dth = np.stack([arm.w1, arm.w2], axis=1)
    finite = np.ones(e, dtype=bool)
    finite &= np.isfinite(th).all(axis=1) & np.isfinite(dth).all(axis=1) & np.isfinite(y)
    sel = np.arange(0, n_steps, rec_every)
    trace = dict(rec)
    trace["t_s"] = np.broadcast_to(kin["t"][sel], (e, sel.size)).copy()
    trace["toe_affected_x_m"] = kin["toe_a_x"]
    trace["toe_sound_x_m"] = kin["toe_s_x"]
    trace["toe_affected_y_m"] = kin["toe_a_y0"] + kin["swing_a"] * rec["hip_lift_m"]
    trace["toe_sound_y_m"] = kin["toe_s_y0"] + kin["swing_s"] * rec["hip_lift_m"]
    trace["robot_target_m"] = target[:, sel]
    trace["force_sensor_n"] = rec["hand_force_n"] - rec["rope_force_n"]
    trace["phase_affected"] = kin["phase"]
    trace["camera_t_s"] = np.broadcast_to(kin["t"][sel][cam], (e, int(cam.sum()))).copy()
    trace["camera_toe_affected_x_m"] = xa_cam
    trace["camera_toe_sound_x_m"] = xs_cam
    trace["camera_state_dx_m"] = state[:, :, 0]
    trace["camera_state_v_m_s"] = state[:, :, 1]
    return _metrics(b, mode, trace, hs[:, : n_cyc + 1], n_cyc, finite)


def _metrics(
    b: HipLiftBatch, mode: str, trace: dict[str, Array], hs: Array, n_cyc: int,
    finite_all: NDArray[np.bool_],
) -> HipLiftRun:
    """Per-swing clearance and per-cycle peaks from the recorded trace."""
    sub = b.subjects
    t = trace["t_s"][0]
    e = b.n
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
        val = trace[key][:, None, :]  # (E, 1, n)
        tt = t[None, None, :]
        in_mid = (tt >= w_lo[:, :, None]) & (tt < w_hi[:, :, None])
        in_sw = (tt >= lo[:, :, None]) & (tt < hi[:, :, None])
        mins[foot] = np.where(in_mid, val, np.inf).min(axis=2)
        maxs[foot] = np.where(in_sw, val, -np.inf).max(axis=2)
    in_cyc = (t[None, None, :] >= hs[:, :-1, None]) & (t[None, None, :] < hs[:, 1:, None])
    rope = np.where(in_cyc, trace["rope_force_n"][:, None, :], -np.inf).max(axis=2)
    rp = b.config.robot
    th = np.stack([trace["joint1_rad"], trace["joint2_rad"]], axis=2).reshape(-1, 2)
    dth = np.stack([trace["joint1_rad_s"], trace["joint2_rad_s"]], axis=2).reshape(-1, 2)
    j, _ = jacobian(rp, th, dth)
    speed = np.abs(np.einsum("ej,ej->e", j[:, 1, :], dth)).reshape(e, -1)
    spd = np.where(in_cyc, speed[:, None, :], -np.inf).max(axis=2)
    fin_rec = np.all(np.isfinite(np.stack([trace[k] for k in TRACE], axis=0)), axis=0)  # (E, n)
    fin = ~np.any(in_cyc & ~fin_rec[:, None, :], axis=2) & finite_all[:, None]
    for foot in mins:
        fin &= np.isfinite(mins[foot]) & np.isfinite(maxs[foot])
    return HipLiftRun(
        mode=mode, min_clearance_m=mins, max_clearance_m=maxs, peak_rope_force_n=rope,
        peak_robot_speed_m_s=spd, finite=fin, trace=trace, heel_strike_s=hs, toe_off_s=toe_off,
        subjects=sub,
    )


def _bump(s: Array, on: Array, pk: Array, off: Array) -> tuple[Array, Array]:
    """Asymmetric raised cosine (value, d/ds) at phase ``s``; 0 outside [on, off]."""
    up = (s >= on) & (s < pk)
    down = (s >= pk) & (s < off)
    a = np.where(up, (s - on) / np.maximum(pk - on, 1e-9), 0.0)
    b = np.where(down, (s - pk) / np.maximum(off - pk, 1e-9), 0.0)
    val = np.where(up, 0.5 * (1.0 - np.cos(np.pi * a)), 0.0)
    val = np.where(down, 0.5 * (1.0 + np.cos(np.pi * b)), val)
    dval = np.where(up, 0.5 * np.pi * np.sin(np.pi * a) / np.maximum(pk - on, 1e-9), 0.0)
    dval = np.where(down, -0.5 * np.pi * np.sin(np.pi * b) / np.maximum(off - pk, 1e-9), dval)
    return val, dval


def _lift_profile(
    prof: TherapistProfile,
    s: Array,
    period_s: Array,
    stance_fraction: Array,
    amplitude_m: Array,
    shift: Array,
    prev_amplitude_m: Array,
    prev_shift: Array,
) -> tuple[Array, Array]:
    """Target lift r (E,) m and ṙ (E,) m/s at perceived phase ``s`` (E,) of the current cycle.

    The previous cycle's lift is included where its release runs past heel strike (phase
    ``s + 1`` of that cycle). ``shift``: this cycle's timing offset (fraction of the cycle).
    """
    sf = stance_fraction
    on = sf - prof.onset_before_toe_off
    pk = sf + prof.peak_in_swing * (1.0 - sf)
    off = 1.0 + prof.release_after_heel_strike
    v1, d1 = _bump(s, on + shift, pk + shift, off + shift)
    v0, d0 = _bump(s + 1.0, on + prev_shift, pk + prev_shift, off + prev_shift)
    r = amplitude_m * v1 + prev_amplitude_m * v0
    dr = (amplitude_m * d1 + prev_amplitude_m * d0) / period_s
    return r, dr
