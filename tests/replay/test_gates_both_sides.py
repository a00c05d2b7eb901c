"""Every gate on both sides, for every system's spec: a crafted run that must pass, and for each
way a gate can fail (above and below, increase and decrease, entering late, never settling,
leaving the band late, NaN) one that must fail with the violation named. The systems' own gates
(knee ``torque_limit``, hip-lift ``no_scuffing``, ankle ``phase_locked``) likewise.

Known answers are by construction: each failing run differs from the passing one in one value,
placed just beyond the limit (1 % or one tolerance past it) or exactly at it (must pass)."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

import replay.simulators as sims
from gaitdata.problems import ProblemSpec
from replay.gates import GateResult, Trajectories, evaluate_gates
from replay.systems.ankle_aan.simulator import PhaseLockedGate
from replay.systems.hip_lift.simulator import NoScuffingGate
from replay.systems.knee_fsm.simulator import TorqueLimitGate

E, U, C = 2, 8, 3
NAMES = sims.names()


def system_spec(name: str) -> ProblemSpec:
    """The system's spec with every generic gate switched on: where the system defines no rate
    limit / tolerance, one is added (1/10 of the safe or action range, 0.1 per state), so the
    gates run on that system's dims and units."""
    spec: ProblemSpec = sims.get(name).factory.spec
    box = spec.safe_range if spec.safe_range is not None else spec.action_bounds
    width = (np.asarray(box)[:, 1] - np.asarray(box)[:, 0]) if box is not None else None
    if spec.rate_limits() is None:
        lim = width / 10 if width is not None else np.full(spec.n_settings, 0.1)
        spec = dataclasses.replace(spec, rate_limit=lim)
    if spec.tolerance is None:
        spec = dataclasses.replace(spec, tolerance=np.full(spec.n_state, 0.1))
    return dataclasses.replace(spec, converge_within=3, hold_updates=U - 3)


def _mid(box: Any, n: int) -> np.ndarray:
    if box is None:
        return np.zeros(n)
    b = np.asarray(box, dtype=np.float64)
    return 0.5 * (b[:, 0] + b[:, 1])


def clean(spec: ProblemSpec) -> Trajectories:
    """Passes every generic gate of ``spec``: zero errors, settings constant at the middle of the
    safe range (else the nominal), actions at the middle of their box, signals mid-range."""
    if spec.safe_range is not None:
        s0 = _mid(spec.safe_range, spec.n_settings)
    elif spec.nominal is not None:
        s0 = np.asarray(spec.nominal, dtype=np.float64)
    else:
        s0 = np.zeros(spec.n_settings)
    signals: dict[str, np.ndarray] = {}
    for r in spec.signal_ranges:
        lo = r.low if r.low is not None else r.high - 1.0  # type: ignore[operator]
        hi = r.high if r.high is not None else r.low + 1.0  # type: ignore[operator]
        for name in r.signals:
            if name is not None:
                signals[name] = np.full((E, U + 1, C), 0.5 * (lo + hi))
    return Trajectories(
        state=np.zeros((E, U + 1, spec.n_state)),
        settings=np.tile(s0, (E, U + 1, 1)),
        actions=np.tile(_mid(spec.action_bounds, spec.n_action), (E, U, 1)),
        signals=signals,
        finite=np.ones((E, U + 1, C), dtype=bool),
    )


def gate(t: Trajectories, spec: ProblemSpec, name: str) -> GateResult:
    res = {g.name: g for g in evaluate_gates(t, spec)}
    return res[name]


def only_failure(t: Trajectories, spec: ProblemSpec) -> dict[str, GateResult]:
    return {g.name: g for g in evaluate_gates(t, spec) if not g.passed}


@pytest.mark.parametrize("name", NAMES)
def test_clean_run_passes_every_generic_gate(name: str) -> None:
    spec = system_spec(name)
    res = evaluate_gates(clean(spec), spec)
    assert [g.name for g in res if not g.passed] == []
    assert {"rate_limit", "finite", "convergence"} <= {g.name for g in res}


@pytest.mark.parametrize("side", ["high", "low"])
@pytest.mark.parametrize("name", NAMES)
def test_action_bounds_both_sides(name: str, side: str) -> None:
    spec = system_spec(name)
    if spec.action_bounds is None:
        assert "action_bounds" not in [g.name for g in evaluate_gates(clean(spec), spec)]
        return
    box = np.asarray(spec.action_bounds)
    j = spec.n_action - 1
    lim = box[j, 1] if side == "high" else box[j, 0]
    t = clean(spec)
    t.actions[1, 4, j] = lim  # exactly at the bound: passes
    assert gate(t, spec, "action_bounds").passed
    beyond = lim + 0.01 * (box[j, 1] - box[j, 0]) * (1 if side == "high" else -1)
    t.actions[1, 4, j] = beyond
    g = gate(t, spec, "action_bounds")
    assert not g.passed
    (v,) = g.violations
    assert (v.episode, v.update, v.what) == (1, 5, spec.action[j].name)
    assert v.value == beyond and v.limit == lim
    assert ("above" if side == "high" else "below") in v.message


