"""ProblemSpec: the knee's numbers come from it; validation, overrides and display units."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from gaitdata.errors import ConfigError
from gaitdata.problems import Dim, ProblemSpec, SignalRange
from replay.systems.knee_fsm.problem import (
    ACTION_NAMES,
    KNEE_FSM,
    NOMINAL_IMPEDANCE,
    SAFE_RANGE,
    all_action_bounds,
)

DEG = math.pi / 180


def test_knee_spec_holds_the_papers_numbers() -> None:
    k = KNEE_FSM
    assert k.phases == ("STF", "STE", "SWF", "SWE") and k.action_mode == "increment"
    assert k.state_names[:2] == ["STF.peak_error_rad", "STF.duration_error"]
    assert k.action_names == list(ACTION_NAMES) and k.setting_names == list(ACTION_NAMES)
    np.testing.assert_allclose(np.asarray(k.action_bounds), all_action_bounds())
    np.testing.assert_allclose(np.asarray(k.safe_range), SAFE_RANGE)
    np.testing.assert_allclose(np.asarray(k.nominal), NOMINAL_IMPEDANCE)
    np.testing.assert_allclose(np.asarray(k.tolerance), np.tile([2 * DEG, 0.02], 4))  # ±2°, ±2 %
    assert (k.converge_within, k.hold_updates) == (10, 10)
    rom = k.signal_range("knee_range_of_motion")
    assert rom.low == pytest.approx(-5 * DEG) and rom.high == pytest.approx(80 * DEG)
    # the rate limit defaults to the Table I magnitude for increments
    np.testing.assert_allclose(np.asarray(k.rate_limits()), np.abs(all_action_bounds()).max(axis=1))


def test_display_units() -> None:
    peak, dur = KNEE_FSM.state[0], KNEE_FSM.state[1]
    assert peak.show(2 * DEG) == "2°" and dur.show(0.02) == "2 %"
    k = KNEE_FSM.setting_dims[0]
    assert k.shown_unit == "N·m/°" and k.show(180 / math.pi * 3.5) == "3.5 N·m/°"
    assert k.title == "stiffness K" and Dim("a.stiffness_nm_per_rad").title == "stiffness"


def test_overrides_in_display_units() -> None:
    t = KNEE_FSM.with_tolerance({"peak_error_rad": 3.0, "SWF.duration_error": 5.0})
    tol = np.asarray(t.tolerance)
    assert tol[0] == pytest.approx(3 * DEG) and tol[6] == pytest.approx(3 * DEG)
    assert tol[5] == pytest.approx(0.05) and tol[1] == pytest.approx(0.02)
    with pytest.raises(ConfigError, match="unknown state 'peak'"):
        KNEE_FSM.with_tolerance({"peak": 1.0})
    s = KNEE_FSM.with_signal_limits("knee_range_of_motion", None, 1.5)
    assert s.signal_range("knee_range_of_motion").high == 1.5
    assert KNEE_FSM.with_deadline(4, 0).converge_within == 4


def test_initial_settings_stay_in_the_spread_box() -> None:
    rng = np.random.default_rng(0)
    s = KNEE_FSM.initial_settings(500, rng, 1.0)
    assert np.all(s >= SAFE_RANGE[:, 0]) and np.all(s <= SAFE_RANGE[:, 1])
    half = KNEE_FSM.initial_settings(500, rng, 0.5)
    lo = NOMINAL_IMPEDANCE + 0.5 * (SAFE_RANGE[:, 0] - NOMINAL_IMPEDANCE)
    assert np.all(half >= lo)


def test_bad_specs_report_every_problem() -> None:
    with pytest.raises(ConfigError) as exc:
        ProblemSpec(
            name="bad", description="", state=(Dim("x"),), action=(Dim("u"), Dim("v")),
            action_mode="increment", settings=(Dim("s"),), action_bounds=np.zeros((3, 2)),
            tolerance=np.array([-1.0]), converge_within=0,
        )
    text = str(exc.value)
    for part in ("same size", "action_bounds must be finite with shape (2, 2)", "tolerance must "
                 "be positive", "converge_within"):
        assert part in text
    with pytest.raises(ConfigError, match="low, high or both"):
        SignalRange("g", "thing", "sig")
    with pytest.raises(dataclasses.FrozenInstanceError):
        KNEE_FSM.name = "x"  # type: ignore[misc]
