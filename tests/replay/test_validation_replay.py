"""Intervals, the requirement trace, the sequential claim and the paired comparison on closed-loop
runs: crafted trajectories with known worst values, and the knee-fsm simulator through the CLI."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from knee_tuples import knee_tuples

from gaitdata.stats import clopper_pearson, wilson
from learners import PhasedPolicy
from replay.gates import Trajectories, evaluate_gates
from replay.report import markdown
from replay.simulated import validate
from replay.systems.knee_fsm.problem import KNEE_FSM, TABLE_I_BOUNDS
from replay.validation import requirement_trace

E, U, C = 3, 4, 2
SHORT = ("--updates", "2", "--hold-updates", "1")  # short runs: the statistics, not the tuning


def _crafted() -> Trajectories:
    """Settings at nominal, zero actions but one at half its bound, knee within its range with a
    known closest approach, states converging at known updates."""
    spec = KNEE_FSM
    assert spec.nominal is not None
    settings = np.tile(spec.nominal, (E, U + 1, 1))
    actions = np.zeros((E, U, spec.n_action))
    j = spec.action_names.index("SWF.equilibrium_rad")
    hi = float(spec.action_bounds[j, 1])  # type: ignore[index]
    actions[1, 2, j] = 0.5 * hi  # update 3 of episode 1
    settings[1, 3:, j] += 0.5 * hi
    state = np.zeros((E, U + 1, spec.n_state))
    state[0, :2, 0] = 0.1  # episode 0 enters the band at update 2
    knee_min = np.full((E, U + 1, C), np.deg2rad(10.0))
    knee_max = np.full((E, U + 1, C), np.deg2rad(60.0))
    knee_max[2, 4, 1] = np.deg2rad(75.0)  # 5° below the 80° limit: the closest approach
    return Trajectories(state, settings, actions,
                        signals={"knee_min_rad": knee_min, "knee_max_rad": knee_max})


def test_requirement_trace_of_crafted_trajectories() -> None:
    traj = _crafted()
    spec = KNEE_FSM.with_deadline(3, 1)
    gates = evaluate_gates(traj, spec)
    reqs = {r.name: r for r in requirement_trace(traj, spec, gates)}
    assert list(reqs) == [g.name for g in gates]
    ab = reqs["action_bounds"]
    assert ab.passed and (ab.episode, ab.update, ab.what) == (1, 3, "SWF.equilibrium_rad")
    assert ab.margin_fraction == pytest.approx(0.5)
    assert ab.worst_value == pytest.approx(np.rad2deg(0.5 * TABLE_I_BOUNDS["SWF"][2, 1]))
    assert "Table I" in ab.source or "paper" in ab.source
    rom = reqs["knee_range_of_motion"]
    assert (rom.episode, rom.update, rom.what) == (2, 4, "knee_max_rad")
    assert rom.worst_value == pytest.approx(75.0) and rom.margin == pytest.approx(5.0)
    conv = reqs["convergence"]
    assert conv.episode == 0 and conv.worst_value == 2.0 and conv.margin == 1.0
    # an override is sourced to the user
    over = requirement_trace(traj, spec, gates, overrides={"signal_limits": {
        "knee_range_of_motion": [None, 85.0]}})
    assert next(r for r in over if r.name == "knee_range_of_motion").source.startswith("user")


@pytest.fixture(scope="module")
def knee_policy(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("pol") / "knee-pi"
    PhasedPolicy().fit(knee_tuples()).save(path)
    return path


def test_report_has_rates_metric_intervals_and_trace(knee_policy: Path, run_gait,
                                                     tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    status, out, _ = run_gait("replay", knee_policy, "--sim", "knee-fsm", "--episodes", 3,
                                "--interval", "wilson", "--json", *SHORT)
    doc = json.loads(out)
    assert status == (0 if doc["passed"] else 1)
    n, k = 3, doc["episodes_passed"]
    ov = doc["pass_rates"]["overall"]
    assert (ov["passed"], ov["episodes"]) == (k, n)
    assert ov["interval"]["low"] == pytest.approx(wilson(k, n).low)
    for g in doc["gates"]:
        r = doc["pass_rates"]["gates"][g["name"]]
        failed = {v["episode"] for v in g["violations"]}
        assert r["passed"] == n - len(failed)
    assert [q["name"] for q in doc["requirements"]] == [g["name"] for g in doc["gates"]]
    m = doc["metric_intervals"]["final_abs_STF.peak_error_rad"]
    vals = np.array(m["values"])
    assert m["mean"]["low"] <= vals.mean() <= m["mean"]["high"]
    rep = validate(knee_policy, "knee-fsm", episodes=2, updates=2, hold_updates=1)
    md = markdown(rep)  # the report.md text, without the plots
    for head in ("## Pass rates", "## Requirement trace", "## Per-episode metrics"):
        assert head in md


def test_target_rate_decides_with_interval_and_episode_count(knee_policy: Path, run_gait,
                                                             tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    status, out, _ = run_gait("replay", knee_policy, "--sim", "knee-fsm", "--target-rate",
                                0.5, "--indifference", 0.3, "--max-episodes", 6, "--batch", 3,
                                "--json", "--report", tmp_path, *SHORT)
    doc = json.loads(out)
    assert doc["decision"] in ("pass", "fail", "undecided")
    assert status == (0 if doc["decision"] == "pass" else 1)
    assert doc["episodes"] in (3, 6) and len(doc["batches"]) == doc["episodes"] // 3
    iv = clopper_pearson(doc["passed"], doc["episodes"])
    assert doc["interval"]["low"] == pytest.approx(iv.low)
    assert [b["seed"] for b in doc["batches"]] == list(range(len(doc["batches"])))
    assert doc["batches"][-1]["subjects"][0] == doc["episodes"] - 3  # new people per batch
    assert "# Sequential pass-rate claim" in (tmp_path / "report.md").read_text()


def test_compare_two_copies_of_one_policy_reports_no_difference(knee_policy: Path,
                                                                run_gait) -> None:  # type: ignore[no-untyped-def]
    status, out, err = run_gait("replay", "--compare", knee_policy, knee_policy, "--sim",
                                "knee-fsm", "--episodes", 2, "--json", *SHORT)
    doc = json.loads(out)
    assert status == 0 and doc["not_worse"], err
    assert doc["same_initial_settings"] and doc["same_subjects"]
    for g in [doc["overall"], *doc["gates"].values()]:
        assert g["difference"]["estimate"] == g["difference"]["low"] == 0.0
        assert g["p_value"] == 1.0
    for m in doc["metrics"].values():
        assert m["difference"]["estimate"] in (0.0, None) or np.isnan(m["difference"]["estimate"])


def test_claim_arguments_are_checked_all_at_once(knee_policy: Path, run_gait) -> None:  # type: ignore[no-untyped-def]
    status, _, err = run_gait("replay", knee_policy, "--target-rate", 1.5, "--batch", 0,
                              "--confidence", 2)
    assert status == 2
    assert "--target-rate" in err and "--batch" in err and "--confidence" in err
    assert "Traceback" not in err
    status, _, err = run_gait("replay", knee_policy, "--compare", knee_policy, "missing")
    assert status == 2 and "drop POLICY" in err and "missing" in err