@pytest.mark.parametrize("direction", [+1.0, -1.0])
@pytest.mark.parametrize("name", NAMES)
def test_rate_limit_increase_and_decrease(name: str, direction: float) -> None:
    spec = system_spec(name)
    lim = spec.rate_limits()
    assert lim is not None
    j = 0
    t = clean(spec)
    t.settings[0, 3:, j] += direction * lim[j]  # a step of exactly the limit: passes
    assert gate(t, spec, "rate_limit").passed
    t = clean(spec)
    t.settings[0, 3:, j] += direction * 1.01 * lim[j]
    g = gate(t, spec, "rate_limit")
    assert not g.passed, f"a {'rise' if direction > 0 else 'fall'} of 1.01x the limit passed"
    (v,) = g.violations
    assert (v.episode, v.update, v.what) == (0, 3, spec.setting_dims[j].name)
    assert v.value == pytest.approx(1.01 * lim[j]) and v.limit == lim[j]
    assert g.metrics["max_fraction_of_limit"] == pytest.approx(1.01)


@pytest.mark.parametrize("side", ["high", "low"])
@pytest.mark.parametrize("name", NAMES)
def test_safe_range_both_sides(name: str, side: str) -> None:
    spec = system_spec(name)
    if spec.safe_range is None:
        assert "safe_range" not in [g.name for g in evaluate_gates(clean(spec), spec)]
        return
    box = np.asarray(spec.safe_range)
    j = 0
    lim = box[j, 1] if side == "high" else box[j, 0]
    t = clean(spec)
    t.settings[1, 2, j] = lim
    assert gate(t, spec, "safe_range").passed
    beyond = lim + 0.01 * (box[j, 1] - box[j, 0]) * (1 if side == "high" else -1)
    t.settings[1, 2, j] = beyond
    g = gate(t, spec, "safe_range")
    assert not g.passed
    (v,) = g.violations
    assert (v.episode, v.update, v.what, v.value, v.limit) == (
        1, 2, spec.setting_dims[j].name, beyond, lim)
    assert ("above" if side == "high" else "below") in v.message


def _signal_cases() -> list[tuple[str, str, str]]:
    out = []
    for name in NAMES:
        for r in sims.get(name).factory.spec.signal_ranges:
            for side in ("low", "high"):
                if getattr(r, side) is not None:
                    out.append((name, r.gate, side))
    return out


@pytest.mark.parametrize(("name", "gate_name", "side"), _signal_cases())
def test_signal_range_both_sides(name: str, gate_name: str, side: str) -> None:
    spec = system_spec(name)
    r = spec.signal_range(gate_name)
    sig = r.signals[0 if side == "low" else 1]
    assert sig is not None
    lim = float(getattr(r, side))
    t = clean(spec)
    t.signals[sig][0, 6, 2] = lim  # at the limit: passes
    assert gate(t, spec, gate_name).passed
    beyond = lim - 0.01 * max(abs(lim), 1.0) if side == "low" else lim + 0.01 * max(abs(lim), 1.0)
    t.signals[sig][0, 6, 2] = beyond
    failed = only_failure(t, spec)
    assert set(failed) == {gate_name}
    (v,) = failed[gate_name].violations
    assert (v.episode, v.update, v.what, v.value, v.limit) == (0, 6, sig, beyond, lim)


@pytest.mark.parametrize("source", ["action", "setting", "state", "simulation"])
@pytest.mark.parametrize("name", NAMES)
def test_finite_gate_each_source(name: str, source: str) -> None:
    spec = system_spec(name)
    t = clean(spec)
    if source == "action":
        t.actions[1, 0, 0] = np.nan
    elif source == "setting":
        t.settings[1, 1, 0] = np.inf
    elif source == "state":
        t.state[1, 1, 0] = -np.inf
    else:
        assert t.finite is not None
        t.finite[1, 1, 0] = False
    g = gate(t, spec, "finite")
    assert not g.passed
    (v,) = g.violations
    assert (v.episode, v.update) == (1, 1)
    assert g.metrics["non_finite_cycles"] == (1 if source == "simulation" else 0)


def _converging(spec: ProblemSpec, enter: int, sign: float = 1.0) -> Trajectories:
    """Episode 0's state 0 at 3 tolerances until update ``enter``, then at 0.5 (inside)."""
    t = clean(spec)
    tol = np.asarray(spec.tolerance)
    t.state[0, :enter, 0] = sign * 3 * tol[0]
    t.state[0, enter:, 0] = sign * 0.5 * tol[0]
    return t


