"""The simulated therapist who demonstrates hip lifts by moving the robot by hand.

The therapist watches the patient's gait and lifts the harness during the affected leg's swing:
a target lift ``r(t)`` (m, on the robot's lift axis) shaped as an asymmetric raised cosine in the
therapist's *perceived* gait phase — rising from ``onset`` to ``peak`` and falling until
``release`` (fractions of the gait cycle from the affected heel strike; release may run into the
next cycle). Perceived phase = time since the last affected heel strike / the previous cycle's
duration (the therapist keeps the rhythm of the last step; cycle-to-cycle variation of cadence
therefore shifts the lift).

Every cycle draws its own amplitude (relative SD ``amplitude_sd``) and timing offset (SD
``timing_sd`` of the cycle), × the simulator's ``noise``.

The hand is an impedance that pulls the robot toward the target, plus the feed-forward force the
therapist has learned to expect (the patient's lift stiffness × r, and the robot's damping × ṙ)::

    f_h = K_h (r − x) + B_h (ṙ − ẋ) + k_ff r + B_d ṙ

Skill levels (the paper's therapist was an inexperienced user whose lifts, and therefore the
robot's imitation, peaked late — ~80 % of swing instead of the sound foot's 50–60 %):

- ``"experienced"``: onset 4 % of the cycle before toe off, peak at 45 % of swing, release 3 %
  after heel strike; amplitude SD 10 %, timing SD 1.5 % of the cycle;
- ``"inexperienced"``: onset 2 % after toe off, peak at 80 % of swing, release 8 % after heel
  strike; amplitude SD 20 %, timing SD 3 % of the cycle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError

__all__ = ["SKILLS", "TherapistProfile", "lift_profile", "profile"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class TherapistProfile:
    """Timing (relative to toe off / swing) and variability of one skill level."""

    onset_before_toe_off: float
    peak_in_swing: float
    release_after_heel_strike: float
    amplitude_sd: float
    timing_sd: float
    hand_stiffness_n_per_m: float = 1500.0
    hand_damping_ns_per_m: float = 40.0


SKILLS: dict[str, TherapistProfile] = {
    "experienced": TherapistProfile(0.04, 0.45, 0.03, 0.10, 0.015),
    "inexperienced": TherapistProfile(-0.02, 0.80, 0.08, 0.20, 0.03),
}


def profile(skill: str) -> TherapistProfile:
    """The profile of ``skill``; :class:`ConfigError` naming the known levels."""
    if skill not in SKILLS:
        raise ConfigError(
            f"hip-lift: therapist_skill {skill!r}: expected one of {', '.join(sorted(SKILLS))}"
        )
    return SKILLS[skill]


def _bump(s: Array, on: Array, pk: Array, off: Array) -> tuple[Array, Array]:
    """Asymmetric raised cosine (value, d/ds) at phase ``s``; 0 outside [on, off].

    The cosines are evaluated only where the bump is non-zero (the rise and the fall are
    disjoint), so the cost follows the lift's share of the cycle.
    """
    s, on, pk, off = np.broadcast_arrays(s, on, pk, off)
    val = np.zeros(s.shape)
    dval = np.zeros(s.shape)
    rise = np.maximum(pk - on, 1e-9)
    fall = np.maximum(off - pk, 1e-9)
    for part, start, width, sign in (((s >= on) & (s < pk), on, rise, -1.0),
                                     ((s >= pk) & (s < off), pk, fall, 1.0)):
        w = width[part]
        x = np.pi * ((s[part] - start[part]) / w)
        val[part] = 0.5 * (1.0 + sign * np.cos(x))
        dval[part] = -sign * 0.5 * np.pi * np.sin(x) / w
    return val, dval


def lift_profile(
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
