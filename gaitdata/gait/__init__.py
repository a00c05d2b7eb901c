"""Gait processing: events, gait phase, FSM phases, cycle table, targets and errors.

Pure numpy cores on arrays (times in s from an episode's first frame, angles in rad):

- :mod:`.events` heel strike / toe off from a contact signal (hysteresis, sub-frame timing),
  logged flags or times, a gyroscope or the knee angle; :func:`compare_events`;
- :mod:`.phase` the adaptive-oscillator gait phase of papers/rl-aan-gait-training-adhdp eq. (2)–(3)
  (causal :class:`AdaptiveOscillatorPool` and batch), the linear heel-strike phase;
- :mod:`.fsm` a controller's logged state codes as named phases (any number, any names);
  :mod:`.cycles` the cycle table (a system adds its metrics through a hook); :mod:`.normalize`
  time normalisation; :mod:`.targets` normative curves, the per-cycle state from a reference and
  the stage cost of eq. (5)–(6) of the ADHDP paper.

Sides and gait parameters: :mod:`.sides` the side of an event or a feature (mapping, else its
name) and same-side look-ups; :mod:`.spatiotemporal` stride / step time, cadence, stance / swing,
double support, step / stride length and speed per cycle and side, symmetry indices;
:mod:`.checks` steps taken as strides, standing taken as a cycle; :mod:`.bands` normative bands
(Winter's hip / knee / ankle mean ± SD, CSV / JSON targets) with unit checks and per-cycle errors.

Dataset wrappers (:mod:`.dataset`): :func:`segment` (the cycle table of every episode, with a
problem's hooks when ``problem=`` names one), :func:`episode_events`, :func:`logged_events`,
:func:`cycle_curves`.
"""

from __future__ import annotations

from gaitdata.gait.bands import TargetBand, band_errors, band_for, convert_band, load_bands
from gaitdata.gait.checks import standing_cycles, steps_reason
from gaitdata.gait.cycles import BOUNDARY_FRAMES, CycleMetrics, CycleWindow, cycle_table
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
from gaitdata.gait.fsm import default_codes, fsm_from_codes, phase_order
from gaitdata.gait.normalize import normalize_cycle, normalize_cycles
from gaitdata.gait.phase import (
    AdaptiveOscillatorBank,
    AdaptiveOscillatorPool,
    linear_phase,
    oscillator_phase,
    wrap_to_pi,
)
from gaitdata.gait.sides import SIDES, pick_for_side, side_of, side_of_name
from gaitdata.gait.spatiotemporal import add_spatiotemporal, side_summary, symmetry_index
from gaitdata.gait.targets import (
    NORMATIVE_TOE_OFF_FRAC,
    cycle_state,
    cycle_states,
    load_target_cycle,
    normative_knee_curve,
    stage_cost,
)

__all__ = [
    "BOUNDARY_FRAMES",
    "NORMATIVE_TOE_OFF_FRAC",
    "SIDES",
    "AdaptiveOscillatorBank",
    "AdaptiveOscillatorPool",
    "CycleMetrics",
    "CycleWindow",
    "EventMatch",
    "GaitEvents",
    "TargetBand",
    "add_spatiotemporal",
    "band_errors",
    "band_for",
    "compare_events",
    "contact_sign",
    "convert_band",
    "cycle_curves",
    "cycle_state",
    "cycle_states",
    "cycle_table",
    "default_codes",
    "detect_contact_events",
    "episode_events",
    "events_from_flags",
    "events_from_gyro",
    "events_from_knee",
    "events_from_times",
    "find_dim",
    "fsm_from_codes",
    "linear_phase",
    "load_bands",
    "load_target_cycle",
    "logged_events",
    "normalize_cycle",
    "normalize_cycles",
    "normative_knee_curve",
    "oscillator_phase",
    "phase_order",
    "pick_for_side",
    "segment",
    "side_of",
    "side_of_name",
    "side_summary",
    "stage_cost",
    "standing_cycles",
    "steps_reason",
    "symmetry_index",
    "wrap_to_pi",
]
