"""The knee's cycle table: known answers on a synthetic knee session (control points, errors
against Winter's target points, phases from the logged FSM or from the knee curve), through the
hooks ``knee-fsm.cycle_metrics`` / ``knee-fsm.fsm_phases`` that ``segment(problem=...)`` loads."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from gaitdata.errors import ConfigError
from gaitdata.gait import (
    compare_events,
    cycle_curves,
    cycle_states,
    episode_events,
    load_target_cycle,
    logged_events,
    segment,
    stage_cost,
)
from gaitdata.lerobot import Dataset
from replay.systems.ankle_aan.targets import orthosis_target
from replay.systems.knee_fsm.cycles import fsm_phases
from replay.systems.knee_fsm.problem import PHASES
from replay.systems.knee_fsm.synthetic import synthetic_knee_session, write_synthetic_knee_dataset
from replay.systems.knee_fsm.targets import (
    control_point_errors,
    target_points,
    target_points_from_cycle,
)

KNEE = "knee-fsm"


@pytest.fixture(scope="module")
def knee_ds(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    s0 = synthetic_knee_session(20, seed=0, change_inside=(7,))
    s1 = synthetic_knee_session(9, seed=1)
    root = write_synthetic_knee_dataset(tmp_path_factory.mktemp("knee") / "ds", [s0, s1])
    return Dataset.open(root), [s0, s1]


def expected_points(s, k: int) -> np.ndarray:  # type: ignore[no-untyped-def]
    """(4, 2) control points of cycle k by design: (angle, time fraction of the cycle)."""
    a, b = s.hs_frames[k], s.hs_frames[k + 1]
    out = s.points[k].copy()
    out[:, 1] = (out[:, 1] - a) / (b - a)
    return np.asarray(out, dtype=np.float64)


def test_cycle_table_known_answer_logged_events_and_fsm(knee_ds) -> None:  # type: ignore[no-untyped-def]
    ds, sessions = knee_ds
    cyc = segment(ds, events="heel_strike", fsm="observation.fsm_phase",
                  knee="observation.state.knee_angle", problem=KNEE)
    assert cyc.attrs["event_source"] == "logged"
    assert list(cyc.groupby("episode").size()) == [20, 9]
    tgt = target_points()
    for ep, s in enumerate(sessions):
        rows = cyc[cyc.episode == ep].reset_index(drop=True)
        np.testing.assert_array_equal(rows.start_frame, s.hs_frames[:-1])
        np.testing.assert_array_equal(rows.end_frame, s.hs_frames[1:])
        np.testing.assert_allclose(rows.heel_strike_s, s.hs_frames[:-1] / ds.fps)
        np.testing.assert_allclose(rows.toe_off_s, s.to_frames / ds.fps)
        np.testing.assert_allclose(rows.duration_s, np.diff(s.hs_frames) / ds.fps)
        for k in range(len(rows)):
            pts = expected_points(s, k)
            for j, p in enumerate(PHASES):
                assert rows[f"{p}.peak_rad"][k] == pts[j, 0]  # exactly the designed extreme
                assert rows[f"{p}.peak_t_frac"][k] == pytest.approx(pts[j, 1], abs=1e-12)
                assert rows[f"{p}.peak_error_rad"][k] == pytest.approx(pts[j, 0] - tgt[j, 0])
                assert rows[f"{p}.duration_error"][k] == pytest.approx(pts[j, 1] - tgt[j, 1])
    # the action changed inside cycle 7 of episode 0 only (block changes are at heel strikes)
    changed = cyc[cyc.action_changed]
    assert list(zip(changed.episode, changed.cycle, strict=True)) == [(0, 7)]
    assert cyc["action.STF.stiffness_nm_per_rad"][0] == 2.5


def test_contact_and_derived_fsm_agree_with_the_design(knee_ds) -> None:  # type: ignore[no-untyped-def]
    ds, sessions = knee_ds
    cyc = segment(ds, contact="observation.state.load_z", problem=KNEE)  # mass_kg: body weight
    assert cyc.attrs["event_source"] == "contact"
    for ep, s in enumerate(sessions):
        rows = cyc[cyc.episode == ep]
        m = compare_events(rows.heel_strike_s.to_numpy(), s.hs_frames[:-1] / ds.fps, 0.02)
        assert m.missed.size == 0 and m.extra.size == 0
        assert m.mean_abs_error_s < 1.0 / ds.fps
        # FSM phases derived from kinematics + contact: the control points are the designed ones
        for k in range(len(rows)):
            np.testing.assert_allclose(
                [rows[f"{p}.peak_rad"].iloc[k] for p in PHASES], s.points[k, :, 0]
            )
    s = sessions[0]
    codes = fsm_phases(s.knee_rad, 100, s.hs_frames / 100, s.to_frames / 100)
    inside = slice(s.hs_frames[0], s.hs_frames[-1])
    np.testing.assert_array_equal(codes[inside], s.fsm[inside])
    assert (codes[: s.hs_frames[0]] == -1).all()


def test_targets_from_winter_and_csv(tmp_path: Path) -> None:
    t, q = load_target_cycle("winter")
    np.testing.assert_allclose(target_points_from_cycle(t, q)[:3], target_points()[:3], atol=0.01)
    csv = tmp_path / "cycle.csv"
    pct = np.arange(0, 100, 2)
    csv.write_text("percent,knee_rad\n" + "".join(f"{p},{np.sin(np.pi * p / 100)}\n" for p in pct))
    tt, _vv = load_target_cycle(csv)
    np.testing.assert_allclose(tt, pct / 100)
    with pytest.raises(ConfigError, match="cannot read"):
        load_target_cycle(tmp_path / "missing.csv")
    err = control_point_errors([[1.0, 0.5]] * 4, [[0.5, 0.25]] * 4)
    np.testing.assert_allclose(err, [[0.5, 0.25]] * 4)


def test_gait_cycles_command(knee_ds, run_gait, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    ds, sessions = knee_ds
    status, out, err = run_gait("cycles", ds.root)
    assert status == 0 and "29 gait cycles in 2 episodes" in out and "events: logged" in out
    status, out, err = run_gait("cycles", ds.root, "--contact", "observation.state.load_z",
                                "--json", "--plot", tmp_path / "knee.png", "--problem", KNEE)
    assert status == 0, err
    doc = json.loads(out)
    assert doc["event_source"] == "contact" and doc["episodes"][1]["n_cycles"] == 9
    hs0 = doc["episodes"][0]["cycles"][0]["heel_strike_s"]
    first = doc["episodes"][0]["cycles"][0]
    assert abs(first["STF.start_s"] - hs0) <= 0.01  # a phase starts at a frame (100 Hz)
    assert first["STF.peak_rad"] == pytest.approx(sessions[0].points[0, 0, 0])
    assert first["action_changed"] is False
    assert abs(hs0 - sessions[0].hs_frames[0] / 100) < 0.01
    assert (tmp_path / "knee.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    status, out, err = run_gait("cycles", ds.root, "--contact", "observation.state.nope")
    assert status == 2 and "nope" in err and "Traceback" not in err
    status, out, err = run_gait("cycles", ds.root, "--problem", "no-such-problem")
    assert status == 2 and "no-such-problem" in err
    status, out, err = run_gait("cycles", tmp_path / "not-a-dataset")
    assert status == 2 and err.startswith("gait cycles: error:")


def test_body_weight_only_when_the_signal_is_in_newtons(tmp_path: Path) -> None:
    s = synthetic_knee_session(6, seed=2)
    s_kg = synthetic_knee_session(6, seed=2)
    s_kg.load_n = s_kg.load_n / 9.81  # a load cell logging kg: mass_kg * g would be 9.81× too big
    root = write_synthetic_knee_dataset(tmp_path / "ds", [s, s_kg])
    ds = Dataset.open(root)
    cyc = segment(ds, contact="observation.state.load_z")
    assert list(cyc.groupby("episode").size()) == [6, 6]
    np.testing.assert_allclose(cyc.heel_strike_s[cyc.episode == 0].to_numpy(),
                               cyc.heel_strike_s[cyc.episode == 1].to_numpy(), atol=1e-4)
    # (episode 0 scales by the body weight, episode 1 by its range: 0.3 % apart, 2 µs here)


def test_load_cell_segmentation_matches_controller_flags(tmp_path: Path) -> None:
    """The hold-out scenario: a log with a load cell and the controller's own heel-strike flags
    (per-frame bools only); detected heel strikes are compared with the flags."""
    sessions = [synthetic_knee_session(12, seed=5), synthetic_knee_session(8, seed=6)]
    ds = Dataset.open(write_synthetic_knee_dataset(tmp_path / "ds", sessions, event_times=False))
    assert "events" not in ds.episode_metadata(0)
    cyc = segment(ds, contact="observation.state.load_z")
    for ep, s in enumerate(sessions):
        flags = logged_events(ds, ep, "heel_strike")  # from the bool feature events.heel_strike
        assert flags is not None
        np.testing.assert_allclose(flags, s.hs_frames / 100)
        ev = episode_events(ds, ep, contact="observation.state.load_z")
        m = compare_events(ev.heel_strike_s, flags, tolerance_s=0.05)
        assert m.n_matched == flags.size and m.extra.size == 0
        assert m.mean_abs_error_s < 0.01  # within one frame at 100 Hz
        # every flag but the last starts a cycle (the last heel strike ends the last cycle)
        np.testing.assert_allclose(cyc.heel_strike_s[cyc.episode == ep], ev.heel_strike_s[:-1])
    # without a contact feature, segment uses the logged flags themselves
    auto = segment(ds)
    assert auto.attrs["event_source"] == "logged" and len(auto) == 12 + 8


def test_cycle_curves_and_adhdp_states(knee_ds) -> None:  # type: ignore[no-untyped-def]
    ds, sessions = knee_ds
    cyc = segment(ds, events="heel_strike", fsm="observation.fsm_phase")
    curves = cycle_curves(ds, cyc, "observation.state.knee_angle", n=101)
    assert curves.shape == (len(cyc), 101) and np.isfinite(curves).all()
    s = sessions[0]
    # 0 % and 100 % of cycle k are its heel strikes (knee 3° there by design)
    np.testing.assert_allclose(curves[:20, 0], s.knee_rad[s.hs_frames[:-1]])
    np.testing.assert_allclose(curves[:20, -1], s.knee_rad[s.hs_frames[1:]])
    with pytest.raises(ConfigError, match="vector feature"):
        cycle_curves(ds, cyc, "observation.state")
    # eq. (4)-(5): against the eq. (4) target built from the mean cycle itself, e_p = -K, and the
    # swing-peak phase error is the cycle's own offset from the mean peak
    t = np.linspace(0, 1, 101)
    natural = curves.mean(axis=0)
    target = orthosis_target(t, natural, sigma=0.06)
    states = cycle_states(curves, target, cyc.stance_fraction.to_numpy())
    assert states.shape == (len(cyc), 3)
    k = 0.3 * (natural[t >= 0.6].max() - natural[t < 0.6].max())
    s_nat = cycle_states(natural[None, :], target)[0]
    assert s_nat[0] == 0.0 and s_nat[1] == pytest.approx(-k, rel=1e-9)
    swing = t >= 0.6
    rms = np.sqrt(np.mean((k * np.exp(-((t[swing] - t[np.argmax(np.where(swing, natural, -9))])
                                         ** 2) / (2 * 0.06**2))) ** 2))
    assert s_nat[2] == pytest.approx(rms, rel=1e-9)
    # per cycle: e_p is the cycle's swing peak minus the target's (the cycles vary by ±4°)
    np.testing.assert_allclose(states[:, 1] + k, curves[:, swing].max(axis=1) - natural.max(),
                               atol=np.deg2rad(0.5))
    assert np.all(states[:, 2] > 0) and np.all(np.abs(states[:, 0]) < 0.1)
    assert stage_cost(states).shape == (len(cyc),)