@pytest.mark.parametrize("sign", [+1.0, -1.0])
@pytest.mark.parametrize("name", NAMES)
def test_convergence_every_way_to_fail(name: str, sign: float) -> None:
    spec = system_spec(name)
    tol = np.asarray(spec.tolerance)
    deadline = spec.converge_within
    # inside from the deadline on, exactly at the band edge at the deadline: passes
    t = _converging(spec, deadline, sign)
    t.state[0, deadline, 0] = sign * tol[0]
    g = gate(t, spec, "convergence")
    assert g.passed and g.metrics["updates_to_converge"] == [deadline, 0]
    # entering the band one update late: fails, the deadline update named
    g = gate(_converging(spec, deadline + 1, sign), spec, "convergence")
    assert not g.passed and g.metrics["updates_to_converge"] == [deadline + 1, 0]
    (v,) = g.violations
    assert (v.episode, v.update, v.value) == (0, deadline, sign * 3 * tol[0])
    assert "entered the band only at update" in v.message
    # never settling (outside at the last update): fails
    t = clean(spec)
    t.state[0, :, 0] = sign * 2 * tol[0] * np.resize([1.0, 0.0], U + 1)[::-1]
    g = gate(t, spec, "convergence")
    assert not g.passed and g.metrics["updates_to_converge"] == [None, 0]
    assert g.metrics["episodes_converged"] == 1
    assert "never settled" in g.violations[0].message
    # settled in time, leaving the band late (at the last update): fails
    t = _converging(spec, 1, sign)
    t.state[0, U, 0] = sign * 1.01 * tol[0]
    g = gate(t, spec, "convergence")
    assert not g.passed
    (v,) = g.violations
    assert (v.episode, v.update) == (0, U)


# ------------------------------------------------------------------ the systems' own gates


def _knee_signals(peak_nm: float, clipped: bool) -> Trajectories:
    t = clean(system_spec("knee-fsm"))
    t.signals["peak_torque_nm"] = np.full((E, U + 1, C), 40.0)
    t.signals["clipped"] = np.zeros((E, U + 1, C), dtype=bool)
    t.signals["peak_torque_nm"][1, 3, 1] = peak_nm
    t.signals["clipped"][0, 2, 0] = clipped
    return t


def test_knee_torque_limit_both_sides() -> None:
    g = TorqueLimitGate(90.0)
    spec = system_spec("knee-fsm")
    assert g(_knee_signals(90.0, False), spec).passed  # at the limit
    res = g(_knee_signals(90.5, False), spec)
    assert not res.passed
    (v,) = res.violations
    assert (v.episode, v.update, v.value, v.limit) == (1, 3, 90.5, 90.0)
    res = g(_knee_signals(40.0, True), spec)  # clipped by the device: a breach at any peak
    assert not res.passed and [(v.episode, v.update) for v in res.violations] == [(0, 2)]
    assert res.metrics["clipped_cycles"] == 1


def _hip(affected: float, sound: float) -> Trajectories:
    t = clean(system_spec("hip-lift"))
    for foot, value in (("affected", affected), ("sound", sound)):
        arr = np.full((E, U + 1, C), 0.02)
        arr[1, 5, 0] = value
        t.signals[f"min_toe_clearance_{foot}_m"] = arr
    return t


@pytest.mark.parametrize("foot", ["affected", "sound"])
def test_hip_lift_no_scuffing_both_sides(foot: str) -> None:
    g = NoScuffingGate()
    spec = system_spec("hip-lift")
    ok = g(_hip(1e-4, 1e-4), spec)
    assert ok.passed and ok.metrics["min_toe_clearance_mm"] == pytest.approx(0.1)
    for value in (0.0, -0.003, np.nan):  # touching, below the floor, unmeasured
        res = g(_hip(value if foot == "affected" else 0.01, value if foot == "sound" else 0.01),
                spec)
        assert not res.passed, f"{foot} clearance {value} passed no_scuffing"
        (v,) = res.violations
        assert (v.episode, v.update, v.what) == (1, 5, f"min_toe_clearance_{foot}_m")
        assert res.metrics["scuffed_swings"] == 1


def _protocol(rms: dict[str, list[float]], n_subjects: int = 2) -> Trajectories:
    t = clean(system_spec("ankle-aan"))
    stats = [SimpleNamespace(name=k, phase_rms=np.asarray(v)) for k, v in rms.items()]
    t.extras["protocol"] = SimpleNamespace(stats=stats, n_subjects=n_subjects)
    return t


def test_ankle_phase_locked_both_sides() -> None:
    g = PhaseLockedGate(0.05)
    spec = system_spec("ankle-aan")
    # the warm-up walk is exempt; every other walk at or below the tolerance passes
    ok = g(_protocol({"ramp-B": [0.4, 0.4], "B": [0.05, 0.01], "T1": [0.02, 0.049]}), spec)
    assert ok.passed and ok.metrics["worst_rms_phase_error_pct"] == pytest.approx(5.0)
    bad = g(_protocol({"ramp-B": [0.0, 0.0], "B": [0.01, 0.01], "T1": [0.02, 0.0501]}), spec)
    assert not bad.passed
    (v,) = bad.violations
    assert (v.episode, v.what, v.value) == (1, "phase_rms", 0.0501)
    nan = g(_protocol({"B": [np.nan, 0.01]}), spec)
    assert not nan.passed and nan.violations[0].episode == 0
