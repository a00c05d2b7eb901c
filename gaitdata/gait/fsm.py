"""FSM phases of a knee-prosthesis gait cycle: STF, STE, SWF, SWE (gaitdata.knee.PHASE_STATE codes).

papers/offline-policy-iteration-knee-prosthesis.txt, Sec. II: the FSM partitions a cycle into
stance flexion, stance extension, swing flexion and swing extension from knee kinematics and the
ground reaction force. Offline we use the extremes rather than the sign of a noisy velocity:

- stance = heel strike → toe off: STF up to the maximum knee flexion in the first half of stance
  (where the knee velocity turns negative), STE after it;
- swing = toe off → next heel strike: SWF up to the maximum knee flexion of the swing, SWE after.

Frames outside complete cycles are -1.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gaitdata.errors import ConfigError
from gaitdata.knee import PHASE_STATE

__all__ = ["DEFAULT_CODES", "UNKNOWN_PHASE", "fsm_from_codes", "fsm_phases"]

UNKNOWN_PHASE = -1
"""Code of a frame outside any complete cycle."""


def fsm_phases(
    knee_rad: ArrayLike,
    fps: float,
    heel_strike_s: ArrayLike,
    toe_off_s: ArrayLike,
) -> NDArray[np.int64]:
    """Per-frame FSM phase codes (n,) from the knee angle (n,) in rad and the event times in s.

    Frame ``k`` at ``k / fps`` belongs to the cycle [hs_j, hs_{j+1}); a cycle without a toe off
    between its heel strikes stays -1.
    """
    q = np.asarray(knee_rad, dtype=np.float64)
    if q.ndim != 1:
        raise ConfigError(f"knee angle: expected shape (n,), got {q.shape}")
    hs = np.sort(np.asarray(heel_strike_s, dtype=np.float64).ravel())
    to = np.sort(np.asarray(toe_off_s, dtype=np.float64).ravel())
    codes = np.full(q.size, UNKNOWN_PHASE, dtype=np.int64)
    frames = np.arange(q.size)
    t = frames / float(fps)
    for a_s, b_s in itertools.pairwise(hs):
        inside = to[(to > a_s) & (to < b_s)]
        if inside.size == 0:
            continue
        to_s = float(inside[0])
        st = np.flatnonzero((t >= a_s) & (t < to_s))
        sw = np.flatnonzero((t >= to_s) & (t < b_s))
        if st.size:
            half = st[: max(1, (st.size + 1) // 2)]
            finite = np.isfinite(q[half])
            pk = int(half[np.argmax(np.where(finite, q[half], -np.inf))])
            codes[st[st <= pk]] = PHASE_STATE["STF"]
            codes[st[st > pk]] = PHASE_STATE["STE"]
        if sw.size:
            finite = np.isfinite(q[sw])
            pk = int(sw[np.argmax(np.where(finite, q[sw], -np.inf))])
            codes[sw[sw <= pk]] = PHASE_STATE["SWF"]
            codes[sw[sw > pk]] = PHASE_STATE["SWE"]
    return codes


DEFAULT_CODES: dict[int, str] = {0: "STF", 1: "STE", 2: "SWF", 3: "SWE", UNKNOWN_PHASE: "none"}
"""The codes assumed without a mapping ``[fsm]`` section: STF=0, STE=1, SWF=2, SWE=3, -1 none."""


def fsm_from_codes(
    codes: ArrayLike,
    what: str = "FSM state feature",
    code_map: Mapping[int, str] | None = None,
) -> NDArray[np.int64]:
    """A logged FSM-state feature (n,) as phase codes (STF=0, STE=1, SWF=2, SWE=3; -1 none).

    ``code_map``: the controller's own codes, ``{logged code: "STF" | "STE" | "SWF" | "SWE" |
    "none"}`` (the mapping's ``[fsm] codes``); default :data:`DEFAULT_CODES`. A logged value that
    is not one of the codes raises :class:`ConfigError` (a controller logging 1–4 read as 0–3
    would shift every phase by one); non-finite values are "none".
    """
    cmap = dict(DEFAULT_CODES if code_map is None else code_map)
    c = np.asarray(codes, dtype=np.float64).ravel()
    out = np.full(c.size, UNKNOWN_PHASE, dtype=np.int64)
    finite = np.isfinite(c)
    seen = np.unique(c[finite])
    bad = [v for v in seen.tolist() if v != round(v) or int(v) not in cmap]
    listed = ", ".join(f"{k}={v}" for k, v in sorted(cmap.items()))
    if bad:
        shown = ", ".join(f"{v:g}" for v in bad[:8]) + (" …" if len(bad) > 8 else "")
        values = ", ".join(f"{v:g}" for v in seen.tolist()[:12])
        raise ConfigError(
            f"{what}: logged value(s) {shown} are not FSM codes ({listed}); the feature holds "
            f"{values}: declare the controller's codes in the mapping, e.g. [fsm] feature = "
            f'"<feature>", codes = {{ 1 = "STF", 2 = "STE", 3 = "SWF", 4 = "SWE" }}, and ingest '
            "again"
        )
    if c.size and not any(cmap.get(int(v)) in PHASE_STATE for v in seen.tolist()):
        raise ConfigError(f"{what}: no logged value is an FSM phase code ({listed})")
    for code, name in cmap.items():
        if name in PHASE_STATE:
            out[finite & (c == code)] = PHASE_STATE[name]
    return out
