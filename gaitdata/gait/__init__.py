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

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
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

_LAZY = {
    "AdaptiveOscillatorBank": "gaitdata.gait.phase",
    "AdaptiveOscillatorPool": "gaitdata.gait.phase",
    "BOUNDARY_FRAMES": "gaitdata.gait.cycles",
    "CycleMetrics": "gaitdata.gait.cycles",
    "CycleWindow": "gaitdata.gait.cycles",
    "EventMatch": "gaitdata.gait.events",
    "GaitEvents": "gaitdata.gait.events",
    "NORMATIVE_TOE_OFF_FRAC": "gaitdata.gait.targets",
    "SIDES": "gaitdata.gait.sides",
    "TargetBand": "gaitdata.gait.bands",
    "add_spatiotemporal": "gaitdata.gait.spatiotemporal",
    "band_errors": "gaitdata.gait.bands",
    "band_for": "gaitdata.gait.bands",
    "compare_events": "gaitdata.gait.events",
    "contact_sign": "gaitdata.gait.events",
    "convert_band": "gaitdata.gait.bands",
    "cycle_curves": "gaitdata.gait.dataset",
    "cycle_state": "gaitdata.gait.targets",
    "cycle_states": "gaitdata.gait.targets",
    "cycle_table": "gaitdata.gait.cycles",
    "default_codes": "gaitdata.gait.fsm",
    "detect_contact_events": "gaitdata.gait.events",
    "episode_events": "gaitdata.gait.dataset",
    "events_from_flags": "gaitdata.gait.events",
    "events_from_gyro": "gaitdata.gait.events",
    "events_from_knee": "gaitdata.gait.events",
    "events_from_times": "gaitdata.gait.events",
    "find_dim": "gaitdata.gait.dataset",
    "fsm_from_codes": "gaitdata.gait.fsm",
    "linear_phase": "gaitdata.gait.phase",
    "load_bands": "gaitdata.gait.bands",
    "load_target_cycle": "gaitdata.gait.targets",
    "logged_events": "gaitdata.gait.dataset",
    "normalize_cycle": "gaitdata.gait.normalize",
    "normalize_cycles": "gaitdata.gait.normalize",
    "normative_knee_curve": "gaitdata.gait.targets",
    "oscillator_phase": "gaitdata.gait.phase",
    "phase_order": "gaitdata.gait.fsm",
    "pick_for_side": "gaitdata.gait.sides",
    "segment": "gaitdata.gait.dataset",
    "side_of": "gaitdata.gait.sides",
    "side_of_name": "gaitdata.gait.sides",
    "side_summary": "gaitdata.gait.spatiotemporal",
    "stage_cost": "gaitdata.gait.targets",
    "standing_cycles": "gaitdata.gait.checks",
    "steps_reason": "gaitdata.gait.checks",
    "symmetry_index": "gaitdata.gait.spatiotemporal",
    "wrap_to_pi": "gaitdata.gait.phase",
}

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


def __getattr__(name: str) -> Any:
    """Each name imported from its module on first access (module ``__getattr__``, PEP 562):
    ``gait info`` needs :mod:`.dataset` and what it imports, not the bands, spatiotemporal
    parameters, oscillators or targets (issue 31)."""
    import importlib

    module = _LAZY.get(name)
    if module is None:
        if f"gaitdata.gait.{name}" not in _LAZY.values():
            raise AttributeError(f"module 'gaitdata.gait' has no attribute {name!r}")
        return importlib.import_module(f"gaitdata.gait.{name}")  # a submodule, as when eager
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
