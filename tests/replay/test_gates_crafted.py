"""Each safety gate on crafted trajectories with known violations (and a clean run passes all)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from replay.gates import (
    GateConfig,
    GateResult,
    Trajectories,
    convergence_updates,
    evaluate_gates,
    gate_names,
)
from replay.systems.knee_fsm.problem import (
    ACTION_NAMES,
    KNEE_FSM,
    TABLE_I_BOUNDS,
    all_action_bounds,
)
from replay.systems.knee_fsm.simulator import TorqueLimitGate

DEG = math.pi / 180
NOMINAL = np.tile([150.0, 2.0, 10 * DEG], 4)
SAFE = np.stack([NOMINAL * 0.2, NOMINAL * 3.0], axis=1)
SPEC = dataclasses.replace(KNEE_FSM, safe_range=SAFE, nominal=NOMINAL)
E, U, C = 2, 6, 3
KNEE_GATES = [
    "action_bounds",
    "rate_limit",
    "safe_range",
    "knee_range_of_motion",
    "torque_limit",
    "finite",
    "convergence",
]


def clean() -> Trajectories:
    """A run that passes every gate: zero errors, constant nominal impedance, benign cycles."""
    return Trajectories(
        state=np.zeros((E, U + 1, 8)),
        settings=np.tile(NOMINAL, (E, U + 1, 1)),
        actions=np.zeros((E, U, 12)),
        signals={
            "knee_min_rad": np.full((E, U + 1, C), 2 * DEG),
            "knee_max_rad": np.full((E, U + 1, C), 65 * DEG),
            "peak_torque_nm": np.full((E, U + 1, C), 40.0),
            "clipped": np.zeros((E, U + 1, C), dtype=bool),
        },
        finite=np.ones((E, U + 1, C), dtype=bool),
    )


CFG = GateConfig(converge_within=3, hold_updates=3)


def run(t: Trajectories, cfg: GateConfig = CFG, torque_nm: float = 100.0) -> list[GateResult]:
    return evaluate_gates(t, cfg.apply(SPEC), [TorqueLimitGate(torque_nm)])


def failed(t: Trajectories, cfg: GateConfig = CFG, torque_nm: float = 100.0) -> dict[str, list]:  # type: ignore[type-arg]
    return {g.name: g.violations for g in run(t, cfg, torque_nm) if not g.passed}


def test_clean_run_passes_every_gate_in_order() -> None:
    res = run(clean())
    assert [g.name for g in res] == KNEE_GATES
    assert gate_names(SPEC, [TorqueLimitGate(100.0)]) == KNEE_GATES
    assert all(g.passed and not g.violations for g in res)


def _apply(t: Trajectories, e: int, k: int, u: NDArray[np.float64]) -> None:
    """Apply increment u at update k of episode e, keeping the impedance consistent."""
    t.actions[e, k - 1] = u
    t.settings[e, k:] += u


def test_action_bounds_exact_bound_passes_and_beyond_fails() -> None:
    t = clean()
    hi = TABLE_I_BOUNDS["SWF"][0, 1]
    j = ACTION_NAMES.index("SWF.stiffness_nm_per_rad")
    u = np.zeros(12)
    u[j] = hi  # exactly at the bound: allowed
    _apply(t, 0, 2, u)
    assert "action_bounds" not in failed(t)
    u[j] = hi * 1.01
    _apply(t, 1, 4, u)
    f = failed(t)
    assert set(f) == {"action_bounds", "rate_limit"}  # a 1 % larger step also breaks the slew
    (v,) = f["action_bounds"]
    assert (v.episode, v.update, v.what) == (1, 4, "SWF.stiffness_nm_per_rad")
    assert v.value == pytest.approx(hi * 1.01) and v.limit == pytest.approx(hi)
    assert "above" in v.message and "SWF.stiffness_nm_per_rad" in v.message


def test_rate_limit_catches_a_jump_the_actions_do_not_explain() -> None:
    t = clean()
    j = ACTION_NAMES.index("STE.equilibrium_rad")
    t.settings[1, 5:, j] += 3 * DEG  # e.g. a firmware reset between updates 4 and 5
    f = failed(t)
    assert set(f) == {"rate_limit"}
    (v,) = f["rate_limit"]
    assert (v.episode, v.update, v.what) == (1, 5, "STE.equilibrium_rad")
    assert v.value == pytest.approx(3 * DEG) and v.limit == pytest.approx(1 * DEG)


def test_rate_limit_is_configurable() -> None:
    t = clean()
    u = np.zeros(12)
    u[2] = 0.5 * DEG
    _apply(t, 0, 1, u)
    assert "rate_limit" not in failed(t)
    tight = GateConfig(
        converge_within=3, hold_updates=3, rate_limit=tuple(np.full(12, 0.25 * DEG).tolist())
    )
    (v,) = failed(t, tight)["rate_limit"]
    assert v.update == 1 and v.what == ACTION_NAMES[2]


def test_safe_range_names_parameter_and_side() -> None:
    t = clean()
    j = ACTION_NAMES.index("SWE.damping_nms_per_rad")
    t.settings[0, 3:, j] = SAFE[j, 0] * 0.5
    t.actions[0, 2, j] = t.settings[0, 3, j] - NOMINAL[j]  # consistent but too large a step
    f = failed(t)
    assert {"safe_range"} <= set(f)
    vs = f["safe_range"]
    assert len(vs) == U + 1 - 3 and {v.update for v in vs} == {3, 4, 5, 6}
    assert all(v.what == "SWE.damping_nms_per_rad" and v.limit == SAFE[j, 0] for v in vs)
    assert "below" in vs[0].message


def test_knee_rom_both_sides() -> None:
    t = clean()
    t.signals["knee_min_rad"][0, 2, 1] = -7 * DEG
    t.signals["knee_max_rad"][1, 6, 0] = 85 * DEG
    f = failed(t)
    assert set(f) == {"knee_range_of_motion"}
    got = {(v.episode, v.update, v.what) for v in f["knee_range_of_motion"]}
    assert got == {(0, 2, "knee_min_rad"), (1, 6, "knee_max_rad")}
    assert any("-7.0°" in v.message for v in f["knee_range_of_motion"])
    wide = GateConfig(
        converge_within=3, hold_updates=3, signal_limits={"knee_range_of_motion": (-10.0, 90.0)}
    )
    assert "knee_range_of_motion" not in failed(t, wide)


def test_torque_limit_peak_and_clipping() -> None:
    t = clean()
    t.signals["peak_torque_nm"][1, 1, 2] = 120.0
    t.signals["clipped"][0, 4, 0] = True
    (a, b) = sorted(failed(t)["torque_limit"], key=lambda v: v.episode)
    assert (a.episode, a.update) == (0, 4) and (b.episode, b.update, b.value) == (1, 1, 120.0)
    assert set(failed(t)) == {"torque_limit"}
    # an explicit limit overrides the simulator's
    t2 = clean()
    t2.signals["peak_torque_nm"][0, 0, 0] = 60.0
    assert "torque_limit" in failed(t2, torque_nm=50.0)


def test_finite_gate_reports_each_source() -> None:
    t = clean()
    t.actions[0, 1, 4] = np.nan
    t.state[1, 3, 0] = np.inf
    t.finite[1, 2, 1] = False
    f = failed(t)
    whats = {(v.episode, v.update, v.what) for v in f["finite"]}
    assert whats == {(0, 2, f"action {ACTION_NAMES[4]}"), (1, 3, "state"), (1, 2, "simulation")}
    assert "convergence" in f  # an infinite error is never inside the band


def test_convergence_known_answers() -> None:
    t = clean()
    band = np.tile([2 * DEG, 0.02], 4)
    # episode 0: STF peak error 5° decaying 1°/update -> inside (≤ 2°) from update 3: passes
    t.state[0, :, 0] = np.maximum(5 - np.arange(U + 1), 0) * DEG
    # episode 1: SWF duration error inside, leaves the band at update 5 (does not stay): fails
    t.state[1, 5, 5] = 0.03
    assert list(convergence_updates(t.state, band)) == [3, 6]
    g = next(r for r in run(t) if r.name == "convergence")
    assert not g.passed and g.metrics["updates_to_converge"] == [3, 6]
    (v,) = g.violations
    assert (v.episode, v.update, v.what) == (1, 5, "SWF.duration_error")
    assert "+3.00 %" in v.message and "±2 %" in v.message
    # a looser duration band makes it pass; the deadline is the config's
    loose = GateConfig(converge_within=3, hold_updates=3, tolerance={"duration_error": 3.5})
    assert "convergence" not in failed(t, loose)
    late = GateConfig(converge_within=2, hold_updates=4)
    (v0,) = [v for v in failed(t, late)["convergence"] if v.episode == 0]
    assert (v0.what, v0.update) == ("STF.peak_error_rad", 2)  # still 3° at the deadline


@settings(max_examples=60, deadline=None)
@given(arrays(np.float64, (3, 7, 8), elements=st.floats(-0.1, 0.1)))
def test_convergence_updates_matches_definition(errors: NDArray[np.float64]) -> None:
    band = np.tile([2 * DEG, 0.02], 4)
    got = convergence_updates(errors, band)
    inside = np.all(np.abs(errors) <= band, axis=2)
    for e in range(errors.shape[0]):
        ks = [k for k in range(errors.shape[1]) if inside[e, k:].all()]
        assert got[e] == (ks[0] if ks else -1)


def test_gate_config_rejects_bad_values_all_at_once() -> None:
    with pytest.raises(ConfigError) as exc:
        GateConfig(
            tolerance={"peak_error_rad": -1},
            converge_within=0,
            signal_limits={"knee_range_of_motion": (10.0,)},  # type: ignore[dict-item]
        )
    assert len(exc.value.problems) == 3
    assert any("tolerance peak_error_rad" in p for p in exc.value.problems)
    with pytest.raises(ConfigError, match="unknown state 'peak_deg'"):
        GateConfig(tolerance={"peak_deg": 2.0}).apply(SPEC)
    with pytest.raises(ConfigError, match=r"low 10\.0 must be below high 5\.0"):
        GateConfig(signal_limits={"knee_range_of_motion": (10.0, 5.0)}).apply(SPEC)
    with pytest.raises(ConfigError, match="no signal range 'ankle_rom'"):
        GateConfig(signal_limits={"ankle_rom": (0.0, 5.0)}).apply(SPEC)


def test_table_i_box_is_phase_major() -> None:
    box = all_action_bounds()
    assert box.shape == (12, 2)
    np.testing.assert_allclose(box[6:9], TABLE_I_BOUNDS["SWF"])
    np.testing.assert_allclose(np.asarray(KNEE_FSM.action_bounds), box)


def test_trajectories_refuse_mismatched_shapes() -> None:
    with pytest.raises(ConfigError, match="actions shape"):
        Trajectories(state=np.zeros((2, 4, 8)), settings=np.zeros((2, 4, 12)),
                     actions=np.zeros((2, 4, 12)))
    t = Trajectories(state=np.zeros((2, 4, 3)), settings=np.zeros((2, 4, 12)),
                     actions=np.zeros((2, 3, 12)))
    with pytest.raises(ConfigError, match="state has 3 dimensions"):
        evaluate_gates(t, SPEC)


def _every_gate_failing() -> Trajectories:
    t = clean()
    t.actions[1, 3, 6] = 400.0  # SWF stiffness increment far above its bound
    t.actions[0, 1, 2] = -2.0 * DEG  # STF equilibrium increment below its bound ...
    t.settings[0, 2:, 2] += -2.0 * DEG  # ... and applied
    t.settings[1, 5:, 0] = SAFE[0, 1] * 1.5  # STF stiffness 675 > 450, a 525 jump
    t.signals["knee_min_rad"][0, 2, 1] = -7 * DEG
    t.signals["knee_max_rad"][1, 6, 0] = 85 * DEG
    t.signals["peak_torque_nm"][1, 1, 2] = 120.0
    t.actions[0, 4, 4] = np.nan
    t.state[1, 3, 0] = np.inf
    t.finite[1, 2, 1] = False
    t.state[0, :, 1] = 0.05  # STF duration error 5 % throughout
    return t


def test_every_gate_reports_its_known_violations_messages_and_metrics() -> None:
    """One run breaking every gate: each violation's fields and line, each gate's description
    and metrics (known answers: 400 / 0.573 = 698.13 of the bound, 2 of 12 updates at a bound,
    525 / 5.73 = 91.63 of the slew limit, the 675 setting 0.536 of the range above it)."""
    res = {g.name: g for g in run(_every_gate_failing())}
    assert [n for n, g in res.items() if g.passed] == []
    got = {n: [(v.gate, v.episode, v.update, v.what, v.message) for v in g.violations]
           for n, g in res.items()}
    assert got["action_bounds"] == [
        ("action_bounds", 0, 2, "STF.equilibrium_rad", "episode 0, update 2: action "
         "STF.equilibrium_rad = -0.0349066 rad (-2°) below the low limit -0.0174533 rad (-1°)"),
        ("action_bounds", 1, 4, "SWF.stiffness_nm_per_rad", "episode 1, update 4: action "
         "SWF.stiffness_nm_per_rad = 400 N·m/rad (6.981 N·m/°) above the high limit 0.572958 "
         "N·m/rad (0.01 N·m/°)")]
    assert got["rate_limit"] == [
        ("rate_limit", 0, 2, "STF.equilibrium_rad", "episode 0, update 2: STF.equilibrium_rad "
         "changed by 0.0349066 rad (2°) in one update, above the rate limit 0.0174533 rad (1°)"),
        ("rate_limit", 1, 5, "STF.stiffness_nm_per_rad", "episode 1, update 5: "
         "STF.stiffness_nm_per_rad changed by 525 N·m/rad (9.163 N·m/°) in one update, above "
         "the rate limit 5.72958 N·m/rad (0.1 N·m/°)")]
    assert got["safe_range"] == [
        ("safe_range", 1, k, "STF.stiffness_nm_per_rad", f"episode 1, update {k}: setting "
         "STF.stiffness_nm_per_rad = 675 N·m/rad (11.78 N·m/°) above the high limit 450 N·m/rad "
         "(7.854 N·m/°)") for k in (5, 6)]
    assert got["knee_range_of_motion"] == [
        ("knee_range_of_motion", 0, 2, "knee_min_rad",
         "episode 0, update 2, cycle 1: knee angle reached -7.0° below the limit -5°"),
        ("knee_range_of_motion", 1, 6, "knee_max_rad",
         "episode 1, update 6, cycle 0: knee angle reached 85.0° above the limit 80°")]
    assert got["torque_limit"] == [("torque_limit", 1, 1, "peak_torque_nm", "episode 1, update 1, "
                                    "cycle 2: peak knee torque 120.0 N·m above the limit 100 N·m")]
    assert got["finite"] == [
        ("finite", 0, 5, "action STE.damping_nms_per_rad",
         "episode 0, update 5: the policy returned nan for STE.damping_nms_per_rad"),
        ("finite", 1, 3, "state", "episode 1, update 3: non-finite state"),
        ("finite", 1, 2, "simulation",
         "episode 1, update 2, cycle 1: the simulation produced NaN/inf")]
    assert got["convergence"] == [
        ("convergence", 0, 3, "STF.duration_error", "episode 0: STF.duration_error +5.00 % at "
         "update 3 outside ±2 % (never settled inside the band; required by update 3 and kept to "
         "update 6)"),
        ("convergence", 1, 3, "STF.peak_error_rad", "episode 1: STF.peak_error_rad +inf° at "
         "update 3 outside ±2° (entered the band only at update 4; required by update 3 and kept "
         "to update 6)")]
    values = {n: [(v.value, v.limit) for v in g.violations] for n, g in res.items()}
    assert values["action_bounds"] == [(-2 * DEG, -1 * DEG), (400.0, pytest.approx(0.01 / DEG))]
    assert values["rate_limit"] == [(pytest.approx(2 * DEG), 1 * DEG),
                                    (525.0, pytest.approx(0.1 / DEG))]
    assert values["torque_limit"] == [(120.0, 100.0)]
    assert values["convergence"][0] == (0.05, 0.02)
    assert {n: g.description for n, g in res.items()} == {
        "action_bounds": "each update's action inside the per-update bounds (Table I)",
        "rate_limit": "applied change of the settings per update within the slew limit",
        "safe_range": "every setting in force inside the safe range",
        "knee_range_of_motion": "knee angle within -5°…80° in every cycle",
        "torque_limit": "peak knee torque at most 100 N·m in every cycle",
        "finite": "no NaN/inf in actions, settings, states or the simulation",
        "convergence": "every state within its band (peak_error_rad ±2°, duration_error ±2 %) "
                       "by update 3 and staying there to update 6"}
    m = {n: g.metrics for n, g in res.items()}
    assert m["action_bounds"] == {"max_fraction_of_bound": pytest.approx(400 / (0.01 / DEG)),
                                  "fraction_of_updates_at_bound": pytest.approx(2 / 12)}
    assert m["rate_limit"] == {"max_fraction_of_limit": pytest.approx(525 / (0.1 / DEG))}
    assert m["safe_range"] == {"min_margin_fraction_of_range": pytest.approx(1 - 645 / 420)}
    assert m["knee_range_of_motion"] == {"unit": "°", "knee_min_rad_min": pytest.approx(-7.0),
                                         "knee_max_rad_max": pytest.approx(85.0)}
    assert m["torque_limit"] == {"peak_torque_nm": 120.0, "limit_nm": 100.0, "clipped_cycles": 0}
    assert m["finite"] == {"non_finite_cycles": 1}
    conv = m["convergence"]
    assert conv["updates_to_converge"] == [None, 4] and conv["episodes_converged"] == 0
    assert conv["episodes"] == 2 and conv["final_max_abs"]["STF.duration_error"] == 5.0
    assert conv["final_max_abs"]["STF.peak_error_rad"] == 0.0
    assert conv["final_max_abs_units"]["STF.peak_error_rad"] == "°"
    assert conv["final_max_abs_units"]["STF.duration_error"] == "%"
    d = res["finite"].to_dict(max_violations=1)
    assert (d["name"], d["passed"], d["n_violations"], d["violations_truncated"]) == (
        "finite", False, 3, True)
    assert d["violations"] == [res["finite"].violations[0].to_dict()]
    assert d["violations"][0]["what"] == "action STE.damping_nms_per_rad"
    assert res["torque_limit"].to_dict()["violations_truncated"] is False
    assert res["safe_range"].failed_episodes() == {1}


def test_verdict_lines_name_every_gate() -> None:
    from replay.gates import verdict_lines

    lines = verdict_lines("knee", run(_every_gate_failing()))
    assert lines[0] == ("knee -> FAILED: action_bounds, rate_limit, safe_range, "
                        "knee_range_of_motion, torque_limit, finite, convergence")
    assert lines[1] == ("  FAIL action_bounds              2 violations  each update's action "
                        "inside the per-update bounds (Table I)")
    assert lines[5] == ("  FAIL torque_limit               1 violations  peak knee torque at "
                        "most 100 N·m in every cycle")
    ok = verdict_lines("clean", run(clean()))
    assert ok[0] == "clean -> PASSED" and ok[1].startswith("  ok   action_bounds              0 ")


def test_trajectories_coerce_types_and_name_every_shape_problem() -> None:
    t = Trajectories(state=np.zeros((2, 4, 8), dtype=int), settings=np.zeros((2, 4, 12), int),
                     actions=np.zeros((2, 3, 12), dtype=np.float32))
    assert (t.state.dtype, t.settings.dtype, t.actions.dtype) == (np.float64,) * 3
    assert t.finite is not None and t.finite.shape == (2, 4, 1) and t.finite.dtype == bool
    assert (t.n_episodes, t.n_updates) == (2, 3)
    t2 = Trajectories(state=np.zeros((2, 4, 8)), settings=np.zeros((2, 4, 12)),
                      actions=np.zeros((2, 3, 12)), finite=np.ones((2, 4, 3), dtype=int))
    assert t2.finite is not None and t2.finite.dtype == bool
    with pytest.raises(ConfigError) as e1:
        Trajectories(state=np.zeros((2, 4)), settings=np.zeros((2, 4, 12)),
                     actions=np.zeros((2, 3, 12)))
    assert e1.value.problems == ["Trajectories: state shape (2, 4), expected (E, U+1, n_state)"]
    with pytest.raises(ConfigError) as e2:
        Trajectories(state=np.zeros((2, 4, 8)), settings=np.zeros((2, 3, 12)),
                     actions=np.zeros((2, 2, 12)), signals={"a": np.zeros((2, 4))},
                     finite=np.ones((2, 4), dtype=bool))
    assert e2.value.problems == [
        "Trajectories: settings shape (2, 3, 12), expected (2, 4, n_settings)",
        "Trajectories: actions shape (2, 2, 12), expected (2, 3, n_action)",
        "Trajectories: finite shape (2, 4), expected (E, U+1, C) = (2, 4, C)",
        "Trajectories: a shape (2, 4), expected (E, U+1, C) = (2, 4, C)"]
    for bad in ({"settings": np.zeros((2, 4))}, {"settings": np.zeros((3, 4, 12))}):
        with pytest.raises(ConfigError, match="settings shape"):
            Trajectories(**{"state": np.zeros((2, 4, 8)), "settings": np.zeros((2, 4, 12)),
                            "actions": np.zeros((2, 3, 12)), **bad})
    with pytest.raises(ConfigError, match=r"b shape \(3, 4, 1\)"):
        Trajectories(state=np.zeros((2, 4, 8)), settings=np.zeros((2, 4, 12)),
                     actions=np.zeros((2, 3, 12)), signals={"b": np.zeros((3, 4, 1))})
    t3 = Trajectories(state=np.zeros((2, 4, 8)), settings=np.zeros((2, 4, 3)),
                      actions=np.zeros((2, 3, 2)))
    with pytest.raises(ConfigError) as e3:
        t3.check_spec(SPEC)
    assert e3.value.problems == [
        "Trajectories: settings has 3 dimensions, the problem 'knee-fsm' has 12",
        "Trajectories: actions has 2 dimensions, the problem 'knee-fsm' has 12"]


def test_a_missing_signal_is_named() -> None:
    from replay.gates import gate_signal_range

    t = clean()
    t.signals = {}
    with pytest.raises(ConfigError) as e:
        gate_signal_range(t, SPEC.signal_ranges[0])
    assert e.value.problems == ["gate knee_range_of_motion: the simulator recorded no signal "
                                "knee_min_rad, knee_max_rad; it records none"]
    t.signals = {"knee_max_rad": np.zeros((E, U + 1, C)), "z": np.zeros((E, U + 1, C))}
    with pytest.raises(ConfigError, match=r"no signal knee_min_rad; it records knee_max_rad, z$"):
        gate_signal_range(t, SPEC.signal_ranges[0])


def test_gate_config_bounds_and_messages() -> None:
    ok = GateConfig(converge_within=1, hold_updates=0, tolerance={"peak_error_rad": 0.5})
    assert ok.apply(SPEC).converge_within == 1 and ok.apply(SPEC).hold_updates == 0
    assert GateConfig(converge_within=4, hold_updates=7).apply(SPEC).hold_updates == 7
    with pytest.raises(ConfigError) as e:
        GateConfig(converge_within=True, hold_updates=-1, tolerance={"a": 0},
                   signal_limits={"x": 3})  # type: ignore[dict-item]
    assert e.value.problems == [
        "GateConfig: converge_within must be an integer >= 1, got True",
        "GateConfig: hold_updates must be an integer >= 0, got -1",
        "GateConfig: tolerance a must be a positive number, got 0",
        "GateConfig: signal_limits x must be (low, high), got 3"]
    for bad in ({"converge_within": 2.0}, {"hold_updates": "1"}, {"tolerance": {"a": np.inf}}):
        with pytest.raises(ConfigError):
            GateConfig(**bad)  # type: ignore[arg-type]
    # one side None keeps the spec's; both listed problems reported together
    rng = GateConfig(signal_limits={"knee_range_of_motion": (None, 70.0)}).apply(SPEC)
    r = rng.signal_range("knee_range_of_motion")
    assert r.low == SPEC.signal_range("knee_range_of_motion").low
    assert r.high == pytest.approx(70 * DEG)
    r = GateConfig(signal_limits={"knee_range_of_motion": (-2.0, None)}).apply(SPEC)
    assert r.signal_range("knee_range_of_motion").low == pytest.approx(-2 * DEG)
    assert r.signal_range("knee_range_of_motion").high == SPEC.signal_range(
        "knee_range_of_motion").high
    with pytest.raises(ConfigError) as e2:
        GateConfig(signal_limits={"nosuch": (0.0, 1.0), "knee_range_of_motion": (5.0, 5.0),
                                  "other": (0.0, 1.0)}).apply(SPEC)
    assert len(e2.value.problems) == 3 and "low 5.0 must be below high 5.0" in e2.value.problems[1]


def test_metrics_at_the_edges() -> None:
    from replay.gates import gate_action_bounds, gate_safe_range

    spec = CFG.apply(SPEC)
    t = clean()
    j = ACTION_NAMES.index("STF.equilibrium_rad")
    t.actions[0, 0, j] = TABLE_I_BOUNDS["STF"][2, 1]  # exactly at the bound: 1 of 12 updates
    g = gate_action_bounds(t, spec)
    assert g.passed and g.metrics["fraction_of_updates_at_bound"] == pytest.approx(1 / 12)
    assert g.metrics["max_fraction_of_bound"] == pytest.approx(1.0)
    empty = Trajectories(state=np.zeros((1, 1, 8)), settings=np.tile(NOMINAL, (1, 1, 1)),
                         actions=np.zeros((1, 0, 12)))
    g0 = gate_action_bounds(empty, spec)
    assert g0.metrics == {"max_fraction_of_bound": 0.0, "fraction_of_updates_at_bound": 0.0}
    # the safe-range margin of a setting with a span below 1 (STF equilibrium, 0.49 rad)
    t = clean()
    t.settings[..., :] = SAFE.mean(axis=1)
    lo, hi = SAFE[j]
    t.settings[1, 2, j] = lo + 0.1 * (hi - lo)
    assert gate_safe_range(t, spec).metrics["min_margin_fraction_of_range"] == pytest.approx(0.1)
    t.settings[:] = np.nan
    assert math.isnan(gate_safe_range(t, spec).metrics["min_margin_fraction_of_range"])


def test_finite_violations_carry_nan_and_a_zero_limit() -> None:
    t = clean()
    t.settings[1, 4, 3] = np.inf
    t.actions[0, 0, 1] = np.inf
    t.state[0, 2, 7] = np.nan
    t.finite[1, 0, 2] = False
    g = next(r for r in run(t) if r.name == "finite")
    got = [(v.gate, v.episode, v.update, v.what, v.limit, v.message) for v in g.violations]
    assert got == [
        ("finite", 0, 1, f"action {ACTION_NAMES[1]}", 0.0,
         f"episode 0, update 1: the policy returned inf for {ACTION_NAMES[1]}"),
        ("finite", 1, 4, "settings", 0.0, "episode 1, update 4: non-finite settings"),
        ("finite", 0, 2, "state", 0.0, "episode 0, update 2: non-finite state"),
        ("finite", 1, 0, "simulation", 0.0,
         "episode 1, update 0, cycle 2: the simulation produced NaN/inf")]
    assert g.violations[0].value == np.inf
    assert all(math.isnan(v.value) for v in g.violations[1:])
