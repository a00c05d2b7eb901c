"""Gait processing: events, gait phase, FSM phases, cycle table, targets and errors.

Pure numpy cores on arrays (times in s from an episode's first frame, angles in rad):

- :mod:`.events` heel strike / toe off from a contact signal (hysteresis, sub-frame timing),
  logged flags or times, a gyroscope or the knee angle; :func:`compare_events`;
- :mod:`.phase` the adaptive-oscillator gait phase of papers/rl-aan-gait-training-adhdp eq. (2)–(3)
  (causal :class:`AdaptiveOscillatorPool` and batch), the linear heel-strike phase;
- :mod:`.fsm` STF/STE/SWF/SWE codes; :mod:`.cycles` the cycle table; :mod:`.normalize` time
  normalisation; :mod:`.targets` target points, ΔP/ΔD, eq. (4)–(6) of the ADHDP paper;
- :mod:`.synthetic` a knee-prosthesis session with known control points (tests, demos).

Dataset wrappers (:mod:`.segment`): :func:`segment` (the cycle table of every episode),
:func:`episode_events`, :func:`logged_events`, :func:`cycle_curves`.
"""

from __future__ import annotations

from gaitdata.gait.cycles import BOUNDARY_FRAMES, cycle_table
from gaitdata.gait.dataset import cycle_curves, episode_events, find_dim, logged_events, segment
from gaitdata.gait.events import (
    EventMatch,
    GaitEvents,
    compare_events,
    contact_sign,
    detect_contact_events,
    events_from_flags,
    events_from_gyro,
    events_from_knee,
    events_from_times,
)
from gaitdata.gait.fsm import fsm_from_codes, fsm_phases
from gaitdata.gait.normalize import normalize_cycle, normalize_cycles
from gaitdata.gait.phase import (
    AdaptiveOscillatorBank,
    AdaptiveOscillatorPool,
    linear_phase,
    oscillator_phase,
    wrap_to_pi,
)
from gaitdata.gait.targets import (
    control_point_errors,
    cycle_state,
    cycle_states,
    load_target_cycle,
    orthosis_target,
    stage_cost,
    target_points_from_cycle,
)

__all__ = [
    "BOUNDARY_FRAMES",
    "AdaptiveOscillatorBank",
    "AdaptiveOscillatorPool",
    "EventMatch",
    "GaitEvents",
    "compare_events",
    "contact_sign",
    "control_point_errors",
    "cycle_curves",
    "cycle_state",
    "cycle_states",
    "cycle_table",
    "detect_contact_events",
    "episode_events",
    "events_from_flags",
    "events_from_gyro",
    "events_from_knee",
    "events_from_times",
    "find_dim",
    "fsm_from_codes",
    "fsm_phases",
    "linear_phase",
    "load_target_cycle",
    "logged_events",
    "normalize_cycle",
    "normalize_cycles",
    "orthosis_target",
    "oscillator_phase",
    "segment",
    "stage_cost",
    "target_points_from_cycle",
    "wrap_to_pi",
]
