"""A synthetic knee-prosthesis session with known events, FSM phases and control points.

Used by the tests (known-answer cycle tables and tuples) and handy for trying the pipeline. Per
cycle ``k`` (heel strike at an integer frame) the design fixes the four control points — STF
maximum, STE minimum, SWF maximum, SWE minimum — near Winter's target points with per-cycle
variability; the knee angle runs through them by half-cosine segments (monotonic between
consecutive extremes), so every control point is *exactly* the extreme of its phase at the chosen
frame. The load is a smooth stance bump (body weight in N), zero in swing; the FSM codes follow
the design; the 12 impedance parameters are held constant over blocks of cycles and change at
heel strikes (optionally once inside a cycle).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from replay.systems.knee_fsm.problem import ACTION_NAMES, PHASE_STATE
from replay.systems.knee_fsm.targets import target_points

__all__ = ["SyntheticKneeSession", "synthetic_knee_session", "write_synthetic_knee_dataset"]


@dataclass
class SyntheticKneeSession:
    """Arrays of one episode plus the design truth.

    ``knee_rad`` (n,), ``load_n`` (n,), ``fsm`` (n,) int codes, ``action`` (n, 12);
    ``hs_frames`` (c+1,) heel-strike frames, ``to_frames`` (c,) toe-off frames, ``points`` (c, 4, 2)
    per cycle and phase (angle rad, frame index) of each control point; ``change_inside`` cycles
    whose action changes inside.
    """

    fps: int
    knee_rad: NDArray[np.float64]
    load_n: NDArray[np.float64]
    fsm: NDArray[np.int64]
    action: NDArray[np.float64]
    hs_frames: NDArray[np.int64]
    to_frames: NDArray[np.int64]
    points: NDArray[np.float64]
    change_inside: list[int] = field(default_factory=list)
    mass_kg: float = 70.0


def _half_cos(y0: float, y1: float, n: int) -> NDArray[np.float64]:
    """n samples from y0 (inclusive) towards y1 (exclusive), cosine-eased."""
    s = np.arange(n) / n
    return np.asarray(y0 + (y1 - y0) * 0.5 * (1.0 - np.cos(np.pi * s)), dtype=np.float64)


def synthetic_knee_session(
    n_cycles: int = 30,
    *,
    fps: int = 100,
    seed: int = 0,
    block: int = 5,
    lead_in: int = 37,
    change_inside: tuple[int, ...] = (),
    mass_kg: float = 70.0,
) -> SyntheticKneeSession:
    """Build one session of ``n_cycles`` complete cycles (plus a partial cycle at each end).

    Durations 0.95–1.2 s at 100 Hz; control-point times within ±3 % and angles within ±4° of
    Winter's target points; toe off at 58–62 % of the cycle.

    The action changes at the heel strike that starts every ``block``-th cycle; for each cycle in
    ``change_inside`` it also changes at the cycle's middle frame. ``lead_in`` frames of swing
    precede the first heel strike.
    """
    rng = np.random.default_rng(seed)
    tgt = target_points()
    durations = rng.integers(int(0.95 * fps), int(1.2 * fps), size=n_cycles)
    hs = np.concatenate(([lead_in], lead_in + np.cumsum(durations))).astype(np.int64)
    n = int(hs[-1] + 23)
    knee = np.zeros(n)
    load = np.zeros(n)
    fsm = np.full(n, -1, dtype=np.int64)
    points = np.zeros((n_cycles, 4, 2))
    to_frames = np.zeros(n_cycles, dtype=np.int64)
    h0 = np.deg2rad(3.0)
    for k in range(n_cycles):
        a, d = int(hs[k]), int(durations[k])
        fr = np.array([0.14, 0.40, 0.72, 0.95]) + rng.uniform(-0.03, 0.03, 4)
        f_pts = a + np.round(fr * d).astype(np.int64)
        to = a + round((0.60 + rng.uniform(-0.02, 0.02)) * d)
        ang = tgt[:, 0] + np.deg2rad(rng.uniform(-4.0, 4.0, 4))
        ang[3] = min(ang[3], h0 - np.deg2rad(1.0))
        ang[1] = max(ang[1], h0 + np.deg2rad(1.0))
        points[k, :, 0] = ang
        points[k, :, 1] = f_pts
        to_frames[k] = to
        knots = [(a, h0), *zip(f_pts.tolist(), ang.tolist(), strict=True), (a + d, h0)]
        for (x0, y0), (x1, y1) in itertools.pairwise(knots):
            if x1 > x0 and x0 < n:
                seg = _half_cos(y0, y1, x1 - x0)
                knee[x0 : min(x1, n)] = seg[: min(x1, n) - x0]
        st = np.arange(a, to)
        load[a:to] = mass_kg * 9.81 * np.sin(np.pi * (st - a + 0.5) / (to - a)) ** 0.5
        fsm[a : f_pts[0] + 1] = PHASE_STATE["STF"]
        fsm[f_pts[0] + 1 : to] = PHASE_STATE["STE"]
        fsm[to : f_pts[2] + 1] = PHASE_STATE["SWF"]
        fsm[f_pts[2] + 1 : a + d] = PHASE_STATE["SWE"]
    # lead-in: swing extension into the first heel strike; tail: early stance
    knee[:lead_in] = _half_cos(np.deg2rad(20.0), h0, lead_in)
    tail = n - int(hs[-1])
    knee[hs[-1] :] = _half_cos(h0, float(tgt[0, 0]), tail)
    load[hs[-1] :] = mass_kg * 9.81 * np.sin(np.pi * (np.arange(tail) + 0.5) / (2.5 * tail)) ** 0.5
    fsm[hs[-1] :] = PHASE_STATE["STF"]
    base = np.array([2.5, 0.05, 0.1, 2.5, 0.05, 0.0, 0.3, 0.01, 1.0, 0.3, 0.01, 0.0])
    action = np.tile(base, (n, 1))
    level = base.copy()
    for k in range(n_cycles):
        if k % block == 0 and k > 0:
            level = level + rng.normal(0.0, 0.05, 12) * np.maximum(np.abs(base), 0.01)
            action[hs[k] :] = level
        if k in change_inside:
            mid = int((hs[k] + hs[k + 1]) // 2)
            level = level * 1.01 + 0.001
            action[mid:] = level
    return SyntheticKneeSession(
        fps=fps,
        knee_rad=knee,
        load_n=load,
        fsm=fsm,
        action=action,
        hs_frames=hs,
        to_frames=to_frames,
        points=points,
        change_inside=list(change_inside),
        mass_kg=mass_kg,
    )


def write_synthetic_knee_dataset(
    root: str | Path, sessions: list[SyntheticKneeSession], *, event_times: bool = True
) -> Path:
    """Write sessions as a LeRobot v3.0 dataset (one episode each) and return ``root``.

    Features: ``observation.state`` (float64, [knee_angle, load_z]: rad, N),
    ``observation.fsm_phase`` (int64), ``action`` (float64, the 12 ACTION_NAMES),
    ``events.heel_strike`` / ``events.toe_off`` (bool); episode metadata ``mass_kg`` and exact
    ``events`` times in s (omitted with ``event_times=False``: then only the flags carry them).
    """
    from gaitdata.lerobot import DatasetWriter, Feature

    fps = sessions[0].fps
    features = {
        "observation.state": Feature(
            dtype="float64",
            shape=(2,),
            names=["knee_angle", "load_z"],
            extra={"unit": ["rad", "N"]},
        ),
        "observation.fsm_phase": Feature(dtype="int64", shape=(1,), names=None),
        "action": Feature(dtype="float64", shape=(12,), names=list(ACTION_NAMES)),
        "events.heel_strike": Feature(dtype="bool", shape=(1,), names=None),
        "events.toe_off": Feature(dtype="bool", shape=(1,), names=None),
    }
    with DatasetWriter(root, fps=fps, features=features, robot_type="knee_prosthesis") as w:
        for s in sessions:
            n = s.knee_rad.size
            hs_flag = np.zeros(n, dtype=bool)
            hs_flag[s.hs_frames[s.hs_frames < n]] = True
            to_flag = np.zeros(n, dtype=bool)
            to_flag[s.to_frames[s.to_frames < n]] = True
            meta: dict[str, Any] = {"mass_kg": s.mass_kg}
            if event_times:
                meta["events"] = {
                    "heel_strike": (s.hs_frames / fps).tolist(),
                    "toe_off": (s.to_frames / fps).tolist(),
                }
            w.add_episode(
                {
                    "observation.state": np.column_stack((s.knee_rad, s.load_n)),
                    "observation.fsm_phase": s.fsm.reshape(-1, 1),
                    "action": s.action,
                    "events.heel_strike": hs_flag.reshape(-1, 1),
                    "events.toe_off": to_flag.reshape(-1, 1),
                },
                task="walking",
                metadata=meta,
            )
    return Path(root)
